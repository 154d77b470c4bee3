; an object the model invented: declared and used consistently, so only the scene can tell
; expect: not-in-scene stapler
; scene-objects: left right mouse remote desk mouse_pad drawer_left drawer_middle drawer_right box
(define (problem bad)
  (:domain office)
  (:objects
    left right - arm
    mouse remote stapler - item
    desk mouse_pad - surface
    drawer_left drawer_middle drawer_right - drawer
    box - box)
  (:init
    (hand-empty left) (hand-empty right)
    (closed drawer_left) (closed drawer_middle) (closed drawer_right) (open box)
    (can-reach left drawer_left) (can-reach left drawer_middle) (can-reach left desk)
    (can-reach left mouse_pad) (can-reach left box)
    (can-reach right drawer_middle) (can-reach right drawer_right) (can-reach right desk)
    (can-reach right mouse_pad) (can-reach right box)
    (on remote desk)
    (maybe-in mouse drawer_left) (maybe-in mouse drawer_middle) (maybe-in mouse drawer_right) (on stapler desk))
  (:goal (and (in stapler box))))

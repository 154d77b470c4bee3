; The office: two arms, a desk with a mouse pad, a cabinet with three drawers, a box.
; Typed STRIPS. Action names and parameter orders are fixed: the behaviour-tree bindings
; (vlinbt/scenarios/*.yaml) are written against them.
;
; Conventions a problem must follow:
;   - every drawer is either (open ?d) or (closed ?d) in :init; the box is always (open box);
;   - which arm reaches which place is a fact of the problem: (can-reach ?a ?p);
;   - an item whose place is unknown gets (maybe-in ?i ?d) for each drawer it may be in;
;     inspect is the sensing action that turns that belief into (in ?i ?d), optimistically.

(define (domain office)
  (:requirements :strips :typing)
  (:types
    arm item place - object
    surface container - place
    drawer box - container)

  (:predicates
    (hand-empty ?a - arm)
    (holding ?a - arm ?i - item)
    (on ?i - item ?s - surface)
    (in ?i - item ?c - container)
    (open ?c - container)
    (closed ?d - drawer)
    (can-reach ?a - arm ?p - place)
    (maybe-in ?i - item ?d - drawer))

  ; A full gripper cannot pull a handle.
  (:action open-drawer
    :parameters (?a - arm ?d - drawer)
    :precondition (and (hand-empty ?a) (closed ?d) (can-reach ?a ?d))
    :effect (and (open ?d) (not (closed ?d))))

  (:action close-drawer
    :parameters (?a - arm ?d - drawer)
    :precondition (and (hand-empty ?a) (open ?d) (can-reach ?a ?d))
    :effect (and (closed ?d) (not (open ?d))))

  ; Sensing: look into an open drawer. The optimistic effect lets the planner plan through it;
  ; the Inspect leaf fails when perception does not see the item, and VLIN replans.
  (:action inspect
    :parameters (?d - drawer ?i - item)
    :precondition (and (open ?d) (maybe-in ?i ?d))
    :effect (and (in ?i ?d) (not (maybe-in ?i ?d))))

  (:action pick
    :parameters (?a - arm ?i - item ?s - surface)
    :precondition (and (on ?i ?s) (hand-empty ?a) (can-reach ?a ?s))
    :effect (and (holding ?a ?i) (not (on ?i ?s)) (not (hand-empty ?a))))

  ; An item in a closed drawer cannot be picked: the drawer must be open.
  (:action pick-from-drawer
    :parameters (?a - arm ?i - item ?d - drawer)
    :precondition (and (in ?i ?d) (open ?d) (hand-empty ?a) (can-reach ?a ?d))
    :effect (and (holding ?a ?i) (not (in ?i ?d)) (not (hand-empty ?a))))

  (:action place
    :parameters (?a - arm ?i - item ?s - surface)
    :precondition (and (holding ?a ?i) (can-reach ?a ?s))
    :effect (and (on ?i ?s) (hand-empty ?a) (not (holding ?a ?i))))

  ; Into the box (always open) or an open drawer.
  (:action put-in
    :parameters (?a - arm ?i - item ?c - container)
    :precondition (and (holding ?a ?i) (open ?c) (can-reach ?a ?c))
    :effect (and (in ?i ?c) (hand-empty ?a) (not (holding ?a ?i)))))

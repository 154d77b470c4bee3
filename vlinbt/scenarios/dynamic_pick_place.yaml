# Put the remote in the box while a person moves both: the remote while an arm reaches for it, the box
# while the remote is carried. Guards must re-target the running motion; nothing should be replanned.
name: dynamic_pick_place
description: Pick a remote that moves while it is reached for and drop it into a box that moves while carried.
instruction: Put the remote in the box.
domain: ../domains/office.pddl
success:
  inside: [remote, box]

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 90, max_replans: 5, max_rounds: 3, reach_timeout_s: 8.0, target_lost_s: 2.0}

scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], yaw: 0.0, reach: [drawer_left, drawer_middle, desk, mouse_pad, box]}
    right: {base: [0.0, -0.35, 0.0], yaw: 0.0, reach: [drawer_middle, drawer_right, desk, mouse_pad, box]}
  cabinet: {xy: [0.62, 0.0]}
  objects:
    remote:
      class: remote
      xy: [0.37, -0.15]
      yaw: 0.3
      jitter_xy: 0.03
      jitter_yaw: 0.3
    box:
      class: box
      xy: [0.36, 0.07]
      jitter_xy: 0.02
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

disturbances:
  # a person slides the remote aside while a gripper reaches for it (within 45 cm), before the hand
  # hides it from the overhead camera
  - {body: remote, when_near: 0.45, delay_s: 0.1, move_by: [0.03, -0.05, 0.4], jitter_xy: 0.015}
  # and moves the box while the remote is carried
  - {body: box, trigger_body: remote, when_held: true, delay_s: 0.6, move_by: [0.05, 0.03, 0.0], jitter_xy: 0.015}

bindings: bindings/office.yaml

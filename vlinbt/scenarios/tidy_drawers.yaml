# Tidy the desk into two drawers: the mouse goes into the left drawer, the remote into the right one.
# Each item lies on the desk in front of the arm that reaches its drawer; the seed jitters both.
name: tidy_drawers
description: The mouse and the remote lie on the desk; put each into its own drawer.
instruction: Put the mouse in the left drawer and the remote in the right drawer.
domain: ../domains/office.pddl

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 150, max_replans: 5, max_rounds: 3, reach_timeout_s: 8.0, target_lost_s: 2.0}

scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], yaw: 0.0, reach: [drawer_left, drawer_middle, desk, mouse_pad]}
    right: {base: [0.0, -0.35, 0.0], yaw: 0.0, reach: [drawer_middle, drawer_right, desk, mouse_pad]}
  cabinet: {xy: [0.62, 0.0]}
  objects:
    mouse:
      class: mouse
      xy: [0.30, 0.14]
      yaw: 0.0
      jitter_xy: 0.02
      jitter_yaw: 0.3
    remote:
      class: remote
      xy: [0.30, -0.14]
      yaw: 0.0
      jitter_xy: 0.02
      jitter_yaw: 0.3
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

bindings: bindings/office.yaml

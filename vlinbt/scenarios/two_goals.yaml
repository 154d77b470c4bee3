# Two independent goals, one for each arm: the pad lies in the left arm's reach only, the box in the right
# arm's only, so the plan gives each arm its own pick and place. Both items lie near the middle of the
# desk, where both arms reach them (an arm reaches the desk when it reaches every item on it,
# vlinbt.scenario.restrict_reach), 18 cm apart, so the two hands need not meet.
name: two_goals
description: Put the mouse on the pad and the remote in the box; each arm has one of them on its side.
instruction: Put the mouse on the mouse pad and the remote in the box.
domain: ../domains/office.pddl

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 120, max_replans: 5, max_rounds: 3, reach_timeout_s: 8.0, target_lost_s: 2.0}

scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], yaw: 0.0, reach: [drawer_left, drawer_middle, desk, mouse_pad, box]}
    right: {base: [0.0, -0.35, 0.0], yaw: 0.0, reach: [drawer_middle, drawer_right, desk, mouse_pad, box]}
  cabinet: {xy: [0.62, 0.0]}
  objects:
    mouse:
      class: mouse
      xy: [0.25, 0.10]
      yaw: 1.57                 # long side across the desk: the hands, fingers along x, stay narrow in y
      jitter_xy: 0.012
      jitter_yaw: 0.15
    mouse_pad:
      class: mouse_pad
      xy: [0.42, 0.26]
      jitter_xy: 0.01
    remote:
      class: remote
      xy: [0.24, -0.08]
      yaw: 1.57
      jitter_xy: 0.012
      jitter_yaw: 0.15
    box:
      class: box
      xy: [0.42, -0.26]
      jitter_xy: 0.01
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

bindings: bindings/office.yaml

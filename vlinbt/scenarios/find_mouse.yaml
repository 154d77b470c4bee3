# Find a mouse hidden in one of the cabinet's drawers and put it on the mouse pad.
# The seed picks the drawer, so some seeds need more than one drawer searched.
name: find_mouse
description: The mouse is hidden in a closed drawer; search the drawers, then place it on the pad.
instruction: Find my mouse and put it on the mouse pad.
domain: ../domains/office.pddl
success:
  placed_on: [mouse, mouse_pad]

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
      in_drawer: [drawer_left, drawer_middle, drawer_right]
      xy: [0.075, 0.0]          # in the drawer frame: 7.5 cm in from the front, centred
      yaw: 0.0                  # long side along the drawer, so the hand fits between its walls
      jitter_xy: 0.012
      jitter_yaw: 0.25
    mouse_pad:
      class: mouse_pad
      xy: [0.26, 0.0]
      jitter_xy: 0.02
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

bindings: bindings/office.yaml

# Both items start side by side in the middle drawer (the one both arms reach); take them out and put the
# mouse on the pad and the remote in the box. The seed jitters where they lie in the drawer and on the desk.
name: two_in_one_drawer
description: The mouse and the remote lie in one closed drawer; put the mouse on the pad and the remote in the box.
instruction: Put the mouse on the mouse pad and the remote in the box.
domain: ../domains/office.pddl

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 180, max_replans: 5, max_rounds: 3, reach_timeout_s: 8.0, target_lost_s: 2.0}

scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], yaw: 0.0, reach: [drawer_left, drawer_middle, desk, mouse_pad, box]}
    right: {base: [0.0, -0.35, 0.0], yaw: 0.0, reach: [drawer_middle, drawer_right, desk, mouse_pad, box]}
  cabinet: {xy: [0.62, 0.0]}
  objects:
    mouse:
      class: mouse
      in_drawer: [drawer_middle]
      xy: [0.07, 0.035]         # in the drawer frame: near the front, left of centre
      yaw: 0.0                  # long sides along the drawer, so a hand fits beside each
      jitter_xy: 0.008
      jitter_yaw: 0.15
    remote:
      class: remote
      in_drawer: [drawer_middle]
      xy: [0.12, -0.045]        # right of centre, along the drawer
      yaw: 0.0
      jitter_xy: 0.008
      jitter_yaw: 0.1
    mouse_pad:
      class: mouse_pad
      xy: [0.26, 0.16]
      jitter_xy: 0.02
    box:
      class: box
      xy: [0.28, -0.17]
      jitter_xy: 0.02
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

bindings: bindings/office.yaml

# Stow the remote in the middle drawer and close the drawer after it: the goal is (in remote drawer_middle)
# and (closed drawer_middle), so one arm may hold the drawer open while the other puts the remote in.
# No success: key (it names one atom; the evaluator checks both atoms of the planned goal).
name: stow_remote
description: The remote lies on the desk; put it in the middle drawer and close the drawer.
instruction: Put the remote in the middle drawer and close it.
domain: ../domains/office.pddl

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 120, max_replans: 5, max_rounds: 3, reach_timeout_s: 8.0, target_lost_s: 2.0}

scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], yaw: 0.0, reach: [drawer_left, drawer_middle, desk, mouse_pad]}
    right: {base: [0.0, -0.35, 0.0], yaw: 0.0, reach: [drawer_middle, drawer_right, desk, mouse_pad]}
  cabinet: {xy: [0.62, 0.0]}
  objects:
    remote:
      class: remote
      xy: [0.30, 0.13]          # on the left arm's side: it picks while the right arm opens the drawer
      yaw: 0.0
      jitter_xy: 0.03
      jitter_yaw: 0.3
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

bindings: bindings/office.yaml

# A user's own object, place and goal: a mug (a cylinder, a class of this folder's catalogue) goes onto a
# tray (a surface of the same catalogue). Nothing in the vlinbt package names either class.
#   python -m vlinbt.run --scenario PATH/TO/own_object/scenario.yaml
name: own_object
description: Put the user's mug (a new cylinder class) on the user's tray (a new surface class).
instruction: Put the coffee mug on the tray.
domain: vlinbt:domains/office.pddl           # the shipped domain, wherever vlinbt is installed
bindings: vlinbt:scenarios/bindings/office.yaml
catalogue: catalogue.yaml                    # this folder's classes, merged over the built-in ones
success:
  placed_on: [mug, tray]

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 60, max_replans: 3, max_rounds: 3, reach_timeout_s: 8.0, target_lost_s: 2.0}

scene:
  arms:
    left:  {base: [0.0, 0.35, 0.0], reach: [drawer_left, drawer_middle, desk, tray]}
    right: {base: [0.0, -0.35, 0.0], reach: [drawer_middle, drawer_right, desk, tray]}
  objects:
    mug:
      class: mug
      xy: [0.32, -0.18]
      jitter_xy: 0.02
    tray:
      class: tray
      xy: [0.30, 0.16]
      jitter_xy: 0.01
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

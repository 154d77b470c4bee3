# The user's own objects in a room of their own: the mug and the tray of this folder's catalogue, and two
# cabinets of two drawers each (the scenario's `cabinets:`; drawers filing_1, filing_2, supply_1, supply_2,
# named from the robots' left). The instruction names the new classes and a drawer of the second cabinet.
#   python -m vlinbt.run --scenario PATH/TO/own_object/two_cabinets.yaml
name: own_object_two_cabinets
description: Put the user's mug on the user's tray, and open the second cabinet's right drawer.
instruction: Put the coffee mug on the tray and open supply_2.
domain: vlinbt:domains/office.pddl
bindings: vlinbt:scenarios/bindings/office.yaml
catalogue: catalogue.yaml

rates: {physics_hz: 240, control_hz: 30, camera_hz: 10}
limits: {max_sim_time_s: 90, max_replans: 3, max_rounds: 3, reach_timeout_s: 8.0}

scene:
  arms:
    # no `reach:` lists: the reach model gives each arm the drawers whose handles and the places whose items
    # it can reach
    left:  {base: [0.0, 0.35, 0.0]}
    right: {base: [0.0, -0.35, 0.0]}
  cabinets:
    filing: {xy: [0.62, 0.22], drawers: 2}
    supply: {xy: [0.62, -0.22], drawers: 2}
  objects:
    mug:
      class: mug
      xy: [0.30, 0.02]
      jitter_xy: 0.02
    tray:
      class: tray
      xy: [0.28, 0.30]
      jitter_xy: 0.01
  cameras:
    overhead: {eye: [0.42, 0.0, 1.25], target: [0.42, 0.0, 0.0], width: 320, height: 240, fov_deg: 60.0}
    wrist_left: {mount: left, rate_hz: 5.0}
    wrist_right: {mount: right, rate_hz: 5.0}

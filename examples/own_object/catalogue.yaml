# The user's own object classes, merged over the built-in office classes (vlinbt/perception/catalogue.yaml).
# The scenario names this file with `catalogue: catalogue.yaml` (a path relative to the scenario); the same
# entries could be written inline under `catalogue:` instead.
mug:
  kind: item              # item | surface | container
  shape: cylinder         # box | cylinder | open_box (a container with walls)
  size: [0.065, 0.065, 0.09]   # m; a cylinder's x = y = its diameter (at most 7.5 cm for the Panda's gripper)
  mass: 0.25
  rgb: [0.9, 0.8, 0.1]    # albedo; the detector's colour window is derived from it (no `colour:` given)
  words: [mug, cup, coffee mug]   # what the rule-based interpreter grounds to this class
  home: tray              # "find my mug" puts it on the tray
tray:
  kind: surface           # things are put on it: (on mug tray)
  shape: box
  size: [0.30, 0.22, 0.012]
  mass: 0.4
  rgb: [0.5, 0.2, 0.6]
  words: [tray, serving tray]     # "tray" named the built-in box; here it names this class

# The office's object classes: size, albedo and the colour/shape model the classical detector matches.
# Perception reads it as prior knowledge; the simulator builds its objects to the same sizes, albedos
# and open tops (adding mass and friction, vlinbt/sim/objects.py). Sizes are the full outer size in m
# (x = long side, y = short side, z = height); rgb is the albedo (0..1). A rendered face shows the
# albedo times a shading factor, so a pixel matches a class when its hue and saturation are near the
# albedo's and its brightness is within value_scale of the albedo's brightness. Near-neutral colours
# (the graphite mouse) have a wide hue_tol because their hue is poorly defined; their brightness window
# is what keeps them apart from the desk.
classes:
  mouse:
    kind: item
    size: [0.10, 0.058, 0.035]
    rgb: [0.13, 0.13, 0.15]
    colour: {hue_tol: 40, sat_tol: 22, value_scale: [0.4, 1.15]}
    symmetry_deg: 180
  remote:
    kind: item
    size: [0.18, 0.048, 0.022]
    rgb: [0.62, 0.09, 0.09]
    colour: {hue_tol: 8, sat_tol: 40, value_scale: [0.4, 1.15]}
    symmetry_deg: 180
  mouse_pad:
    kind: surface
    size: [0.22, 0.18, 0.004]
    rgb: [0.10, 0.26, 0.66]
    colour: {hue_tol: 8, sat_tol: 40, value_scale: [0.4, 1.15]}
    symmetry_deg: 180
  box:
    kind: box
    open_top: true
    size: [0.22, 0.18, 0.07]
    rgb: [0.70, 0.49, 0.25]
    colour: {hue_tol: 5, sat_tol: 40, value_scale: [0.4, 1.15]}
    symmetry_deg: 180

# The drawers' T-shaped pull tabs (the furniture map gives where the drawers are; this is how they look).
handle:
  rgb: [0.12, 0.55, 0.36]
  colour: {hue_tol: 8, sat_tol: 40, value_scale: [0.4, 1.15]}

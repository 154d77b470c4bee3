# The built-in object classes of the office (vlinbt.catalogue reads this file; a scenario's `catalogue:`
# key merges its own classes over these). One entry per class:
#   kind:   item (a hand carries it) | surface (things are put on it) | container (things are put in it)
#   shape:  box | cylinder (size x = y = its diameter) | open_box (a container with walls, open on top)
#   size:   full outer size in m: [long side, short side, height]
#   mass:   kg;  friction: lateral friction coefficient (default 1.0)
#   rgb:    the albedo (0..1). A rendered face shows the albedo times a shading factor, so a pixel matches
#           a class when its hue and saturation are near the albedo's and its brightness is within
#           value_scale of the albedo's. colour: the detector's window (hue_tol, sat_tol, value_scale),
#           derived from rgb when absent. Near-neutral colours (the graphite mouse) have a wide hue_tol
#           because their hue is poorly defined; their brightness window keeps them apart from the desk.
#   words:  phrases the rule-based interpreter grounds to this class
#   home:   the place "find my X" puts it (optional)
#   symmetry_deg: the footprint's rotational symmetry (default 180; a cylinder's yaw is not observable)
# Sizes follow real things: a computer mouse ~10x6x3.5 cm and 90 g, a TV remote ~18x5x2 cm and 120 g,
# a 22x18 cm mouse pad, an open cardboard box.
classes:
  mouse:
    kind: item
    shape: box
    size: [0.10, 0.058, 0.035]
    mass: 0.09
    friction: 1.2
    rgb: [0.13, 0.13, 0.15]
    colour: {hue_tol: 40, sat_tol: 22, value_scale: [0.4, 1.15]}
    words: [mouse, computer mouse, pc mouse, wireless mouse, optical mouse]
    home: mouse_pad
  remote:
    kind: item
    shape: box
    size: [0.18, 0.048, 0.022]
    mass: 0.12
    friction: 1.2
    rgb: [0.62, 0.09, 0.09]
    colour: {hue_tol: 8, sat_tol: 40, value_scale: [0.4, 1.15]}
    words: [remote, remote control, remote controller, tv remote, tv remote control, tv controller, clicker,
            zapper]
  mouse_pad:
    kind: surface
    shape: box
    size: [0.22, 0.18, 0.004]
    mass: 0.05
    friction: 1.3
    rgb: [0.10, 0.26, 0.66]
    colour: {hue_tol: 8, sat_tol: 40, value_scale: [0.4, 1.15]}
    words: [mouse pad, mousepad, mouse mat, mousemat, mouse pad mat, pad, mat]
  box:
    kind: container
    shape: open_box
    size: [0.22, 0.18, 0.07]
    mass: 0.25
    friction: 0.9
    rgb: [0.70, 0.49, 0.25]
    colour: {hue_tol: 5, sat_tol: 40, value_scale: [0.4, 1.15]}
    words: [box, bin, crate, basket, storage box, tray, cardboard box]

# The drawers' T-shaped pull tabs (the furniture map gives where the drawers are; this is how they look).
handle:
  rgb: [0.12, 0.55, 0.36]
  colour: {hue_tol: 8, sat_tol: 40, value_scale: [0.4, 1.15]}

# The furniture's albedos (vlinbt/sim/objects.py's desk, vlinbt/sim/assets/make_cabinet.py, which generates the cabinets): no class may
# look like them, or the detector would find the furniture.
background:
  desk: [0.80, 0.78, 0.73]
  cabinet: [0.86, 0.86, 0.84]
  drawer: [0.93, 0.93, 0.91]

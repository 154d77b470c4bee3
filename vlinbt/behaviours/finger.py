"""How thick a Panda finger is at each height over the grasp frame, and the drawer walls it must come down
beside: the geometry the drawer grasps (``behaviours.targets``), the gripper's fit (``behaviours.gripper``)
and ``behaviours.room`` share. It imports no leaf."""

from __future__ import annotations

import numpy as np

__all__ = [
    "FINGER_TAPER_M",
    "FINGERTIP_BELOW_M",
    "FINGER_PAD_HALF_M",
    "DRAWER_WALL_TOP_M",
    "WALL_INSET_M",
    "DRAWER_FIT_CLEARANCE_M",
    "finger_outer_m",
]

# The Panda finger's outer face beyond the half opening (m), by height over the grasp frame (m), measured on
# the stock collision mesh (a thin plate moved across the open and the closed hand, pybullet closest points):
# 14.5 mm near the tip, 18 mm at the grasp frame, 24.5 mm 2 cm above it, 27.5 mm from 4 cm up.
FINGER_TAPER_M = (
    (-0.009, 0.0145),
    (-0.004, 0.0165),
    (0.001, 0.018),
    (0.006, 0.020),
    (0.011, 0.0215),
    (0.016, 0.023),
    (0.021, 0.0245),
    (0.026, 0.026),
    (0.031, 0.0265),
    (0.036, 0.027),
    (0.041, 0.0275),
)
FINGERTIP_BELOW_M = 0.011  # the fingertips reach this far below the grasp frame
FINGER_PAD_HALF_M = 0.007  # a finger's half width along the hand's x
# a drawer's walls: their top this far over the drawer's floor (cabinet.floor_z); their inside this much
# nearer the middle than the furniture model's interior half width (the sim's walls are 6 mm thick inside
# a 4 mm margin: vlinbt/sim/assets/make_cabinet.py)
DRAWER_WALL_TOP_M = 0.044
WALL_INSET_M = 0.002
# in a drawer the fingers open only this much wider than the item (Gripper(fit=...)): 3 mm a side
DRAWER_FIT_CLEARANCE_M = 0.006


def finger_outer_m(dz: float) -> float:
    """The finger's outer face beyond the half opening (m) at ``dz`` m over the grasp frame (FINGER_TAPER_M);
    0 below the fingertips."""
    if dz < -FINGERTIP_BELOW_M:
        return 0.0
    zs, ts = zip(*FINGER_TAPER_M, strict=True)
    return float(np.interp(dz, zs, ts))

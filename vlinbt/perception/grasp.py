"""Grasp poses: top-down antipodal grasps across an object's short axis, and drawer-handle grasps; where
to put things in an open drawer.

A grasp position is the point midway between the Panda's fingertips (its grasp-target link). The
orientation is ``geometry.top_down_quat(yaw)`` with ``yaw`` the object's long-axis direction: the hand's
y axis, along which the fingers close, then lies across the long axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlinbt.catalogue import GRASP_CLEARANCE_M, GRIPPER_OPENING_M, fits_gripper
from vlinbt.furniture import Cabinet
from vlinbt.geometry import top_down_quat

__all__ = [
    "GraspPose",
    "GRIPPER_MAX_OPENING",
    "top_down_grasp",
    "handle_grasp",
    "drawer_floor_centre",
    "drawer_poses",
]

GRIPPER_MAX_OPENING = GRIPPER_OPENING_M  # Panda fingers fully open (m)
_CLEARANCE = GRASP_CLEARANCE_M  # open this much wider than the object before closing
_TIP_BELOW_TOP = 0.0125  # fingertips this far below the top face
_TIP_ABOVE_SUPPORT = 0.013  # and never closer than this to what the object stands on (the finger pads
# reach ~1.1 cm below the Panda's grasp frame)


@dataclass(frozen=True)
class GraspPose:
    """Where and how to close the gripper.

    position: fingertip centre (world, m); quat: hand orientation (xyzw); width: the object's size
    across the fingers; opening: pre-grasp finger opening; feasible: the object fits the gripper.
    """

    position: np.ndarray
    quat: np.ndarray
    width: float
    opening: float
    feasible: bool


def top_down_grasp(position: np.ndarray, yaw: float, size, top_z: float | None = None) -> GraspPose:
    """Top-down grasp across the short side of a box-shaped object at ``position`` (its centre)."""
    length, width, height = (float(v) for v in size)
    top = float(position[2] + height / 2) if top_z is None else float(top_z)
    support = top - height
    tip_z = max(top - _TIP_BELOW_TOP, support + _TIP_ABOVE_SUPPORT)
    feasible = fits_gripper(width) and tip_z < top
    opening = min(GRIPPER_MAX_OPENING, width + _CLEARANCE)
    pos = np.array([position[0], position[1], tip_z])
    return GraspPose(pos, top_down_quat(yaw), width, opening, bool(feasible))


def handle_grasp(handle_position: np.ndarray, cabinet: Cabinet) -> GraspPose:
    """Top-down grasp on a pull tab's stem, fingers closing across it (along the cabinet frame's y).

    ``handle_position`` is the cross bar's centre; the stem runs from the bar back to the drawer front,
    and the fingers close on its middle so they hook behind the bar when pulled.
    """
    off_x, half_stem = cabinet.handle_offset[0], cabinet.stem_length / 2
    ax, ay = -cabinet.pull_axis[:2]  # the cabinet frame's +x in the world
    tip_z = cabinet.handle_top_z - _TIP_BELOW_TOP
    x = handle_position[0] - off_x * ax - half_stem * ax
    y = handle_position[1] - off_x * ay - half_stem * ay
    pos = np.array([x, y, tip_z])
    width = cabinet.stem_width
    return GraspPose(pos, top_down_quat(cabinet.yaw), width, min(GRIPPER_MAX_OPENING, width + 0.03), True)


def drawer_floor_centre(cabinet: Cabinet, opening: float, handle_position: np.ndarray) -> np.ndarray:
    """The middle of the part of a drawer's floor that is out of the cabinet, across at the measured
    handle, for a drawer ``opening`` m out: where to put things in it."""
    front = cabinet.front_along - opening
    x0, x1 = front + cabinet.interior[0], min(front + cabinet.interior[1], cabinet.front_along - 0.02)
    across = cabinet.axes(handle_position[:2])[1]
    return np.concatenate([cabinet.from_axes((x0 + x1) / 2, across), [cabinet.floor_z]])


def drawer_poses(
    cabinet: Cabinet, opening: float, handle_position: np.ndarray, open_m: float
) -> tuple[GraspPose, np.ndarray | None]:
    """The grasp on a drawer's handle and, when the drawer is out at least ``open_m``, the middle of its
    floor out of the cabinet (else None); their arrays read-only, so snapshots may share them."""
    grasp = handle_grasp(handle_position, cabinet)
    grasp.position.setflags(write=False)
    grasp.quat.setflags(write=False)
    if opening < open_m:
        return grasp, None
    floor = drawer_floor_centre(cabinet, opening, handle_position)
    floor.setflags(write=False)
    return grasp, floor

"""Small rigid-body helpers on numpy arrays (positions xyz, quaternions xyzw as PyBullet uses)."""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "floats",
    "quat_multiply",
    "quat_conjugate",
    "quat_rotate",
    "quat_to_matrix",
    "quat_from_yaw",
    "yaw_of_quat",
    "quat_angle_between",
    "distance",
    "transform_to_frame",
    "TOP_DOWN_QUAT",
    "top_down_quat",
]


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of xyzw quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return quat_to_matrix(q) @ np.asarray(v, dtype=float)


def quat_from_yaw(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def floats(v) -> list[float]:
    """Python floats of a short vector: ``tolist`` for an array (about 8x cheaper than float() per item)."""
    return v.tolist() if type(v) is np.ndarray else [float(x) for x in v]


def yaw_of_quat(q: np.ndarray) -> float:
    x, y, z, w = floats(q)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest rotation angle (rad) taking orientation a to orientation b."""
    # scalar maths: called on every control tick by every motion leaf, where numpy's per-call cost dominates
    ax, ay, az, aw = floats(a)
    bx, by, bz, bw = floats(b)
    na = math.sqrt(ax * ax + ay * ay + az * az + aw * aw)
    nb = math.sqrt(bx * bx + by * by + bz * bz + bw * bw)
    d = abs(ax * bx + ay * by + az * bz + aw * bw) / (na * nb)
    return 2.0 * math.acos(min(1.0, d))


def distance(a, b) -> float:
    """Euclidean distance between two 3-vectors (scalar maths, for per-tick checks)."""
    ax, ay, az = floats(a)[:3]
    bx, by, bz = floats(b)[:3]
    dx, dy, dz = ax - bx, ay - by, az - bz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def transform_to_frame(
    frame_pos: np.ndarray, frame_quat: np.ndarray, pos: np.ndarray, quat: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Express a world pose in the frame (frame_pos, frame_quat)."""
    inv = quat_conjugate(frame_quat)
    p = quat_rotate(inv, np.asarray(pos) - np.asarray(frame_pos))
    q = None if quat is None else quat_multiply(inv, quat)
    return p, q


# Gripper pointing straight down (Panda hand z-axis to world -z), fingers closing along world y.
TOP_DOWN_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def top_down_quat(yaw: float) -> np.ndarray:
    """Top-down grasp orientation whose fingers close across the direction at angle ``yaw`` + 90 deg."""
    return quat_multiply(quat_from_yaw(yaw), TOP_DOWN_QUAT)

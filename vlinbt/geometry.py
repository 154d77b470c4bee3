"""Rigid-body maths on numpy arrays (positions xyz, quaternions xyzw as PyBullet uses).

The quaternion <-> matrix conversions and the quaternion product take one value or a batch (leading
axes), so the per-tick callers and the batched kinematics use the same arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "floats",
    "quat_multiply",
    "quat_rotate",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_from_yaw",
    "yaw_of_quat",
    "quat_angle_between",
    "distance",
    "TOP_DOWN_QUAT",
    "top_down_quat",
]


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` of xyzw quaternions: the rotation ``b`` followed by ``a``.

    ``a`` and ``b`` are (4,) or (..., 4) and broadcast against each other (one quaternion times a row of
    them, or row by row); the result has the broadcast shape.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1:  # one pair, the per-tick case: unpacking is cheaper than slicing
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
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit xyzw quaternion: (4,) -> (3, 3), or (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        x, y, z, w = q
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def matrix_to_quat(m) -> np.ndarray:
    """The unit xyzw quaternion with w >= 0 of a rotation matrix: (3, 3) -> (4,), or (..., 3, 3) -> (..., 4).

    Shepperd's method: of |w|, |x|, |y|, |z| it takes the largest from the trace and the diagonal and
    derives the other three by dividing by it. So a trace <= 0 (a rotation by 120 degrees or more, where w
    is small and dividing by it would amplify rounding) is as exact as any other, including a half turn
    (w = 0). Of the two quaternions of a rotation it returns the one with w >= 0.
    """
    m = np.asarray(m, dtype=float)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # 4w^2 - 1, 4x^2 - 1, 4y^2 - 1, 4z^2 - 1: the largest component is the one to divide by
    cands = np.stack(
        [tr, m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 1, 1] - m[..., 0, 0] - m[..., 2, 2]]
        + [m[..., 2, 2] - m[..., 0, 0] - m[..., 1, 1]],
        axis=-1,
    )
    k = np.asarray(np.argmax(cands, axis=-1))
    out = np.empty(m.shape[:-2] + (4,))
    s = np.sqrt(np.maximum(1.0 + np.take_along_axis(cands, k[..., None], -1)[..., 0], 1e-12)) * 2
    w_ = np.where(
        k == 0,
        0.25 * s,
        np.where(
            k == 1,
            (m[..., 2, 1] - m[..., 1, 2]) / s,
            np.where(k == 2, (m[..., 0, 2] - m[..., 2, 0]) / s, (m[..., 1, 0] - m[..., 0, 1]) / s),
        ),
    )
    x_ = np.where(
        k == 0,
        (m[..., 2, 1] - m[..., 1, 2]) / s,
        np.where(
            k == 1,
            0.25 * s,
            np.where(k == 2, (m[..., 0, 1] + m[..., 1, 0]) / s, (m[..., 0, 2] + m[..., 2, 0]) / s),
        ),
    )
    y_ = np.where(
        k == 0,
        (m[..., 0, 2] - m[..., 2, 0]) / s,
        np.where(
            k == 1,
            (m[..., 0, 1] + m[..., 1, 0]) / s,
            np.where(k == 2, 0.25 * s, (m[..., 1, 2] + m[..., 2, 1]) / s),
        ),
    )
    z_ = np.where(
        k == 0,
        (m[..., 1, 0] - m[..., 0, 1]) / s,
        np.where(
            k == 1,
            (m[..., 0, 2] + m[..., 2, 0]) / s,
            np.where(k == 2, (m[..., 1, 2] + m[..., 2, 1]) / s, 0.25 * s),
        ),
    )
    out[..., 0], out[..., 1], out[..., 2], out[..., 3] = x_, y_, z_, w_
    out *= np.where(out[..., 3:4] < 0, -1.0, 1.0)
    return out


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The vector ``v`` rotated by the unit quaternion ``q``."""
    return quat_to_matrix(q) @ np.asarray(v, dtype=float)


def quat_from_yaw(yaw: float) -> np.ndarray:
    """The rotation by ``yaw`` (rad) about the world z axis."""
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def floats(v) -> list[float]:
    """Python floats of a short vector: ``tolist`` for an array (about 8x cheaper than float() per item)."""
    return v.tolist() if type(v) is np.ndarray else [float(x) for x in v]


def yaw_of_quat(q: np.ndarray) -> float:
    """The heading (rad) about the world z axis of an orientation."""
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


# Gripper pointing straight down (Panda hand z-axis to world -z), fingers closing along world y.
TOP_DOWN_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def top_down_quat(yaw: float) -> np.ndarray:
    """Top-down grasp orientation whose fingers close across the direction at angle ``yaw`` + 90 deg."""
    return quat_multiply(quat_from_yaw(yaw), TOP_DOWN_QUAT)

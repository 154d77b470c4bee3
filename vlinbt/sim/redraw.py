"""Which parts of a camera's picture can have changed: every body link's pose and box, whether a box
reaches into a view frustum, and the pixel rectangles to draw again (``vlinbt.sim.camera`` uses them)."""

from __future__ import annotations

import numpy as np
import pybullet as p

__all__ = ["links", "box_corners", "in_frustum", "merge_rects", "area", "VIEW_MARGIN_M"]

VIEW_MARGIN_M = 0.03  # widens a link's (collision) bounding box to cover its visual shape


def area(r: tuple[int, int, int, int]) -> int:
    return (r[2] - r[0]) * (r[3] - r[1])


def merge_rects(rects: list[tuple[int, int, int, int]], draw_pixels: int) -> list[tuple[int, int, int, int]]:
    """Rectangles to draw for ``rects``: the pair whose common rectangle costs least more than the two
    apart (one draw saved is worth ``draw_pixels``) merged, again and again while that pays."""
    rects = list(rects)
    while len(rects) > 1:
        best, pair = 0, None
        for i in range(len(rects)):
            a = rects[i]
            for j in range(i + 1, len(rects)):
                b = rects[j]
                u = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                gain = area(a) + area(b) + draw_pixels - area(u)
                if gain >= best:
                    best, pair = gain, (i, j, u)
        if pair is None:
            break
        i, j, u = pair
        rects = [r for k, r in enumerate(rects) if k not in (i, j)] + [u]
    return rects


def links(client: int) -> tuple[list[tuple[int, int]], np.ndarray, np.ndarray]:
    """Every body link (base as link -1): the (body, link) keys, world poses (N, 7: position, quaternion)
    exactly as PyBullet reports them, and PyBullet's bounding boxes (N, 2, 3: low, high corner)."""
    keys: list[tuple[int, int]] = []
    poses = []
    for i in range(p.getNumBodies(physicsClientId=client)):
        b = p.getBodyUniqueId(i, physicsClientId=client)
        pos, quat = p.getBasePositionAndOrientation(b, physicsClientId=client)
        keys.append((b, -1))
        poses.append(pos + quat)
        n = p.getNumJoints(b, physicsClientId=client)
        if n:
            states = p.getLinkStates(b, list(range(n)), computeForwardKinematics=True, physicsClientId=client)
            for j, ls in enumerate(states):
                keys.append((b, j))
                poses.append(ls[4] + ls[5])
    boxes = np.array([p.getAABB(b, j, physicsClientId=client) for b, j in keys], dtype=float)
    return keys, np.array(poses, dtype=float), boxes


# the 8 corners of a box as (low, high) picks per axis
_CORNER_PICK = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """(M, 8, 3) corners of (M, 2, 3) world boxes widened by VIEW_MARGIN_M."""
    lo = boxes[:, 0] - VIEW_MARGIN_M
    hi = boxes[:, 1] + VIEW_MARGIN_M
    return np.where(_CORNER_PICK[None, :, :] == 1, hi[:, None, :], lo[:, None, :])


def in_frustum(pc: np.ndarray, half_w: float, half_h: float, far: float) -> np.ndarray:
    """Per box, whether its corners ``pc`` (M, 8, 3; camera frame, OpenCV: z forward) may reach into the
    view frustum; ``half_w``/``half_h`` are tan of the half angles. Conservative: False only when every
    corner is outside one frustum plane."""
    x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
    outside = (
        (z <= 0.0).all(axis=1)
        | (z >= far).all(axis=1)
        | (x > half_w * z).all(axis=1)
        | (-x > half_w * z).all(axis=1)
        | (y > half_h * z).all(axis=1)
        | (-y > half_h * z).all(axis=1)
    )
    return ~outside

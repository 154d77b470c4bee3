"""Building the catalogue's objects in PyBullet: boxes, cylinders and open boxes, and the desk they stand on.

Every size, mass, friction and albedo comes from the object's class in the catalogue (``vlinbt.catalogue``:
the built-in office classes and a scenario's own), so a new class is an entry there, not code here.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from vlinbt.catalogue import OPEN_BOX_WALL_M, ObjectClass

__all__ = ["create_object", "create_desk", "DESK_TOP_Z"]

DESK_TOP_Z = 0.0


def _box_shapes(client: int, half, rgba, offset=(0.0, 0.0, 0.0)) -> tuple[int, int]:
    col = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=half, collisionFramePosition=offset, physicsClientId=client
    )
    vis = p.createVisualShape(
        p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, visualFramePosition=offset, physicsClientId=client
    )
    return col, vis


def create_object(client: int, model: ObjectClass, pos, quat) -> int:
    """Build one object of ``model``'s shape as a dynamic multibody; ``pos`` is its bounding box's centre."""
    sx, sy, sz = model.size
    rgba = (*model.rgb, 1.0)
    if model.shape == "box":
        col, vis = _box_shapes(client, (sx / 2, sy / 2, sz / 2), rgba)
        body = p.createMultiBody(model.mass, col, vis, list(pos), list(quat), physicsClientId=client)
    elif model.shape == "cylinder":
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=sx / 2, height=sz, physicsClientId=client)
        vis = p.createVisualShape(
            p.GEOM_CYLINDER, radius=sx / 2, length=sz, rgbaColor=rgba, physicsClientId=client
        )
        body = p.createMultiBody(model.mass, col, vis, list(pos), list(quat), physicsClientId=client)
    else:  # open_box
        w = OPEN_BOX_WALL_M
        # walls: half extents (thickness along their normal), placed around the floor
        walls = [
            ((w / 2, sy / 2, sz / 2), (sx / 2 - w / 2, 0, 0)),
            ((w / 2, sy / 2, sz / 2), (-sx / 2 + w / 2, 0, 0)),
            ((sx / 2, w / 2, sz / 2), (0, sy / 2 - w / 2, 0)),
            ((sx / 2, w / 2, sz / 2), (0, -sy / 2 + w / 2, 0)),
        ]
        base_col, base_vis = _box_shapes(client, (sx / 2, sy / 2, w / 2), rgba, (0, 0, -sz / 2 + w / 2))
        cols, viss, poss = [], [], []
        for half, off in walls:
            c, v = _box_shapes(client, half, rgba)
            cols.append(c)
            viss.append(v)
            poss.append(off)
        n = len(walls)
        body = p.createMultiBody(
            baseMass=model.mass * 0.4,
            baseCollisionShapeIndex=base_col,
            baseVisualShapeIndex=base_vis,
            basePosition=list(pos),
            baseOrientation=list(quat),
            linkMasses=[model.mass * 0.15] * n,
            linkCollisionShapeIndices=cols,
            linkVisualShapeIndices=viss,
            linkPositions=poss,
            linkOrientations=[(0, 0, 0, 1)] * n,
            linkInertialFramePositions=[(0, 0, 0)] * n,
            linkInertialFrameOrientations=[(0, 0, 0, 1)] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[p.JOINT_FIXED] * n,
            linkJointAxis=[(0, 0, 1)] * n,
            physicsClientId=client,
        )
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        p.changeDynamics(
            body,
            link,
            lateralFriction=model.friction,
            spinningFriction=0.002,
            rollingFriction=0.0005,
            physicsClientId=client,
        )
    return body


def create_desk(client: int, size=(1.6, 1.8, 0.05), center_xy=(0.4, 0.0)) -> int:
    """A static desk slab whose top face is at z = DESK_TOP_Z."""
    half = np.array(size) / 2
    col, vis = _box_shapes(client, half, (0.80, 0.78, 0.73, 1.0))
    pos = (center_xy[0], center_xy[1], DESK_TOP_Z - half[2])
    body = p.createMultiBody(0, col, vis, pos, (0, 0, 0, 1), physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=0.8, physicsClientId=client)
    return body

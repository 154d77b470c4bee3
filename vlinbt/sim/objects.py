"""The office's objects: sizes, masses, friction and colours, and how to build them in PyBullet.

Sizes, colours and which class is an open box come from the object catalogue
(``vlinbt/perception/catalogue.yaml``), the one list of the office's object classes; this module adds
what only physics needs: mass, friction and the wall thickness of an open box. Sizes follow real things:
a computer mouse ~10x6x3.5 cm and 90 g, a TV remote ~18x5x2 cm and 120 g, a 22x18 cm mouse pad, an open
cardboard box.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from vlinbt.config_files import read_yaml_file
from vlinbt.errors import ConfigError

__all__ = ["ObjectSpec", "CATALOGUE", "CATALOGUE_PATH", "create_object", "create_desk", "DESK_TOP_Z"]

DESK_TOP_Z = 0.0
# the catalogue perception also reads (vlinbt.perception.catalogue.DEFAULT_CATALOGUE_PATH)
CATALOGUE_PATH = Path(__file__).resolve().parent.parent / "perception" / "catalogue.yaml"
_OPEN_BOX_WALL = 0.006  # wall thickness (m) of a class the catalogue marks open_top
# class -> (mass kg, lateral friction): the classes the simulator can build, in this order
_PHYSICS = {"mouse": (0.09, 1.2), "remote": (0.12, 1.2), "mouse_pad": (0.05, 1.3), "box": (0.25, 0.9)}


@dataclass(frozen=True)
class ObjectSpec:
    """A catalogue entry. ``size`` is the full outer size (x long side, y, z) in m."""

    cls: str
    size: tuple[float, float, float]
    mass: float
    rgba: tuple[float, float, float, float]
    friction: float = 1.0
    open_box_wall: float = 0.0  # > 0: an open-topped box with walls this thick


def _load_specs(path: Path) -> dict[str, ObjectSpec]:
    """An ObjectSpec per buildable class: size, albedo and open top from the catalogue file."""
    classes = read_yaml_file(path, key="catalogue").get("classes") or {}
    specs = {}
    for cls, (mass, friction) in _PHYSICS.items():
        entry = classes.get(cls)
        if entry is None:
            raise ConfigError(f"{path}: classes.{cls}: missing (the simulator builds this class)")
        r, g, b = (float(v) for v in entry["rgb"])
        specs[cls] = ObjectSpec(
            cls,
            tuple(float(v) for v in entry["size"]),
            mass,
            (r, g, b, 1.0),
            friction=friction,
            open_box_wall=_OPEN_BOX_WALL if entry.get("open_top") else 0.0,
        )
    return specs


CATALOGUE: dict[str, ObjectSpec] = _load_specs(CATALOGUE_PATH)


def _box_shapes(client: int, half, rgba, offset=(0.0, 0.0, 0.0)) -> tuple[int, int]:
    col = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=half, collisionFramePosition=offset, physicsClientId=client
    )
    vis = p.createVisualShape(
        p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, visualFramePosition=offset, physicsClientId=client
    )
    return col, vis


def create_object(client: int, spec: ObjectSpec, pos, quat) -> int:
    """Build one object as a dynamic multibody; ``pos`` is the centre of its bounding box."""
    sx, sy, sz = spec.size
    if spec.open_box_wall <= 0:
        col, vis = _box_shapes(client, (sx / 2, sy / 2, sz / 2), spec.rgba)
        body = p.createMultiBody(spec.mass, col, vis, list(pos), list(quat), physicsClientId=client)
    else:
        w = spec.open_box_wall
        # walls: half extents (thickness along their normal), placed around the floor
        walls = [
            ((w / 2, sy / 2, sz / 2), (sx / 2 - w / 2, 0, 0)),
            ((w / 2, sy / 2, sz / 2), (-sx / 2 + w / 2, 0, 0)),
            ((sx / 2, w / 2, sz / 2), (0, sy / 2 - w / 2, 0)),
            ((sx / 2, w / 2, sz / 2), (0, -sy / 2 + w / 2, 0)),
        ]
        base_col, base_vis = _box_shapes(client, (sx / 2, sy / 2, w / 2), spec.rgba, (0, 0, -sz / 2 + w / 2))
        cols, viss, poss = [], [], []
        for half, off in walls:
            c, v = _box_shapes(client, half, spec.rgba)
            cols.append(c)
            viss.append(v)
            poss.append(off)
        n = len(walls)
        body = p.createMultiBody(
            baseMass=spec.mass * 0.4,
            baseCollisionShapeIndex=base_col,
            baseVisualShapeIndex=base_vis,
            basePosition=list(pos),
            baseOrientation=list(quat),
            linkMasses=[spec.mass * 0.15] * n,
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
            lateralFriction=spec.friction,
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

"""``GroundTruth``: the simulator's true poses and scene predicates, for the goal evaluator and the report
only (no behaviour, perception or planner gets it)."""

from __future__ import annotations

import numpy as np
import pybullet as p

from vlinbt.sim import panda
from vlinbt.sim.objects import DESK_TOP_Z

__all__ = ["GroundTruth"]


class GroundTruth:
    """True poses and scene predicates, for the evaluator and the report only."""

    def __init__(self, world):  # the vlinbt.sim.world.World it is a face of
        self._w = world

    def arm_presses(self) -> list[tuple[str, int, str, int, float]]:
        """Two arms pressed together, which the robots' contact sensing (1 mm deep or more) misses:
        (arm, link, other arm, its link, normal force N) after the last physics step (``World.arm_presses``)."""
        return self._w.arm_presses()

    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        return self._w.pose(name)

    def pose_tuple(self, name: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``pose`` as PyBullet gives it, (position, quaternion xyzw) tuples: for per-tick recording."""
        w = self._w
        return p.getBasePositionAndOrientation(w.bodies[name], physicsClientId=w.client)

    def drawer_opening(self, drawer: str) -> float:
        w = self._w
        return float(
            p.getJointState(w.drawer_body(drawer), w.drawer_links[drawer], physicsClientId=w.client)[0]
        )

    def handle_position(self, drawer: str) -> np.ndarray:
        """The pull tab's cross bar where the drawer is now (from its cabinet's model)."""
        return self._w.drawer_cabinet[drawer].handle_position(drawer, self.drawer_opening(drawer))

    def _resting(self, item: str) -> bool:
        w = self._w
        lin, ang = p.getBaseVelocity(w.bodies[item], physicsClientId=w.client)
        held = any(
            cp[2] == w.bodies[item]
            for a in w.arm_names
            for f in panda.FINGER_JOINTS
            for cp in p.getContactPoints(bodyA=w.bodies[a], linkIndexA=f, physicsClientId=w.client)
        )
        return np.linalg.norm(lin) < 0.05 and not held

    def on(self, item: str, surface: str) -> bool:
        """Item rests on top of a surface object (inside its footprint, just above its top face)."""
        ip, _ = self.pose(item)
        sp, sq = self.pose(surface)
        size = self._size(surface)
        local = _to_local(sp, sq, ip)
        top = sp[2] + size[2] / 2
        inside = abs(local[0]) <= size[0] / 2 and abs(local[1]) <= size[1] / 2
        return bool(inside and 0.0 < ip[2] - top < 0.05 and self._resting(item))

    def on_region(self, item: str, region: str) -> bool:
        """Item rests on the desk top itself inside a named desk region's rectangle."""
        ip, _ = self.pose(item)
        r = self._w.furniture.region(region)
        if r is None:
            raise KeyError(region)
        return bool(r.contains(ip[:2]) and self.on_desk(item))

    def inside(self, item: str, container: str) -> bool:
        ip, _ = self.pose(item)
        if container in self._w.drawer_links:
            cab = self._w.drawer_cabinet[container]
            opening = self.drawer_opening(container)
            return bool(cab.holds_point(ip[:2], container, opening) and ip[2] < cab.floor_z + 0.05)
        cp, cq = self.pose(container)
        size = self._size(container)
        local = _to_local(cp, cq, ip)
        return bool(
            abs(local[0]) <= size[0] / 2
            and abs(local[1]) <= size[1] / 2
            and local[2] < size[2] / 2
            and self._resting(item)
        )

    def on_desk(self, item: str) -> bool:
        """Item rests on the desk's top face itself (not on another object, in a drawer or a box)."""
        ip, _ = self.pose(item)
        half_h = self._size(item)[2] / 2
        return bool(
            abs(ip[2] - half_h - DESK_TOP_Z) < 0.02
            and not any(self.inside(item, d) for d in self._w.drawer_links)
            and self._resting(item)
        )

    def gripped_by(self, arm: str) -> set[str]:
        """Objects both fingers of ``arm`` touch."""
        w = self._w
        names = {body: name for name, body in w.bodies.items()}
        touched = [
            {
                names.get(cp[2])
                for cp in p.getContactPoints(bodyA=w.bodies[arm], linkIndexA=f, physicsClientId=w.client)
            }
            for f in panda.FINGER_JOINTS
        ]
        both = set.intersection(*touched) if touched else set()
        return {n for n in both if n is not None and n != arm}

    def tilt_rad(self, item: str) -> float:
        """Angle between the item's up axis and the world's."""
        _, q = self.pose(item)
        rot = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        return float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))

    def _size(self, name: str) -> tuple[float, float, float]:
        """An object's outer size, as its catalogue class built it."""
        return next(o.model.size for o in self._w.config.objects if o.name == name)

    def distance_xy(self, a: str, b: str) -> float:
        return float(np.linalg.norm(self.pose(a)[0][:2] - self.pose(b)[0][:2]))


def _to_local(frame_pos, frame_quat, point) -> np.ndarray:
    rot = np.array(p.getMatrixFromQuaternion(frame_quat)).reshape(3, 3)
    return rot.T @ (np.asarray(point) - frame_pos)

"""Where things may stand on the desk, and how far an arm reaches.

The one reach model of loading (every desk object within a top-down reach of some arm), planning
(``vlinbt.scenario.restrict_reach``) and execution (Reach fails with out-of-reach beyond ``MAX_REACH_M``),
and the layout checks a scenario's seeded scene must pass: objects on the desk, off the arm bases and the
cabinet, apart from each other, and scripted moves that land on the desk within some arm's reach.
"""

from __future__ import annotations

import numpy as np

from vlinbt.catalogue import Catalogue, builtin_catalogue
from vlinbt.errors import ConfigError
from vlinbt.sim.panda import REACH_M, TOP_DOWN_REACH_M

__all__ = [
    "MAX_REACH_M",
    "MAX_TOP_DOWN_REACH_M",
    "DESK_CENTRE",
    "DESK_X",
    "DESK_Y",
    "ARM_BASE_CLEAR_M",
    "object_kind",
    "check_layout",
    "check_disturbances",
]

# The Panda's reach (vlinbt.sim.panda).
MAX_REACH_M = REACH_M
MAX_TOP_DOWN_REACH_M = TOP_DOWN_REACH_M

# The desk slab (vlinbt.sim.objects.create_desk): x, y extents of its top face.
DESK_X, DESK_Y = (-0.4, 1.2), (-0.9, 0.9)
DESK_CENTRE = (0.4, 0.0, 0.0)  # the middle of its top face (x, y) on the floor plane: the scene's desk
ARM_BASE_CLEAR_M = 0.12  # a Panda's base column: nothing may stand on it
_CABINET_X, _CABINET_HALF_Y = (-0.06, 0.25), 0.30  # footprint around the cabinet's xy


def _footprint(xy, yaw: float, size) -> np.ndarray:
    """The four corners of an object's footprint on the desk."""
    c, s_ = np.cos(yaw), np.sin(yaw)
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return local @ np.array([[c, s_], [-s_, c]]) + np.asarray(xy, dtype=float)


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Convex polygons overlap (separating-axis test; touching edges do not count)."""
    for poly in (a, b):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + 1e-9 or pb.max() <= pa.min() + 1e-9:
                return False
    return True


def object_kind(cls: str, catalogue: Catalogue | None = None) -> str:
    """The scene kind (PDDL type) of a catalogue class: "item" (what a hand carries), "surface" or "box"
    (a container); ``catalogue``: the scenario's (default: the built-in classes)."""
    return (catalogue or builtin_catalogue()).kind(cls)


def _plain(xy) -> list[float]:
    return [round(float(v), 3) for v in xy]


def check_layout(src: str, objects: list, arms: list, cabinet_xy: tuple, seed: int) -> None:
    """Desk objects lie on the desk, off the arm bases and the cabinet, and apart from each other (an item
    may lie on a surface such as the pad); checked on this seed's jittered layout."""
    on_desk = [o for o in objects if o.drawer is None]
    cab = np.array(
        [
            [cabinet_xy[0] + _CABINET_X[0], cabinet_xy[1] - _CABINET_HALF_Y],
            [cabinet_xy[0] + _CABINET_X[1], cabinet_xy[1] - _CABINET_HALF_Y],
            [cabinet_xy[0] + _CABINET_X[1], cabinet_xy[1] + _CABINET_HALF_Y],
            [cabinet_xy[0] + _CABINET_X[0], cabinet_xy[1] + _CABINET_HALF_Y],
        ]
    )
    seeded = f" (seed {seed}, with jitter)" if seed else ""
    feet = {o.name: _footprint(o.xy, o.yaw, o.model.size) for o in on_desk}
    for o in on_desk:
        where = f"{src}: scene.objects.{o.name}.xy"
        f = feet[o.name]
        if (
            f[:, 0].min() < DESK_X[0]
            or f[:, 0].max() > DESK_X[1]
            or f[:, 1].min() < DESK_Y[0]
            or f[:, 1].max() > DESK_Y[1]
        ):
            raise ConfigError(
                f"{where}: {_plain(o.xy)} is not on the desk{seeded} (its top spans x {DESK_X}, y {DESK_Y})"
            )
        if _overlap(f, cab):
            raise ConfigError(f"{where}: {_plain(o.xy)} is inside the cabinet{seeded}")
        for a in arms:
            gap = float(np.hypot(o.xy[0] - a.base[0], o.xy[1] - a.base[1]))
            if gap < ARM_BASE_CLEAR_M + min(o.model.size[:2]) / 2:
                raise ConfigError(
                    f"{where}: {_plain(o.xy)} stands on arm {a.name}'s base{seeded} ({gap:.3f} m away)"
                )
    for i, a in enumerate(on_desk):
        for b in on_desk[i + 1 :]:
            kinds = {a.model.pddl_type, b.model.pddl_type}
            if kinds == {"item", "surface"}:  # an item may start on the pad
                continue
            if _overlap(feet[a.name], feet[b.name]):
                raise ConfigError(
                    f"{src}: scene.objects.{b.name}.xy: {_plain(b.xy)} overlaps {a.name} at {_plain(a.xy)}{seeded}"
                )


def check_disturbances(src: str, disturbances: list, objects: list, arms: list, cabinet_xy: tuple) -> None:
    """Where a scripted move puts an object: on the desk, out of the cabinet, within some arm's reach."""
    start = {o.name: o.xy for o in objects}
    for i, dist in enumerate(disturbances):
        if dist.move_to is not None:
            xy = dist.move_to[:2]
        elif dist.move_by is not None and dist.body in start:
            xy = (start[dist.body][0] + dist.move_by[0], start[dist.body][1] + dist.move_by[1])
        else:
            continue
        key = "move_to" if dist.move_to is not None else "move_by"
        where = f"{src}: disturbances[{i}].{key}"
        if not (DESK_X[0] <= xy[0] <= DESK_X[1] and DESK_Y[0] <= xy[1] <= DESK_Y[1]):
            raise ConfigError(f"{where}: moves {dist.body} to {_plain(xy)}, off the desk")
        cx, cy = cabinet_xy
        if cx + _CABINET_X[0] <= xy[0] <= cx + _CABINET_X[1] and abs(xy[1] - cy) <= _CABINET_HALF_Y:
            raise ConfigError(f"{where}: moves {dist.body} to {_plain(xy)}, inside the cabinet")
        reach = min(float(np.hypot(xy[0] - a.base[0], xy[1] - a.base[1])) for a in arms)
        if reach > MAX_REACH_M:
            raise ConfigError(
                f"{where}: moves {dist.body} to {_plain(xy)}, {reach:.2f} m from the nearest arm base "
                f"(out of every arm's reach, at most {MAX_REACH_M} m)"
            )

"""Where things may stand on the desk, and how far an arm reaches.

The one reach model of loading (every desk object within a top-down reach of some arm, every drawer handle
within ``MAX_REACH_M``), planning (``vlinbt.scenario.restrict_reach``) and execution (Reach fails with
out-of-reach beyond ``MAX_REACH_M``), and the layout checks a scenario's seeded scene must pass: objects on
the desk, off the arm bases and the cabinets, apart from each other, and scripted moves that land on the
desk within some arm's reach. The scene's furniture (``cabinets:``, the older ``cabinet:``, ``surfaces:``)
is read and checked by ``read_furniture`` (``vlinbt.furniture``).
"""

from __future__ import annotations

import numpy as np

from vlinbt.catalogue import Catalogue, builtin_catalogue
from vlinbt.errors import ConfigError
from vlinbt.furniture import (
    BAY_WIDTH_M,
    FRONT_CLEAR_M,
    MIN_BAY_WIDTH_M,
    Cabinet,
    DeskRegion,
    Furniture,
    office_cabinet,
)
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
    "read_furniture",
]

# The Panda's reach (vlinbt.sim.panda).
MAX_REACH_M = REACH_M
MAX_TOP_DOWN_REACH_M = TOP_DOWN_REACH_M

# The desk slab (vlinbt.sim.objects.create_desk): x, y extents of its top face.
DESK_X, DESK_Y = (-0.4, 1.2), (-0.9, 0.9)
DESK_CENTRE = (0.4, 0.0, 0.0)  # the middle of its top face (x, y) on the floor plane: the scene's desk
ARM_BASE_CLEAR_M = 0.12  # a Panda's base column: nothing may stand on it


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


def _cabinet_label(cab: Cabinet) -> str:
    return "the cabinet" if cab.name == "cabinet" else f"cabinet {cab.name}"


def check_layout(src: str, objects: list, arms: list, furniture: Furniture, seed: int) -> None:
    """Desk objects lie on the desk, off the arm bases and the cabinets, and apart from each other (an item
    may lie on a surface such as the pad); checked on this seed's jittered layout."""
    on_desk = [o for o in objects if o.drawer is None]
    cabinets = [(c, c.footprint()) for c in furniture.cabinets]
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
        for c, cab in cabinets:
            if _overlap(f, cab):
                raise ConfigError(f"{where}: {_plain(o.xy)} is inside {_cabinet_label(c)}{seeded}")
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


def check_disturbances(src: str, disturbances: list, objects: list, arms: list, furniture: Furniture) -> None:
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
        for c in furniture.cabinets:
            lx, ly = c.to_local(xy)[:2]
            if -FRONT_CLEAR_M <= lx <= c.depth and abs(ly) <= c.width / 2:
                raise ConfigError(f"{where}: moves {dist.body} to {_plain(xy)}, inside {_cabinet_label(c)}")
        reach = min(float(np.hypot(xy[0] - a.base[0], xy[1] - a.base[1])) for a in arms)
        if reach > MAX_REACH_M:
            raise ConfigError(
                f"{where}: moves {dist.body} to {_plain(xy)}, {reach:.2f} m from the nearest arm base "
                f"(out of every arm's reach, at most {MAX_REACH_M} m)"
            )


def _drawer_names(src: str, where: str, name: str, drawers) -> tuple[str, ...]:
    if isinstance(drawers, int) and not isinstance(drawers, bool):
        if not 1 <= drawers <= 12:
            raise ConfigError(f"{src}: {where}.drawers: {drawers} drawers; expected 1 to 12")
        return tuple(f"{name}_{i}" for i in range(1, drawers + 1))
    if isinstance(drawers, list) and drawers and all(isinstance(d, str) for d in drawers):
        return tuple(drawers)
    raise ConfigError(
        f"{src}: {where}.drawers: expected a number of drawers (named {name}_1, {name}_2, ...) or a list "
        f"of drawer names, got {drawers!r}"
    )


def _box_around(xy, half: float) -> np.ndarray:
    x, y = float(xy[0]), float(xy[1])
    return np.array([[x - half, y - half], [x + half, y - half], [x + half, y + half], [x - half, y + half]])


def _on_desk(poly: np.ndarray) -> bool:
    return bool(
        poly[:, 0].min() >= DESK_X[0]
        and poly[:, 0].max() <= DESK_X[1]
        and poly[:, 1].min() >= DESK_Y[0]
        and poly[:, 1].max() <= DESK_Y[1]
    )


def read_furniture(src: str, scene: dict, raw_scene: dict, arms: list, name_ok) -> Furniture:
    """The cabinets and desk regions of a validated ``scene`` section: ``cabinets: {NAME: {xy, yaw,
    drawers: N | [names], width}}`` or the office's one ``cabinet: {xy}`` (drawer_left/middle/right), and
    ``surfaces: {NAME: {xy, size}}``. ConfigError (file + key path) for a name that is no PDDL name or is
    used twice, too many drawers for a cabinet's width, a cabinet off the desk, over an arm base, on
    another cabinet or out of every arm's reach, and a region off the desk, on a cabinet or another region.
    ``raw_scene`` (before defaults) tells whether ``cabinet:`` was given; ``name_ok(name)`` checks a name."""
    taken: dict[str, str] = {n: f"scene.objects.{n}" for n in scene["objects"]}
    taken.update({n: f"scene.arms.{n}" for n in scene["arms"]})
    taken["desk"] = "the desk"

    def claim(name: str, where: str) -> None:
        if not name_ok(name):
            raise ConfigError(
                f"{src}: {where}: {name!r} is not a valid name (a letter, then letters, digits, '-' or '_')"
            )
        if name in taken:
            raise ConfigError(f"{src}: {where}: the name {name!r} is already used by {taken[name]}")
        taken[name] = where

    if scene["cabinets"] is not None and "cabinet" in raw_scene:
        raise ConfigError(
            f"{src}: scene.cabinet: give either cabinet (the office's one) or cabinets, not both"
        )
    cabinets: list[Cabinet] = []
    if scene["cabinets"] is None:
        cabinets.append(office_cabinet(tuple(scene["cabinet"]["xy"])))
        claim("cabinet", "scene.cabinet")
        for d in cabinets[0].drawers:
            claim(d, "scene.cabinet (its drawers)")
    for name, c in (scene["cabinets"] or {}).items():
        where = f"scene.cabinets.{name}"
        claim(name, where)
        drawers = _drawer_names(src, where, name, c["drawers"])
        for i, d in enumerate(drawers):
            claim(d, f"{where}.drawers[{i}]" if isinstance(c["drawers"], list) else f"{where}.drawers")
        width = c["width"] if c["width"] is not None else BAY_WIDTH_M * len(drawers)
        if width / len(drawers) < MIN_BAY_WIDTH_M:
            raise ConfigError(
                f"{src}: {where}.drawers: too many drawers for its width: {len(drawers)} drawers in "
                f"{width:.3f} m leave {width / len(drawers):.3f} m each, under {MIN_BAY_WIDTH_M} m"
            )
        cabinets.append(
            Cabinet(name, (c["xy"][0], c["xy"][1]), c["yaw"], drawers, round(width / len(drawers), 9))
        )
    for i, cab in enumerate(cabinets):
        where = f"{src}: scene.cabinets.{cab.name}" if scene["cabinets"] else f"{src}: scene.cabinet"
        foot = cab.footprint()
        if not _on_desk(foot):
            raise ConfigError(f"{where}.xy: {_plain(cab.xy)} puts {_cabinet_label(cab)} off the desk")
        for other in cabinets[:i]:
            if _overlap(foot, other.footprint()):
                raise ConfigError(
                    f"{where}.xy: {_plain(cab.xy)}: {_cabinet_label(cab)} overlaps {_cabinet_label(other)}"
                )
        for a in arms:
            if _overlap(foot, _box_around(a.base, ARM_BASE_CLEAR_M)):
                raise ConfigError(
                    f"{where}.xy: {_plain(cab.xy)}: {_cabinet_label(cab)} stands on arm {a.name}'s base"
                )
        for d in cab.drawers:
            h = cab.handle_position(d)
            gap = min(float(np.hypot(h[0] - a.base[0], h[1] - a.base[1])) for a in arms)
            if gap > MAX_REACH_M:
                raise ConfigError(
                    f"{where}: the handle of {d} is {gap:.2f} m from the nearest arm base, out of every "
                    f"arm's reach (at most {MAX_REACH_M} m)"
                )
    regions: list[DeskRegion] = []
    for name, r in (scene["surfaces"] or {}).items():
        where = f"scene.surfaces.{name}"
        claim(name, where)
        region = DeskRegion(name, (r["xy"][0], r["xy"][1]), (r["size"][0], r["size"][1]))
        corners = region.corners()
        if not _on_desk(corners):
            raise ConfigError(
                f"{src}: {where}: {_plain(region.xy)} (size {_plain(region.size)}) is not on the desk"
            )
        for cab in cabinets:
            if _overlap(corners, cab.footprint()):
                raise ConfigError(f"{src}: {where}: {_plain(region.xy)} overlaps {_cabinet_label(cab)}")
        for other in regions:
            if _overlap(corners, other.corners()):
                raise ConfigError(f"{src}: {where}: {_plain(region.xy)} overlaps surface {other.name}")
        gap = min(float(np.hypot(region.xy[0] - a.base[0], region.xy[1] - a.base[1])) for a in arms)
        if gap > MAX_TOP_DOWN_REACH_M:
            raise ConfigError(
                f"{src}: {where}.xy: {_plain(region.xy)} is {gap:.2f} m from the nearest arm base; out of "
                f"every arm's reach (a placement reaches {MAX_TOP_DOWN_REACH_M} m)"
            )
        regions.append(region)
    return Furniture(tuple(cabinets), tuple(regions))

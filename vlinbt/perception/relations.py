"""Where an object is with respect to the others: the open drawer or box it lies in, the surface it rests on.

Read from the tracks alone (the object's estimate, the drawers' openings and the furniture map), so a
relation is only as current as the estimates it comes from.
"""

from __future__ import annotations

import numpy as np

from vlinbt.perception.config import PerceptionConfig
from vlinbt.perception.tracking import DrawerTrack, ObjectTrack

__all__ = ["relations"]

_SUPPORT_TOL = 0.012  # how far an object's bottom may sit from a surface it rests on


def relations(
    track: ObjectTrack,
    config: PerceptionConfig,
    drawers: dict[str, DrawerTrack],
    objects: dict[str, ObjectTrack],
) -> tuple[str | None, str | None]:
    """(inside, on) for an object: the open drawer or box its footprint centre lies in, and the
    surface (desk or a region of it, mouse pad) its bottom rests on."""
    cfg, furniture = config, config.furniture
    model = cfg.catalogue[track.cls]
    x, y, z = track.position
    bottom = z - model.size[2] / 2
    for name, d in drawers.items():
        if d.handle_position is None or d.opening < cfg.open_threshold_m:
            continue
        cab = furniture.cabinet_of(name)
        if cab.holds_point((x, y), name, d.opening, margin=0.01) and (
            cab.floor_z - 0.015 <= bottom <= cab.floor_z + 0.05
        ):
            return name, None
    on_desk = furniture.support_on_desk((x, y)) if abs(bottom - cfg.desk_z) <= _SUPPORT_TOL else None
    if model.kind != "item":
        return None, on_desk
    for other in objects.values():
        if other is track or other.position is None or not other.visible:
            continue
        om = cfg.catalogue[other.cls]
        if om.kind not in ("container", "surface"):
            continue
        c, s = np.cos(other.yaw), np.sin(other.yaw)
        dx, dy = x - other.position[0], y - other.position[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        if abs(lx) > om.size[0] / 2 or abs(ly) > om.size[1] / 2:
            continue
        o_bottom = other.position[2] - om.size[2] / 2
        if om.kind == "container" and o_bottom - 0.01 <= bottom <= o_bottom + om.size[2]:
            return other.name, None
        if om.kind == "surface" and abs(bottom - (o_bottom + om.size[2])) <= _SUPPORT_TOL:
            return None, other.name
    return None, on_desk

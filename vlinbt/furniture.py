"""Furniture and places as data: cabinets of side-by-side sliding drawers, and named regions of the desk.

``Cabinet`` is the one geometry model of a cabinet: the simulator builds its bodies from it
(``vlinbt.sim.assets.make_cabinet``), perception measures handles and drawer interiors against it, the
leaves aim at its handles and pull along its axis, the goal evaluator checks ``in`` a drawer with it and
the recording draws it. Every size is derived from the constants here and the cabinet's drawer count.

A cabinet's frame has its origin at the centre of the closed drawer fronts at desk height; +x points into
the cabinet (away from the robots, turned by ``yaw`` about z), so a drawer opens along -x. Drawers are
ordered from +y to -y of that frame: the first is on the robots' left when the cabinet faces them.
A drawer's frame is the cabinet's frame moved to the drawer's bay and out by its opening. Measurements
are made in the cabinet's axes (``axes``: world coordinates turned by -yaw, not moved), so an unturned
cabinet's numbers are the world's own.

``DeskRegion`` is a named rectangle of the desk top: a PDDL surface items can be put on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Cabinet",
    "DeskRegion",
    "Furniture",
    "DEFAULT_DRAWERS",
    "office_cabinet",
    "BAY_WIDTH_M",
    "MIN_BAY_WIDTH_M",
    "FRONT_CLEAR_M",
]

DEFAULT_DRAWERS = ("drawer_left", "drawer_middle", "drawer_right")  # the office's one cabinet
BAY_WIDTH_M = 0.20  # one drawer's share of the cabinet's width
MIN_BAY_WIDTH_M = 0.16  # narrower, a drawer's inside (bay less 3.5 cm) would not take a mouse across
DEPTH_M, HEIGHT_M, PANEL_M = 0.25, 0.15, 0.01  # carcass outer depth and height, panel thickness
# how far a drawer slides out (full-extension slides: 1 cm of its 22 cm floor stays in the carcass).
# OpenDrawer pulls 17 cm, farther for a long item the plan puts in (PullDrawer): pulled out 21 cm, the
# 20 cm of floor out of the cabinet take an 18 cm remote lying along the drawer, lowered in from straight
# above; at 17 cm its ends land on the drawer's front or under the cabinet's top
TRAVEL_M = 0.22
FRONT_CLEAR_M = 0.06  # the pull tabs stick out in front of the fronts: nothing may stand this close
_RUNNING_CLEARANCE = 0.012  # drawer to carcass, across
_WALL = 0.006  # drawer wall and floor thickness


def office_cabinet(xy: tuple[float, float] = (0.62, 0.0)) -> Cabinet:
    """The office's one cabinet (a scenario's ``cabinet:`` key): ``cabinet``, drawer_left/middle/right."""
    return Cabinet("cabinet", (float(xy[0]), float(xy[1])))


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Cabinet:
    """A low desk cabinet at ``xy`` (its frame origin, see the module text), turned by ``yaw``, with one
    sliding drawer per name in ``drawers`` side by side, each ``bay_width`` wide.

    Derived geometry (drawer frame, m): ``handle_offset`` the pull tab's cross-bar centre (8.7 cm in front
    of the front, 9 cm up), ``handle_top_z`` its top face, ``stem_length``/``stem_width`` the tab's stem
    (front to bar), ``interior`` the floor's x range behind the front and its half width, ``floor_z`` the
    floor's top, ``travel`` how far a drawer opens.
    """

    name: str
    xy: tuple[float, float]
    yaw: float = 0.0
    drawers: tuple[str, ...] = DEFAULT_DRAWERS
    bay_width: float = BAY_WIDTH_M
    depth: float = DEPTH_M
    height: float = HEIGHT_M
    panel: float = PANEL_M
    travel: float = TRAVEL_M
    handle_offset: tuple[float, float, float] = (-0.087, 0.0, 0.09)
    handle_top_z: float = 0.105
    stem_length: float = 0.08
    stem_width: float = 0.018

    # ------------------------------------------------------------------ sizes
    @property
    def width(self) -> float:
        return self.bay_width * len(self.drawers)

    @property
    def front_top_z(self) -> float:
        """The top of a drawer's front panel over the desk: what an item carried into the drawer clears."""
        return round(self.height - self.panel - 0.003, 9)

    @property
    def floor_z(self) -> float:
        return round(self.panel + 0.004 + _WALL, 9)

    @property
    def drawer_depth(self) -> float:
        """Length of a drawer's floor, inside the carcass's front and back panels."""
        return round(self.depth - 2 * self.panel - 0.01, 9)

    @property
    def interior(self) -> tuple[float, float, float]:
        """A drawer's inside: x from, x to (behind the front, drawer frame) and half width in y."""
        inner_w = self.bay_width - self.panel - _RUNNING_CLEARANCE
        return (self.panel, round(self.panel + self.drawer_depth, 9), round(inner_w / 2 - 0.004, 9))

    def bay_y(self, drawer: str) -> float:
        """The bay centre's y in the cabinet frame."""
        i = self.drawers.index(drawer)
        return round(self.width / 2 - self.bay_width * (i + 0.5), 9)

    def divider_ys(self) -> list[float]:
        """y (cabinet frame) of the panels between neighbouring bays."""
        return [round(self.width / 2 - self.bay_width * k, 9) for k in range(1, len(self.drawers))]

    # ------------------------------------------------------------------ frames
    @property
    def pull_axis(self) -> np.ndarray:
        """World unit vector a drawer opens along (the cabinet frame's -x), z = 0."""
        return np.array([-math.cos(self.yaw), -math.sin(self.yaw), 0.0])

    def axes(self, world_xy) -> tuple[float, float]:
        """A world (x, y) along and across the cabinet's axes (turned by -yaw, not moved)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * float(world_xy[0]) + s * float(world_xy[1]), -s * float(world_xy[0]) + c * float(
            world_xy[1]
        )

    def axes_rows(self, world: np.ndarray) -> np.ndarray:
        """World points (N, 2+) along and across the cabinet's axes (N, 2)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.column_stack([c * world[:, 0] + s * world[:, 1], -s * world[:, 0] + c * world[:, 1]])

    def from_axes(self, along: float, across: float) -> np.ndarray:
        """The world (x, y) of a point given along and across the cabinet's axes."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([c * along - s * across, s * along + c * across])

    @property
    def front_along(self) -> float:
        """The closed drawer fronts, along the cabinet's axis."""
        return self.axes(self.xy)[0]

    def bay_across(self, drawer: str) -> float:
        """A drawer's bay centre, across the cabinet's axis."""
        return self.axes(self.xy)[1] + self.bay_y(drawer)

    def to_world(self, local) -> np.ndarray:
        """A point (x, y[, z]) of the cabinet frame in the world."""
        local = np.asarray(local, float)
        xy = np.asarray(self.xy, float) + _rot(self.yaw) @ local[:2]
        return np.concatenate([xy, local[2:]])

    def to_local(self, world) -> np.ndarray:
        """A world point (x, y[, z]) in the cabinet frame."""
        world = np.asarray(world, float)
        xy = _rot(self.yaw).T @ (world[:2] - np.asarray(self.xy, float))
        return np.concatenate([xy, world[2:]])

    def drawer_origin(self, drawer: str, opening: float = 0.0) -> np.ndarray:
        """World position of a drawer's frame (its front face's centre at desk height) at ``opening``."""
        xy = self.from_axes(self.front_along - opening, self.bay_across(drawer))
        return np.array([xy[0], xy[1], 0.0])

    def handle_position(self, drawer: str, opening: float = 0.0) -> np.ndarray:
        """World position of a drawer's pull-tab cross bar at ``opening``."""
        ox, _, oz = self.handle_offset
        xy = self.from_axes(self.front_along - opening + ox, self.bay_across(drawer))
        return np.array([xy[0], xy[1], oz])

    def footprint(self) -> np.ndarray:
        """World corners of the cabinet and the strip in front of it where its pull tabs stick out."""
        x0, x1, hy = -FRONT_CLEAR_M, self.depth, self.width / 2
        return np.array([self.to_world(c) for c in ((x0, -hy), (x1, -hy), (x1, hy), (x0, hy))])

    def holds_point(self, world_xy, drawer: str, opening: float, margin: float = 0.0) -> bool:
        """Whether a world (x, y) lies over the floor of ``drawer`` open by ``opening``."""
        lx, ly = self.to_local(world_xy)[:2]
        x0, x1, half = self.interior
        front = -opening
        return bool(
            front + x0 - margin <= lx <= front + x1 + margin and abs(ly - self.bay_y(drawer)) <= half + margin
        )


@dataclass(frozen=True)
class DeskRegion:
    """A named rectangle of the desk top (axis-aligned, ``xy`` its centre, ``size`` its x, y extent): a
    surface items can be put on, distinct from the desk as a whole."""

    name: str
    xy: tuple[float, float]
    size: tuple[float, float]

    def contains(self, world_xy, margin: float = 0.0) -> bool:
        dx = abs(float(world_xy[0]) - self.xy[0])
        dy = abs(float(world_xy[1]) - self.xy[1])
        return dx <= self.size[0] / 2 + margin and dy <= self.size[1] / 2 + margin

    def corners(self) -> np.ndarray:
        hx, hy = self.size[0] / 2, self.size[1] / 2
        x, y = self.xy
        return np.array([[x - hx, y - hy], [x + hx, y - hy], [x + hx, y + hy], [x - hx, y + hy]])


@dataclass(frozen=True)
class Furniture:
    """The scene's furniture: its cabinets and the named regions of the desk."""

    cabinets: tuple[Cabinet, ...] = ()
    regions: tuple[DeskRegion, ...] = ()

    @property
    def drawers(self) -> list[str]:
        """Every drawer's name, cabinet by cabinet."""
        return [d for c in self.cabinets for d in c.drawers]

    def cabinet_of(self, drawer: str) -> Cabinet:
        """The cabinet a drawer belongs to (KeyError naming it when none has it)."""
        for c in self.cabinets:
            if drawer in c.drawers:
                return c
        raise KeyError(drawer)

    def is_drawer(self, name: str) -> bool:
        return any(name in c.drawers for c in self.cabinets)

    def region(self, name: str) -> DeskRegion | None:
        return next((r for r in self.regions if r.name == name), None)

    def support_on_desk(self, world_xy) -> str:
        """The place a thing resting on the desk top at ``world_xy`` is on: the first region holding it,
        else the desk."""
        return next((r.name for r in self.regions if r.contains(world_xy)), "desk")

"""Room for the fingers beside an item in a drawer: how thick a Panda finger is at each height, how much room
an item lying in a drawer has on each side for a top-down grasp, and ``MakeRoom``, the leaf that slides the
item (or the one beside it) across the drawer until a hand fits.

A drawer's walls stand 4.4 cm over its floor, higher than a mouse (3.5 cm) or a remote (2.2 cm): the finger on
the wall's side has to come down between the item and the wall. The Panda's finger is tapered, and at the
wall's top, 2-3 cm above the grasp frame, it is 24-27 mm thick (FINGER_TAPER_M): an item that lies within
about 3 cm of the wall cannot be grasped from above, the finger lands on the wall's top, holds the hand up
and pushes the drawer shut. Two items side by side in a 17 cm drawer leave no such room for both (6.4 cm
beside a mouse and a remote, 3 cm needed at each wall and 2.5 cm between them), so the item is first slid
across: the closed fingers press on its top and drag it toward where there is room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from py_trees.common import Status

from vlinbt.behaviours.base import GoalLeaf
from vlinbt.behaviours.context import FailureReason
from vlinbt.behaviours.finger import (
    DRAWER_FIT_CLEARANCE_M,
    DRAWER_WALL_TOP_M,
    FINGER_PAD_HALF_M,
    FINGER_TAPER_M,
    FINGERTIP_BELOW_M,
    WALL_INSET_M,
    finger_outer_m,
)
from vlinbt.behaviours.motion_step import step_toward
from vlinbt.behaviours.registry import register
from vlinbt.geometry import top_down_quat

__all__ = [
    "FINGER_TAPER_M",
    "finger_outer_m",
    "DRAWER_WALL_TOP_M",
    "DRAWER_FIT_CLEARANCE_M",
    "SideRoom",
    "side_room",
    "room_moves",
    "MakeRoom",
]

ROOM_MARGIN_M = 0.003  # a finger stays this far off what stands beside the item (hand and estimate errors)
SLIDE_EXTRA_M = 0.002  # a slide goes this much past what is needed (the item lags the fingers a little)
PRESS_M = 0.004  # the fingertips are sent this far below the item's top while they drag it
SLIDE_SPEED_M_S = 0.04
HOVER_M = 0.03  # the closed hand comes down on the item from this far over its top (or the walls' top)
SLIDE_MAX_M = 0.04  # never slide an item farther than this in one go


@dataclass(frozen=True)
class SideRoom:
    """Room on one side (``sign`` +1: the drawer's +across, -1: its -across) of an item for a top-down grasp's
    finger: ``gap`` from the item's side to the nearest face of ``what`` (a perceived object, or None: the
    wall), ``need`` what the finger takes there (its taper at the obstacle's top, the opening's clearance,
    ROOM_MARGIN_M)."""

    sign: int
    gap: float
    need: float
    what: str | None

    @property
    def short(self) -> float:
        """How much more room this side needs (negative: to spare)."""
        return self.need - self.gap


@dataclass(frozen=True)
class _Footprint:
    name: str
    along: float
    across: float  # relative to the bay's centre
    half_along: float
    half_across: float
    top: float


def _footprint(cab, drawer: str, name: str, est) -> _Footprint:
    along, across = cab.axes(np.asarray(est.position, float)[:2])
    rel = float(est.yaw) - cab.yaw
    length, width, height = (float(v) for v in est.size)
    half_along = abs(length / 2 * math.cos(rel)) + abs(width / 2 * math.sin(rel))
    half_across = abs(length / 2 * math.sin(rel)) + abs(width / 2 * math.cos(rel))
    top = float(est.position[2]) + height / 2
    return _Footprint(name, along, across - cab.bay_across(drawer), half_along, half_across, top)


def _in_drawer(perception, drawer: str, held: set[str]) -> dict[str, _Footprint]:
    cab = perception.furniture.cabinet_of(drawer)
    out = {}
    for name in perception.names:
        est = perception.estimate(name)
        if name in held or est is None or est.inside != drawer or est.size is None:
            continue
        out[name] = _footprint(cab, drawer, name, est)
    return out


def side_room(perception, drawer: str, item: str, held: set[str] = frozenset()) -> list[SideRoom] | None:
    """The room on each side of ``item`` lying in ``drawer`` (perception's estimates; the worst obstacle per
    side), [+across, -across]; None when the item is not seen in the drawer or has no grasp."""
    cab = perception.furniture.cabinet_of(drawer)
    est = perception.estimate(item)
    if est is None or est.grasp is None or est.inside != drawer:
        return None
    others = _in_drawer(perception, drawer, held | {item})
    me = _footprint(cab, drawer, item, est)
    opening = min(float(est.grasp.opening), float(est.grasp.width) + DRAWER_FIT_CLEARANCE_M)
    clearance = opening / 2 - float(est.grasp.width) / 2
    grasp_z = float(est.grasp.position[2])
    wall = cab.interior[2] - WALL_INSET_M
    wall_top = cab.floor_z + DRAWER_WALL_TOP_M
    out = []
    for sign in (1, -1):
        side = sign * me.across + me.half_across  # the item's side, measured outward
        best = SideRoom(
            sign, wall - side, clearance + finger_outer_m(wall_top - grasp_z) + ROOM_MARGIN_M, None
        )
        for o in others.values():
            if abs(o.along - me.along) > o.half_along + FINGER_PAD_HALF_M + ROOM_MARGIN_M:
                continue  # in front of or behind the item: not beside the fingers
            near = sign * o.across - o.half_across  # its face toward the item, measured outward
            if near < side - 0.002:
                continue  # on the other side
            room = SideRoom(
                sign, near - side, clearance + finger_outer_m(o.top - grasp_z) + ROOM_MARGIN_M, o.name
            )
            if room.short > best.short:
                best = room
        out.append(best)
    return out


def room_moves(perception, drawer: str, item: str, held: set[str] = frozenset()) -> list[tuple[str, float]]:
    """The slides (object, shift across the drawer in m, + toward the drawer's +across) that give ``item``
    room for a grasp: none when it has room; else the item slid away from the side short of room, and first
    the object beside it pushed toward its own wall when that side would then be short (as far as that
    object has room). Each shift is at most SLIDE_MAX_M."""
    rooms = side_room(perception, drawer, item, held)
    if rooms is None:
        return []
    plus, minus = rooms
    if plus.short <= 0 and minus.short <= 0:
        return []
    tight, other = (plus, minus) if plus.short >= minus.short else (minus, plus)
    move = min(SLIDE_MAX_M, tight.short + SLIDE_EXTRA_M)
    moves: list[tuple[str, float]] = []
    after = other.short + move  # the other side gives up what the item moves toward it
    if after > 0 and other.what is not None:
        # push the neighbour toward its wall: as far as its own room there allows (it is picked later, and
        # slid back then)
        cab = perception.furniture.cabinet_of(drawer)
        est = perception.estimate(other.what)
        fp = _footprint(cab, drawer, other.what, est)
        wall = cab.interior[2] - WALL_INSET_M
        free = wall - (other.sign * fp.across + fp.half_across) - 0.002
        push = max(0.0, min(SLIDE_MAX_M, after + SLIDE_EXTRA_M, free))
        if push > 0.001:
            moves.append((other.what, other.sign * push))
            after -= push
    if after > 0:
        move = max(0.0, move - after)  # as much as the other side allows
    if move > 0.001:
        moves.append((item, -tight.sign * move))
    return moves


@register("MakeRoom")
class MakeRoom(GoalLeaf):
    """Give ``item``, lying in an open ``drawer``, room for ``arm``'s top-down grasp (``room_moves``): for each
    slide, close the fingers, come down on the object's top, press on it PRESS_M and drag it across the
    drawer, then rise. SUCCESS at once when the item has room (most picks); also when a slide ends short
    (the grasp then tries with the room there is). FAILURE on a collision, or when a phase takes longer than
    ``timeout_s``.
    """

    def __init__(self, name: str, arm: str, item: str, drawer: str, timeout_s: float = 4.0):
        super().__init__(name)
        self.arm, self.item, self.drawer, self.timeout_s = arm, item, drawer, timeout_s
        self.goal = None

    def initialise(self) -> None:
        held = {g.item for a, g in self.ctx.grips.items() if a != self.arm}
        p = self.ctx.perception
        self.moves = room_moves(p, self.drawer, self.item, held) if p.furniture is not None else []
        self.phase, self.t_phase = "next", self.now()
        self.slid: list[str] = []
        self.feedback_message = f"{self.arm}: room beside {self.item}: " + (
            ", ".join(f"slide {n} {s * 100:+.1f} cm" for n, s in self.moves) or "enough"
        )
        if self.moves:
            self.ctx.events("room", self.feedback_message)

    def _start_slide(self) -> bool:
        name, shift = self.moves.pop(0)
        est = self.ctx.perception.estimate(name)
        if est is None:
            return False
        cab = self.ctx.perception.furniture.cabinet_of(self.drawer)
        self.name_now = name
        self.quat = top_down_quat(float(est.yaw))
        top = float(est.position[2]) + float(est.size[2]) / 2
        self.press_z = top + FINGERTIP_BELOW_M - PRESS_M
        self.start_xy = np.asarray(est.position, float)[:2].copy()
        across = np.array([*cab.from_axes(0.0, 1.0), 0.0])
        self.shift = shift
        self.end_xy = self.start_xy + shift * across[:2]
        # between slides the fingertips pass over the drawer's walls, not along their tops
        wall_top = cab.floor_z + DRAWER_WALL_TOP_M
        self.hover_z = max(top, wall_top) + FINGERTIP_BELOW_M + HOVER_M
        self.ctx.robots.set_gripper(self.arm, 0.0)
        self.ctx.motion.reset(self.ctx.arm_index(self.arm))
        self.ctx.headed[self.arm] = np.array([*self.start_xy, self.hover_z])  # for the other arms
        self._set_phase("above")
        return True

    def _set_phase(self, phase: str) -> None:
        self.phase, self.t_phase = phase, self.now()
        self.best = (float("inf"), self.now())

    def _target(self) -> np.ndarray:
        xy = self.end_xy if self.phase in ("slide", "rise") else self.start_xy
        if self.phase == "slide":  # a carrot along the slide, so the hand keeps pressing on the way
            return np.array([*xy, self.press_z])
        z = self.press_z if self.phase == "press" else self.hover_z
        return np.array([*xy, z])

    def update(self) -> Status:
        ctx, arm = self.ctx, self.arm
        if self.phase == "next":
            while self.moves:
                if self._start_slide():
                    break
            else:
                self.feedback_message = f"{arm}: room beside {self.item}" + (
                    f" (slid {', '.join(self.slid)})" if self.slid else ""
                )
                ctx.robots.hold(arm)
                return Status.SUCCESS
        if (hit := self.collided(f"making room beside {self.item}", self.item, self.drawer)) is not None:
            return hit
        state = ctx.robots.state(arm)
        goal = self._target()
        self.goal = goal, self.quat
        err = float(np.linalg.norm(state.ee_pos - goal))
        now = self.now()
        if err < self.best[0] - 0.001:
            self.best = (err, now)
        stalled = now - self.best[1] > 0.4
        if self.phase == "above" and err < 0.006:
            self._set_phase("press")
        elif self.phase == "press" and (err < 0.002 or (stalled and state.ee_pos[2] < self.hover_z - 0.01)):
            self._set_phase("slide")  # on the item: it holds the hand up short of the press depth
        elif self.phase == "slide" and (np.linalg.norm(state.ee_pos[:2] - self.end_xy) < 0.002 or stalled):
            self._set_phase("rise")
        elif self.phase == "rise" and state.ee_pos[2] > self.hover_z - 0.005:
            self.slid.append(f"{self.name_now} {self.shift * 100:+.1f} cm")
            self._set_phase("next")
            ctx.robots.hold(arm)
            return Status.RUNNING
        if now - self.t_phase > self.timeout_s:
            if self.phase in ("slide", "rise"):  # slid as far as it would go: grasp with that room
                self._set_phase("rise" if self.phase == "slide" else "next")
                return Status.RUNNING
            return self.failed(
                FailureReason.MOTION_TIMEOUT,
                f"{arm}: making room beside {self.item}: {self.phase} not done in {self.timeout_s:.0f} s",
                item=self.item,
                place=self.drawer,
            )
        if self.phase == "slide":
            speed = SLIDE_SPEED_M_S
        elif self.phase == "press":
            speed = 0.05
        else:
            speed = None
        step_toward(ctx, arm, (self._target(), self.quat), speed)
        self.feedback_message = f"{arm}: making room beside {self.item}: {self.phase} {self.name_now}"
        return Status.RUNNING

"""Where a motion leaf is going, as a spec read from the scenario's bindings.

A spec is resolved against perception (never ground truth) each time the leaf starts or its guard says the
watched object moved. Kinds (one key each):

    {grasp: ITEM, offset: [dx, dy, dz]}     top-down antipodal grasp of a perceived item
    {handle: DRAWER, offset: [...]}         the drawer's pull tab
    {place_on: SURFACE, item: ITEM}         release pose for the held item above a surface's centre (the
                                            desk: a free spot between the arms, for a handover; a desk
                                            region: a free spot in its rectangle)
    {put_in: CONTAINER, item: ITEM}         release pose above a box (aligned with it) or low in an open
                                            drawer (the item's long side along it)
    {lift: DZ}                              straight up from where the leaf started
    {park: true}                            the arm's parking pose, out of the overhead camera's way
    {pose: [x, y, z, yaw]}                  a fixed top-down pose
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.finger import DRAWER_FIT_CLEARANCE_M, DRAWER_WALL_TOP_M, WALL_INSET_M, finger_outer_m
from vlinbt.errors import ConfigError
from vlinbt.furniture import DeskRegion
from vlinbt.geometry import quat_rotate, top_down_quat, yaw_of_quat
from vlinbt.sim.panda import JOINT_UPPER, ArmState

__all__ = ["TargetSpec", "parse_target", "TARGET_KINDS", "Pose"]

Pose = tuple[np.ndarray, np.ndarray]
TARGET_KINDS = ("grasp", "handle", "place_on", "put_in", "lift", "park", "pose", "out_of")
BOX_DROP_M = 0.03  # item bottom above the box's outer bottom when let go (its floor is ~6 mm thick)
DESK = "desk"
HANDOVER_X = 0.40  # the desk handover spot: this far in front of the arms' bases (m)
HANDOVER_CLEAR_M = 0.14  # and at least this far from any perceived object's centre
RELEASE_CLEARANCE_M = 0.002  # how far above its support a held item is let go (a drop shifts it)
OUT_OF_CLEAR_M = 0.015  # an item drawn out of a drawer ends this far in front of the cabinet's front
# into a drawer the item is let go low, its bottom this far above the drawer's floor (below the walls'
# top, 4.4 cm up, so it cannot land on them), over the middle of the part of the drawer out of the
# cabinet; the hand's body stays above the walls
DRAWER_DROP_M = 0.015
DRAWER_APPROACH_M = 0.05  # over an open drawer the hand comes down from at most this far above the release
# but never lower than with the held item's bottom this far over the drawer's front (carried lower, the item
# meets the front on its way in and pushes the drawer shut)
DRAWER_CARRY_CLEAR_M = 0.02
# the held item's ends stay this far inside the open part of the drawer: off its front panel, and out from
# under the cabinet's top, which it would meet coming down from straight above
DRAWER_END_CLEAR_M = 0.004
# a grasp is moved along the item (at most to GRASP_END_M from its end) so that the hand, GRASP_HAND_HALF_M
# about the grasp (along its x, the item's long side; across, the fingers' and the hand's width), stays
# TAB_CLEAR_M off a pull tab's cross bar (TAB_BAR_HALF_M along and across the cabinet), which a drawer pulled
# out far puts over the desk
GRASP_END_M = 0.03
GRASP_HAND_HALF_M = (0.03, 0.105)
TAB_BAR_HALF_M = (0.007, 0.03)
TAB_CLEAR_M = 0.008
WALL_CLEAR_M = 0.002  # a finger next to a drawer's wall stays this far off its inside
TAB_TOP_Z_M = 0.105  # the bar's top over the desk: a grasp well above it meets no tab
TAB_BOTTOM_Z_M = 0.075  # the bar's underside: an item held with its bottom above it passes over


def _wrap(a: float) -> float:
    """An angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


WRIST_MARGIN_RAD = 0.3  # the last joint's predicted angle stays this far inside its (symmetric) limits


def nearest_equivalent_yaw(yaw: float, reference: float, wrist: float | None = None) -> float:
    """A half-turn-symmetric grasp: yaw or yaw+pi, the nearer to ``reference`` (the hand's yaw now) unless its
    turn takes the ``wrist`` (last joint; a top-down hand turns by minus it) past its limits (tests/behaviours/test_wrist_yaw.py)."""
    best = yaw  # the nearer, in exactly this arithmetic: a last-bit change of a yaw can change a run
    for k in (-2, -1, 1, 2):
        cand = yaw + k * math.pi
        if abs(_wrap(cand - reference)) < abs(_wrap(best - reference)):
            best = cand
    nearer, other = _wrap(best), _wrap(best + math.pi)
    fits = [
        wrist is None or abs(wrist - _wrap(c - reference)) <= JOINT_UPPER[6] - WRIST_MARGIN_RAD
        for c in (nearer, other)
    ]
    return other if fits == [False, True] else nearer


@dataclass
class TargetSpec:
    kind: str
    subject: Any = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    item: str | None = None

    @property
    def watch(self) -> str | None:
        """The perceived object whose movement should re-target the motion (None: nothing to watch)."""
        if self.kind == "place_on" and self.subject == DESK:
            return None  # the desk does not move; the spot on it is chosen once, when the leaf starts
        return self.subject if self.kind in ("grasp", "handle", "place_on", "put_in") else None

    def describe(self) -> str:
        if self.kind in ("lift",):
            return f"lift {self.subject:.2f} m"
        if self.kind == "park":
            return "park"
        return f"{self.kind} {self.subject}"

    def resolve(self, ctx: RunContext, arm: str, start: ArmState) -> Pose | None:
        """World (pos, quat) of the grasp frame, or None when perception cannot say yet."""
        p = ctx.perception
        ref_yaw = yaw_of_quat(start.ee_quat)
        if self.kind == "grasp":
            est = p.estimate(self.subject)
            if est is None or est.grasp is None:
                return None
            yaw = nearest_equivalent_yaw(yaw_of_quat(est.grasp.quat), ref_yaw, start.q[6])
            pos = _clear_of_pull_tabs(ctx, np.asarray(est.grasp.position, float), yaw, est.size)
            pos = _clear_of_drawer_wall(ctx, pos, yaw, est)
            return pos + self.offset, top_down_quat(yaw)
        if self.kind == "handle":
            d = p.drawer(self.subject)
            if d is None or d.handle_grasp is None:
                return None
            yaw = nearest_equivalent_yaw(yaw_of_quat(d.handle_grasp.quat), ref_yaw, start.q[6])
            return np.asarray(d.handle_grasp.position, float) + self.offset, top_down_quat(yaw)
        if self.kind in ("place_on", "put_in"):
            return self._release_pose(ctx, arm, start, ref_yaw)
        if self.kind == "lift":
            shift = _out_from_under_tabs(ctx, arm, start) if float(self.subject) > 0 else np.zeros(3)
            return start.ee_pos + shift + np.array([0.0, 0.0, float(self.subject)]), start.ee_quat.copy()
        if self.kind == "out_of":
            return self._out_of_drawer(ctx, arm, start)
        if self.kind == "park":
            return ctx.park_poses[arm]
        if self.kind == "pose":
            x, y, z, yaw = self.subject
            return np.array([x, y, z]) + self.offset, top_down_quat(yaw)
        raise AssertionError(self.kind)

    def _out_of_drawer(self, ctx: RunContext, arm: str, start: ArmState) -> Pose | None:
        """The hand's start pose drawn out of the cabinet (along its pull axis, drawers open that way) until
        the held item's footprint ends OUT_OF_CLEAR_M in front of the cabinet's front (from the furniture map),
        without pushing it into the drawer's own front; the start pose when it is clear already. An item
        picked from an open drawer can lie partly under the cabinet's top: lifting it straight up hits
        the top and tilts it in the hand."""
        d = ctx.perception.drawer(self.subject)
        grip = ctx.grips.get(arm)
        est = ctx.perception.estimate(grip.item) if grip is not None else None
        if d is None:
            return None
        pose = start.ee_pos.copy(), start.ee_quat.copy()
        if grip is None or est is None:
            return pose
        cab = ctx.perception.furniture.cabinet_of(self.subject)
        hx, hy = quat_rotate(start.ee_quat, [1.0, 0.0, 0.0]), quat_rotate(start.ee_quat, [0.0, 1.0, 0.0])
        centre = cab.axes(start.ee_pos + grip.offset_in_hand[0] * hx + grip.offset_in_hand[1] * hy)[0]
        yaw = yaw_of_quat(start.ee_quat) + grip.yaw_in_hand - cab.yaw  # in the cabinet's axes
        reach_x = abs(est.size[0] / 2 * math.cos(yaw)) + abs(est.size[1] / 2 * math.sin(yaw))
        drawer_front = cab.front_along - d.opening + cab.interior[0]  # the inside of the drawer's front
        need = centre + reach_x - (cab.front_along - OUT_OF_CLEAR_M)
        room = centre - reach_x - (drawer_front + 0.005)
        shift = max(0.0, min(need, room))
        return pose[0] + shift * cab.pull_axis, pose[1]

    def _release_pose(self, ctx: RunContext, arm: str, start: ArmState, ref_yaw: float) -> Pose | None:
        p = ctx.perception
        grip = ctx.grips.get(arm)
        height_in_hand = grip.height_in_hand if grip else 0.02
        furniture = p.furniture
        into_drawer = self.kind == "put_in" and furniture.is_drawer(self.subject)
        offset = self.offset
        region = furniture.region(self.subject) if self.kind == "place_on" else None
        if into_drawer:
            d = p.drawer(self.subject)
            if d is None or d.interior_center is None:
                return None
            cab = furniture.cabinet_of(self.subject)
            centre, top = np.asarray(d.interior_center, float), d.floor_z + DRAWER_DROP_M
            held = p.estimate(grip.item) if grip is not None else None
            if held is not None:
                centre = _along_open_drawer(cab, d.opening, centre, max(held.size[0], held.size[1]))
            yaw_t = ref_yaw
            if grip is not None:
                # the held item's long side along the drawer (along its cabinet's axis): the part of a
                # drawer out of the cabinet is longer (16-17 cm) than it is wide inside (17 cm minus the hand)
                yaw_t = nearest_equivalent_yaw(
                    furniture.cabinet_of(self.subject).yaw - grip.yaw_in_hand, ref_yaw, start.q[6]
                )
            if offset[2] > DRAWER_APPROACH_M:
                offset = np.array([offset[0], offset[1], DRAWER_APPROACH_M])
            if offset[2] > 0:  # the approach: the item's bottom clears the drawer's front
                clear = cab.front_top_z + DRAWER_CARRY_CLEAR_M - (top + RELEASE_CLEARANCE_M)
                offset = np.array([offset[0], offset[1], max(offset[2], clear)])
        elif self.kind == "place_on" and (self.subject == DESK or region is not None):
            # the desk is no perceived object: set the item down between the arms, where either can pick
            # it up (a handover), clear of what perception sees on the desk; in a region, in its rectangle
            centre, top, yaw_t = (
                _free_desk_spot(ctx, region, grip.item if grip is not None else None),
                0.0,
                ref_yaw,
            )
        else:
            est = p.estimate(self.subject)
            if est is None:
                return None
            centre = np.asarray(est.position, float)
            top = centre[2] + est.size[2] / 2
            yaw_t = ref_yaw
            if self.kind == "put_in" and grip is not None:
                # align the held item's long side with the box's long side
                yaw_t = nearest_equivalent_yaw(est.yaw + grip.yaw_in_hand, ref_yaw, start.q[6])
        z = top + RELEASE_CLEARANCE_M + height_in_hand
        if self.kind == "put_in" and not into_drawer:
            # into the box, not onto its rim: the item's bottom BOX_DROP_M above the box's bottom (a drop
            # from rim height makes it bounce several cm); the hand's body stays above the rim
            z = centre[2] - est.size[2] / 2 + BOX_DROP_M + height_in_hand
        quat = top_down_quat(yaw_t)
        xy = centre[:2].copy()
        if grip is not None:
            # put the item's centre, not the grasp frame, over the centre. Along the fingers (hand x) the
            # item sits where CheckGrasp saw it; across them (hand y) where the fingers are now: the two
            # finger joints are independent, so the item slides between them while it is carried (1-2 cm
            # measured), and proprioception tracks that where a camera, the hand in the way, cannot
            dx = grip.offset_in_hand[0]
            dy = ctx.robots.state(arm).grip_centre_y
            xy -= dx * quat_rotate(quat, [1.0, 0.0, 0.0])[:2] + dy * quat_rotate(quat, [0.0, 1.0, 0.0])[:2]
        return np.array([xy[0], xy[1], z]) + offset, quat


def _hand_meets_tab(pos: np.ndarray, yaw: float, bar: np.ndarray, cab) -> bool:
    """Whether a top-down hand at ``pos`` turned by ``yaw`` (its x along the item's long side) covers any
    part of the pull tab's cross bar centred at ``bar`` (GRASP_HAND_HALF_M, TAB_CLEAR_M around it)."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = GRASP_HAND_HALF_M
    for du in (-TAB_BAR_HALF_M[0], 0.0, TAB_BAR_HALF_M[0]):
        for dv in np.linspace(-TAB_BAR_HALF_M[1], TAB_BAR_HALF_M[1], 5):
            q = bar[:2] + cab.from_axes(du, dv) - cab.from_axes(0.0, 0.0)  # a point of the bar
            rx, ry = q[0] - pos[0], q[1] - pos[1]
            if abs(c * rx + s * ry) <= hx + TAB_CLEAR_M and abs(-s * rx + c * ry) <= hy + TAB_CLEAR_M:
                return True
    return False


def _clear_of_pull_tabs(ctx: RunContext, pos: np.ndarray, yaw: float, size) -> np.ndarray:
    """A grasp at ``pos`` moved along the item's long side (the hand's x) until the hand clears the pull
    tabs of the perceived open drawers, at most to GRASP_END_M from the item's end; ``pos`` unchanged when
    it clears them already, or when no shift within the item does. A drawer pulled far out puts its tab
    over the desk in front of the cabinet, where a hand coming down on an item would meet it."""
    p = ctx.perception
    furniture = p.furniture
    if furniture is None or pos[2] > TAB_TOP_Z_M + 0.06:
        return pos
    bars = []
    for name in furniture.drawers:
        d = p.drawer(name)
        if d is not None and d.handle_position is not None:
            bars.append((np.asarray(d.handle_position, float), furniture.cabinet_of(name)))
    if not bars or not any(_hand_meets_tab(pos, yaw, b, cab) for b, cab in bars):
        return pos
    along = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    room = max(0.0, max(float(size[0]), float(size[1])) / 2 - GRASP_END_M)
    for k in range(1, int(room / 0.005) + 1):
        for sign in (1.0, -1.0):
            cand = pos + sign * k * 0.005 * along
            if not any(_hand_meets_tab(cand, yaw, b, cab) for b, cab in bars):
                return cand
    return pos


def _out_from_under_tabs(ctx: RunContext, arm: str, start: ArmState) -> np.ndarray:
    """How far (world, m) a lift moves the hand first, toward the robots along a cabinet's pull axis or
    sideways, whichever is shorter, so that the held item's footprint comes out from under the cross bar
    of a perceived drawer's pull tab (by TAB_CLEAR_M): lifted straight up, an item partly under the bar of a drawer pulled far out meets it and
    turns in the hand. Zero when nothing is held low enough to meet a bar, or no bar is over the item."""
    grip = ctx.grips.get(arm)
    p = ctx.perception
    furniture = p.furniture
    est = p.estimate(grip.item) if grip is not None else None
    if furniture is None or est is None or start.ee_pos[2] - grip.height_in_hand > TAB_BOTTOM_Z_M:
        return np.zeros(3)
    hx, hy = quat_rotate(start.ee_quat, [1.0, 0.0, 0.0]), quat_rotate(start.ee_quat, [0.0, 1.0, 0.0])
    centre = start.ee_pos + grip.offset_in_hand[0] * hx + grip.offset_in_hand[1] * hy
    yaw = yaw_of_quat(start.ee_quat) + grip.yaw_in_hand
    best = np.zeros(3)
    for name in furniture.drawers:
        d = p.drawer(name)
        if d is None or d.handle_position is None:
            continue
        cab = furniture.cabinet_of(name)
        along, across = cab.axes(centre[:2])
        bar_along, bar_across = cab.axes(np.asarray(d.handle_position, float)[:2])
        rel = yaw - cab.yaw  # the item's half extents along and across the cabinet's axes
        half_a = abs(est.size[0] / 2 * math.cos(rel)) + abs(est.size[1] / 2 * math.sin(rel))
        half_c = abs(est.size[0] / 2 * math.sin(rel)) + abs(est.size[1] / 2 * math.cos(rel))
        side = half_c + TAB_BAR_HALF_M[1] + TAB_CLEAR_M - abs(across - bar_across)
        if side <= 0 or along >= bar_along:
            continue
        # out toward the robots until the item's far end is TAB_CLEAR_M short of the bar's near face, or
        # sideways off the bar, whichever is the shorter way out
        need = along + half_a - (bar_along - TAB_BAR_HALF_M[0] - TAB_CLEAR_M)
        if need <= 0:
            continue
        if side < need:
            away = math.copysign(1.0, across - bar_across) if across != bar_across else 1.0
            move = np.array([*(side * away * cab.from_axes(0.0, 1.0)), 0.0])
        else:
            move = need * cab.pull_axis
        if float(np.linalg.norm(move)) > float(np.linalg.norm(best)):
            best = move
    return best


def _clear_of_drawer_wall(ctx: RunContext, pos: np.ndarray, yaw: float, est) -> np.ndarray:
    """A grasp on an item lying in a drawer near its wall, moved across (the hand's y) toward the drawer's
    middle until the fingers, opened as ``Gripper(fit=...)`` opens them there, clear the wall by
    WALL_CLEAR_M at its top (the finger's taper there: ``behaviours.room``), by at most what the opening leaves beside the item (less 1 mm): a
    finger coming down on the wall's top holds the hand up."""
    furniture = ctx.perception.furniture
    inside = est.inside
    if furniture is None or not inside or not furniture.is_drawer(inside) or est.grasp is None:
        return pos
    cab = furniture.cabinet_of(inside)
    across = cab.axes(pos[:2])[1] - cab.bay_across(inside)
    spread = abs(math.cos(yaw - cab.yaw))
    opening = min(float(est.grasp.opening), float(est.grasp.width) + DRAWER_FIT_CLEARANCE_M)
    finger = finger_outer_m(
        cab.floor_z + DRAWER_WALL_TOP_M - float(est.grasp.position[2])
    )  # at the wall's top
    wall = cab.interior[2] - WALL_INSET_M
    over = abs(across) + (opening / 2 + finger) * spread - (wall - WALL_CLEAR_M)
    room = max(0.0, (opening - float(est.grasp.width)) / 2 - 0.001)
    if over <= 0 or spread < 1e-3:
        return pos
    shift = min(over / spread, room)
    hand_y = np.array([-math.sin(yaw), math.cos(yaw)])
    inward = -math.copysign(1.0, across) * cab.from_axes(0.0, 1.0)  # toward the drawer's middle
    sign = 1.0 if float(np.dot(hand_y, inward)) >= 0 else -1.0
    out = pos.copy()
    out[:2] += sign * shift * hand_y
    return out


def _along_open_drawer(cab, opening: float, centre: np.ndarray, length: float) -> np.ndarray:
    """Where along an open drawer an item ``length`` m long, its long side along the drawer, is let go:
    perception's centre of the drawer's open part (``centre``), moved along the cabinet's axis until both
    ends are DRAWER_END_CLEAR_M inside the open part (off the drawer's front panel, out from under the
    cabinet's top); midway when the open part is too short for that."""
    front = cab.front_along - opening + cab.interior[0]  # the inside of the drawer's front
    lo = front + DRAWER_END_CLEAR_M + length / 2
    hi = cab.front_along - DRAWER_END_CLEAR_M - length / 2
    along, across = cab.axes(centre[:2])
    along = min(max(along, lo), hi) if lo <= hi else (lo + hi) / 2
    return np.array([*cab.from_axes(along, across), centre[2]])


def _free_desk_spot(ctx: RunContext, region: DeskRegion | None = None, item: str | None = None) -> np.ndarray:
    """A point on the desk midway between the arms' bases, HANDOVER_X in front of them (in a ``region``:
    its centre), moved along the desk's x (then y) until no perceived object is within HANDOVER_CLEAR_M of
    it (in a region, only to spots inside it), nor the spot another arm is carrying its item to.

    ``item``: what this arm carries there. Its spot is kept in ``ctx.desk_spots`` while it is carried and
    reused as long as nothing perceived comes near it, so two arms setting items down at once each keep
    their own spot (first come, first kept) and do not trade spots from tick to tick."""
    if region is not None:
        x0, mid_y = region.xy
    else:
        bases = [ctx.robots.state(a).base_pos for a in ctx.arm_names]
        mid_y = float(np.mean([b[1] for b in bases]))
        x0 = float(np.mean([b[0] for b in bases])) + HANDOVER_X
    held = {g.item for g in ctx.grips.values()}
    seen = []
    perception = ctx.perception
    for name in perception.names:
        if name in held:
            continue  # what the hands carry is not on the desk
        pose = perception.pose(name)
        if pose is not None:
            seen.append(np.asarray(pose[0][:2], float))
    for other in [k for k in ctx.desk_spots if k not in held]:
        del ctx.desk_spots[other]  # set down (or dropped): its spot is perceived, or free again
    kept = ctx.desk_spots.get(item) if item is not None else None
    if (
        kept is not None
        and (region is None or region.contains(kept[:2]))  # a new plan may ask for another region
        and all(np.hypot(*(kept[:2] - q)) >= HANDOVER_CLEAR_M for q in seen)
    ):
        return kept.copy()
    seen += [s[:2] for k, s in ctx.desk_spots.items() if k != item]
    spot = _desk_spot_clear_of(seen, x0, mid_y, region)
    if item is not None:
        ctx.desk_spots[item] = spot.copy()
    return spot


def _desk_spot_clear_of(
    seen: list[np.ndarray], x0: float, mid_y: float, region: DeskRegion | None
) -> np.ndarray:
    """The first of the candidate spots around (x0, mid_y) at least HANDOVER_CLEAR_M from every point of
    ``seen`` (and inside ``region``), as (x, y, 0)."""
    for dx, dy in (
        (0, 0),
        (-0.08, 0),
        (0.08, 0),
        (-0.16, 0),
        (0, -0.12),
        (0, 0.12),
        (-0.08, -0.12),
        (-0.08, 0.12),
    ):
        spot = np.array([x0 + dx, mid_y + dy])
        if region is not None and not region.contains(spot):
            continue
        if all(np.hypot(*(spot - q)) >= HANDOVER_CLEAR_M for q in seen):
            return np.array([spot[0], spot[1], 0.0])
    return np.array([x0, mid_y, 0.0])  # crowded: the first choice, as the planner asked for the desk


def parse_target(raw: Any, where: str) -> TargetSpec:
    """Build a TargetSpec from its binding form; ConfigError names the binding on bad input."""
    if not isinstance(raw, dict):
        raise ConfigError(
            f"{where}: target: expected a mapping with one of {', '.join(TARGET_KINDS)}, got {raw!r}"
        )
    kinds = [k for k in raw if k in TARGET_KINDS]
    extra = [k for k in raw if k not in TARGET_KINDS + ("offset", "item")]
    if len(kinds) != 1 or extra:
        raise ConfigError(
            f"{where}: target: expected exactly one of {', '.join(TARGET_KINDS)} (plus offset/item), got keys {list(raw)}"
        )
    kind = kinds[0]
    subject = raw[kind]
    offset = np.zeros(3)
    if "offset" in raw:
        off = raw["offset"]
        if not (
            isinstance(off, (list, tuple)) and len(off) == 3 and all(isinstance(v, (int, float)) for v in off)
        ):
            raise ConfigError(f"{where}: target.offset: expected [dx, dy, dz], got {off!r}")
        offset = np.array(off, float)
    if kind == "lift" and not isinstance(subject, (int, float)):
        raise ConfigError(f"{where}: target.lift: expected a height in m, got {subject!r}")
    if kind == "pose" and not (isinstance(subject, (list, tuple)) and len(subject) == 4):
        raise ConfigError(f"{where}: target.pose: expected [x, y, z, yaw], got {subject!r}")
    if kind in ("grasp", "handle", "place_on", "put_in", "out_of") and not isinstance(subject, str):
        raise ConfigError(f"{where}: target.{kind}: expected an object name, got {subject!r}")
    return TargetSpec(kind, subject, offset, raw.get("item"))

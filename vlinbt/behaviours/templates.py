"""Subtree templates for the office's actions, registered like leaves: a binding may say
``- Pick: {arm: $arm, item: $item}`` instead of spelling out the leaves. Each returns the ``Step``s it
expands to (what a binding's ``steps`` say, typed), so the viewer shows every leaf.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from vlinbt.behaviours.registry import register

__all__ = ["Step", "pick", "place", "put_in", "open_drawer", "close_drawer"]

OPEN = 0.08  # gripper fully open (m)
# the release descent comes straight down over the place, a carrot at most this far below the hand
DESCEND_LEAD_M = 0.03
# the set-down slows as it closes in: at most this hand speed SET_DOWN_ZONE_M above the release pose,
# proportionally less below (Reach's approach_speed), so the item meets its support gently
SET_DOWN_SPEED_M_S = 0.10
SET_DOWN_ZONE_M = 0.03
# an item picked from a drawer first rises this far: its bottom clears the drawer's 4.4 cm walls, its top
# stays below the cabinet's top (14 cm over the desk) for a mouse or a remote lying on the drawer's floor
DRAWER_WALL_CLEAR_M = 0.055
# over an item in a drawer the hand lines up this closely before it comes down (Reach's descend_align: half)
DRAWER_ABOVE_TOL_M = 0.006


@dataclass(frozen=True)
class Step:
    """One step of a subtree: the registered leaf (or template) ``leaf``, the parameters it is built with,
    and the node's ``name`` (None: the builder numbers it and names it from its leaf and key arguments).
    A binding's step ``- Reach: {arm: left, target: {lift: 0.1}, name: up}`` is
    ``Step("Reach", {"arm": "left", "target": {"lift": 0.1}}, "up")``."""

    leaf: str
    params: dict[str, Any] = field(default_factory=dict)
    name: str | None = None


def _park(arm: str) -> Step:
    return Step(
        "Reach", {"arm": arm, "target": {"park": True}, "tolerance": 0.05, "orient_tolerance": 0.3}, "park"
    )


def _retreat(arm: str, lift: float) -> list[Step]:
    up = {"arm": arm, "target": {"lift": lift}, "tolerance": 0.04, "orient_tolerance": 0.3}
    return [Step("Reach", up, "up"), _park(arm)]


@register("Pick")
def pick(
    arm: str, item: str, approach_m: float = 0.10, lift_m: float = 0.15, drawer: str | None = None
) -> list[Step]:
    """Open, reach above the item, descend to its grasp, close, check the grasp, lift holding it.

    From a ``drawer``, the item is first given room for the fingers (``MakeRoom``: slid across when it lies
    too near a wall or the item beside it) and the hand comes down only once lined up over it; the lift is
    in three moves: up until the item clears the drawer's walls, out along the drawer (the item may lie
    partly under the cabinet's top), then up the rest of the way."""
    lift = {"arm": arm, "tolerance": 0.03, "holding": item}
    if drawer is None:
        # an item partly under a drawer's pull tab is drawn out from under it before it rises (targets)
        lifts = [Step("Reach", {**lift, "target": {"lift": lift_m}, "slide_first": True}, "lift")]
    else:
        # tight tolerances: these moves are a few centimetres, and stopping short is what hits the top
        tight = {**lift, "tolerance": 0.006}
        lifts = [
            Step("Reach", {**tight, "target": {"lift": DRAWER_WALL_CLEAR_M}}, "lift in drawer"),
            Step("Reach", {**tight, "target": {"out_of": drawer}}, f"out of {drawer}"),
            Step("Reach", {**lift, "target": {"lift": lift_m - DRAWER_WALL_CLEAR_M}}, "lift"),
        ]
    at_grasp = {
        "arm": arm,
        "target": {"grasp": item},
        "tolerance": 0.004,
        "settle_tolerance": 0.008,
        # straight down from above: a diagonal descent into an open drawer pushes it shut
        "descend_lead": DESCEND_LEAD_M,
    }
    above = {"arm": arm, "target": {"grasp": item, "offset": [0.0, 0.0, approach_m]}, "tolerance": 0.02}
    room = []
    if drawer is not None:
        # beside a drawer's wall or another item a finger has millimetres to spare: slide the item clear
        # first (behaviours.room), come down only once over the grasp (no diagonal into the drawer)
        room = [Step("MakeRoom", {"arm": arm, "item": item, "drawer": drawer}, f"room beside {item}")]
        above["tolerance"] = DRAWER_ABOVE_TOL_M
        at_grasp["descend_align"] = DRAWER_ABOVE_TOL_M / 2
    return [
        *room,
        Step("Gripper", {"arm": arm, "width": OPEN, "fit": item}),
        Step("Reach", above, "above item"),
        Step("Reach", at_grasp, "at grasp"),
        Step("Gripper", {"arm": arm, "width": 0.0}, "close on item"),
        Step("CheckGrasp", {"arm": arm, "item": item}),
        *lifts,
    ]


def _release(
    arm: str,
    item: str,
    kind: str,
    place: str,
    approach_m: float,
    tolerance: float,
    approach_tol: float = 0.02,
    settle_tolerance: float | None = None,
    settle_z: float | None = None,
    settle_orient: float | None = None,
    climb_first: bool = False,
) -> list[Step]:
    above = {
        "arm": arm,
        "target": {kind: place, "item": item, "offset": [0.0, 0.0, approach_m]},
        "tolerance": approach_tol,
        # carried across at the height it was lifted to, then down over the place: the policy's own
        # diagonal path can knock the item against a drawer's front on the way out
        "descend_lead": DESCEND_LEAD_M,
        "holding": item,
    }
    if climb_first:
        above["climb_first"] = True
    settle = {
        "settle_tolerance": settle_tolerance,
        "settle_z": settle_z,
        "settle_orient_tolerance": settle_orient,
    }
    down = {
        "arm": arm,
        "target": {kind: place, "item": item},
        "tolerance": tolerance,
        "descend_lead": DESCEND_LEAD_M,
        "approach_speed": SET_DOWN_SPEED_M_S,
        "approach_zone": SET_DOWN_ZONE_M,
        **{k: v for k, v in settle.items() if v is not None},
        "holding": item,
    }
    return [
        Step("Reach", above, f"above {place}"),
        Step("Reach", down, f"at {place}"),
        Step("Gripper", {"arm": arm, "width": OPEN, "release": True}, "release"),
        *_retreat(arm, 0.10),
    ]


@register("Place")
def place(arm: str, item: str, surface: str) -> list[Step]:
    """Carry the held item above a surface, lower it, let go, retreat and park."""
    # a 22 x 18 cm pad needs no centimetre-exact approach; the descent is what places the item: aim for
    # 5 mm, and once the hand stops closing in accept 2 cm across, 4 cm high and 0.25 rad: a hand stopped
    # there is held up by the item already resting on the surface, and pushing on only drags a pad along
    return _release(
        arm,
        item,
        "place_on",
        surface,
        0.06,
        0.005,
        approach_tol=0.03,
        settle_tolerance=0.02,
        settle_z=0.04,
        settle_orient=0.25,
    )


@register("PutIn")
def put_in(arm: str, item: str, container: str) -> list[Step]:
    """Carry the held item over a container (aligned with a box), drop it in, retreat and park."""
    # into a box the release is low (targets.BOX_DROP_M above its bottom) but the approach stays high over
    # the rim: a lower one lets the held item drag across the rim and push the box away
    into_drawer = container.startswith("drawer")
    approach_m = 0.05 if into_drawer else 0.12
    # a low release can be stopped short by the box (hand on the rim, item on its floor): let go there when
    # the item is over the box's centre, up to 4 cm higher than planned. Into a drawer the item rises over
    # the drawer's front before it crosses (the approach is at least that high: targets.DRAWER_CARRY_CLEAR_M)
    return _release(
        arm,
        item,
        "put_in",
        container,
        approach_m,
        0.005,
        settle_tolerance=0.012,
        settle_z=0.04,
        climb_first=into_drawer,
    )


def _drawer(arm: str, drawer: str, distance: float | None, check_open: bool) -> list[Step]:
    return [
        Step("Gripper", {"arm": arm, "width": OPEN}),
        Step(
            "Reach",
            {"arm": arm, "target": {"handle": drawer, "offset": [0.0, 0.0, 0.08]}, "tolerance": 0.02},
            "above handle",
        ),
        Step("Reach", {"arm": arm, "target": {"handle": drawer}, "tolerance": 0.008}, "at handle"),
        Step("Gripper", {"arm": arm, "width": 0.0}, "grip handle"),
        Step("PullDrawer", {"arm": arm, "drawer": drawer, "distance": distance}),
        Step("Gripper", {"arm": arm, "width": OPEN, "release": True}, "let go"),
        *_retreat(arm, 0.08),
        Step("CheckDrawer", {"drawer": drawer, "open": check_open}),
    ]


@register("OpenDrawer")
def open_drawer(arm: str, drawer: str, distance: float = 0.17) -> list[Step]:
    """Grip the pull tab, pull the drawer out along the cabinet axis, let go, park, see that it is open."""
    return _drawer(arm, drawer, distance, True)


@register("CloseDrawer")
def close_drawer(arm: str, drawer: str, distance: float | None = None) -> list[Step]:
    """Grip the pull tab, push the drawer shut (by ``distance`` m; default: as far as it is seen open, a
    drawer pulled wide for a long item included), let go, park, see that it is closed."""
    return _drawer(arm, drawer, None if distance is None else -distance, False)

"""Subtree templates for the office's actions, registered like leaves: a binding may say
``- Pick: {arm: $arm, item: $item}`` instead of spelling out the leaves. Each returns the steps it expands to
(the same form a binding's ``steps`` take), so the viewer shows every leaf.
"""

from __future__ import annotations

from vlinbt.behaviours.registry import register

__all__ = ["pick", "place", "put_in", "open_drawer", "close_drawer"]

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
_PARK = {"tolerance": 0.05, "orient_tolerance": 0.3, "name": "park"}


def _retreat(arm: str, lift: float) -> list[dict]:
    return [
        {
            "Reach": {
                "arm": arm,
                "target": {"lift": lift},
                "tolerance": 0.04,
                "orient_tolerance": 0.3,
                "name": "up",
            }
        },
        {"Reach": {"arm": arm, "target": {"park": True}, **_PARK}},
    ]


@register("Pick")
def pick(
    name: str, arm: str, item: str, approach_m: float = 0.10, lift_m: float = 0.15, drawer: str | None = None
) -> list[dict]:
    """Open, reach above the item, descend to its grasp, close, check the grasp, lift holding it.

    From a ``drawer``, the lift is in three moves: up until the item clears the drawer's walls, out along
    the drawer (the item may lie partly under the cabinet's top), then up the rest of the way."""
    lift = {"tolerance": 0.03, "holding": item}
    if drawer is None:
        lifts = [{"Reach": {"arm": arm, "target": {"lift": lift_m}, **lift, "name": "lift"}}]
    else:
        # tight tolerances: these moves are a few centimetres, and stopping short is what hits the top
        tight = {**lift, "tolerance": 0.006}
        lifts = [
            {
                "Reach": {
                    "arm": arm,
                    "target": {"lift": DRAWER_WALL_CLEAR_M},
                    **tight,
                    "name": "lift in drawer",
                }
            },
            {"Reach": {"arm": arm, "target": {"out_of": drawer}, **tight, "name": f"out of {drawer}"}},
            {"Reach": {"arm": arm, "target": {"lift": lift_m - DRAWER_WALL_CLEAR_M}, **lift, "name": "lift"}},
        ]
    return [
        {"Gripper": {"arm": arm, "width": OPEN}},
        {
            "Reach": {
                "arm": arm,
                "target": {"grasp": item, "offset": [0.0, 0.0, approach_m]},
                "tolerance": 0.02,
                "name": "above item",
            }
        },
        {
            "Reach": {
                "arm": arm,
                "target": {"grasp": item},
                "tolerance": 0.004,
                "settle_tolerance": 0.008,
                # straight down from above: a diagonal descent into an open drawer pushed it shut
                "descend_lead": DESCEND_LEAD_M,
                "name": "at grasp",
            }
        },
        {"Gripper": {"arm": arm, "width": 0.0, "name": "close on item"}},
        {"CheckGrasp": {"arm": arm, "item": item}},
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
) -> list[dict]:
    return [
        {
            "Reach": {
                "arm": arm,
                "target": {kind: place, "item": item, "offset": [0.0, 0.0, approach_m]},
                "tolerance": approach_tol,
                # carried across at the height it was lifted to, then down over the place: the policy's
                # own diagonal path knocked the item against a drawer's front on the way out
                "descend_lead": DESCEND_LEAD_M,
                "holding": item,
                "name": f"above {place}",
            }
        },
        {
            "Reach": {
                "arm": arm,
                "target": {kind: place, "item": item},
                "tolerance": tolerance,
                "descend_lead": DESCEND_LEAD_M,
                "approach_speed": SET_DOWN_SPEED_M_S,
                "approach_zone": SET_DOWN_ZONE_M,
                **({"settle_tolerance": settle_tolerance} if settle_tolerance is not None else {}),
                **({"settle_z": settle_z} if settle_z is not None else {}),
                **({"settle_orient_tolerance": settle_orient} if settle_orient is not None else {}),
                "holding": item,
                "name": f"at {place}",
            }
        },
        {"Gripper": {"arm": arm, "width": OPEN, "release": True, "name": "release"}},
        *_retreat(arm, 0.10),
    ]


@register("Place")
def place(name: str, arm: str, item: str, surface: str) -> list[dict]:
    """Carry the held item above a surface, lower it, let go, retreat and park."""
    # a 22 x 18 cm pad needs no centimetre-exact approach; the descent is what places the item: aim for
    # 5 mm, and once the hand stops closing in accept 2 cm across, 4 cm high and 0.25 rad: a hand stopped
    # there is held up by the item already resting on the surface, and pushing on only drags a pad along
    # (find_mouse seeds 4 and 37 with the goal-block actor)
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
def put_in(name: str, arm: str, item: str, container: str) -> list[dict]:
    """Carry the held item over a container (aligned with a box), drop it in, retreat and park."""
    # into a box the release is low (targets.BOX_DROP_M above its bottom): the approach stays as high over
    # the rim as before (a lower one let the held item drag across the rim and push the box away)
    approach_m = 0.05 if container.startswith("drawer") else 0.12
    # a low release can be stopped short by the box (hand on the rim, item on its floor): let go there when
    # the item is over the box's centre, up to 4 cm higher than planned
    return _release(arm, item, "put_in", container, approach_m, 0.005, settle_tolerance=0.012, settle_z=0.04)


def _drawer(arm: str, drawer: str, distance: float, check_open: bool) -> list[dict]:
    return [
        {"Gripper": {"arm": arm, "width": OPEN}},
        {
            "Reach": {
                "arm": arm,
                "target": {"handle": drawer, "offset": [0.0, 0.0, 0.08]},
                "tolerance": 0.02,
                "name": "above handle",
            }
        },
        {"Reach": {"arm": arm, "target": {"handle": drawer}, "tolerance": 0.008, "name": "at handle"}},
        {"Gripper": {"arm": arm, "width": 0.0, "name": "grip handle"}},
        {"PullDrawer": {"arm": arm, "drawer": drawer, "distance": distance}},
        {"Gripper": {"arm": arm, "width": OPEN, "release": True, "name": "let go"}},
        *_retreat(arm, 0.08),
        {"CheckDrawer": {"drawer": drawer, "open": check_open}},
    ]


@register("OpenDrawer")
def open_drawer(name: str, arm: str, drawer: str, distance: float = 0.17) -> list[dict]:
    """Grip the pull tab, pull the drawer out along the cabinet axis, let go, park, see that it is open."""
    return _drawer(arm, drawer, distance, True)


@register("CloseDrawer")
def close_drawer(name: str, arm: str, drawer: str, distance: float = 0.17) -> list[dict]:
    """Grip the pull tab, push the drawer shut, let go, park, see that it is closed."""
    return _drawer(arm, drawer, -distance, False)

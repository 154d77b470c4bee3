"""Putting a long item into a drawer: the pull opens the drawer as far as the item needs, the item is let go
with both ends inside the drawer's open part, carried in above the drawer's front, and a grasp on the desk
keeps the hand off a pull tab that a wide-open drawer puts over it. Real leaves and targets on a small
stand-in of perception (the geometry is the cabinet model's own)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from vlinbt.behaviours.context import Grip
from vlinbt.behaviours.drawer import PullDrawer
from vlinbt.behaviours.reach import SLIDE_RISE_LEAD_M, Reach
from vlinbt.behaviours.targets import (
    DRAWER_CARRY_CLEAR_M,
    DRAWER_END_CLEAR_M,
    GRASP_END_M,
    TAB_CLEAR_M,
    _hand_meets_tab,
    parse_target,
)
from vlinbt.furniture import Furniture, office_cabinet
from vlinbt.geometry import top_down_quat
from vlinbt.perception.grasp import top_down_grasp
from vlinbt.sim.panda import HOME_Q

REMOTE = (0.18, 0.048, 0.022)
MOUSE = (0.10, 0.058, 0.035)
HEIGHT_IN_HAND = 0.011


def _drawer(cab, name, opening):
    front = cab.front_along - opening
    x0, x1 = front + cab.interior[0], min(front + cab.interior[1], cab.front_along - 0.02)
    centre = cab.from_axes((x0 + x1) / 2, cab.bay_across(name))
    return SimpleNamespace(
        interior_center=np.array([centre[0], centre[1], cab.floor_z]),
        floor_z=cab.floor_z,
        opening=opening,
        handle_position=cab.handle_position(name, opening),
    )


def _ctx(opening: float, item_size, item="remote", item_xy=(0.28, -0.13)):
    cab = office_cabinet()
    drawers = {d: _drawer(cab, d, opening if d == "drawer_right" else 0.0) for d in cab.drawers}
    est = SimpleNamespace(
        inside=None,
        size=np.array(item_size),
        position=np.array([item_xy[0], item_xy[1], item_size[2] / 2]),
        grasp=top_down_grasp(np.array([item_xy[0], item_xy[1], item_size[2] / 2]), 0.0, item_size),
    )
    perception = SimpleNamespace(
        drawer=lambda name: drawers.get(name),
        furniture=Furniture((cab,)),
        estimate=lambda name: est if name == item else None,
    )
    robots = SimpleNamespace(state=lambda arm: SimpleNamespace(grip_centre_y=0.0))
    grips = {"right": Grip(item, HEIGHT_IN_HAND, 0.0)}
    return SimpleNamespace(perception=perception, robots=robots, grips=grips), cab


def _release(ctx, offset=None):
    raw = {"put_in": "drawer_right", "item": "remote"}
    if offset is not None:
        raw["offset"] = offset
    start = SimpleNamespace(
        ee_pos=np.array([0.3, -0.2, 0.2]), ee_quat=top_down_quat(0.0), q=HOME_Q
    )  # wrist mid-range
    return parse_target(raw, "test").resolve(ctx, "right", start)


def _ends(cab, pos, length):
    along = cab.axes(pos[:2])[0]
    return along - length / 2, along + length / 2


def test_a_remote_is_let_go_with_both_ends_in_the_open_part_of_the_drawer():
    opening = 0.205
    ctx, cab = _ctx(opening, REMOTE)
    pos, _ = _release(ctx)
    near, far = _ends(cab, pos, REMOTE[0])
    assert near >= cab.front_along - opening + cab.interior[0] + DRAWER_END_CLEAR_M - 1e-9  # off the front
    assert far <= cab.front_along - DRAWER_END_CLEAR_M + 1e-9  # out from under the cabinet's top
    # perception's centre of the open part (which ends 2 cm short of the cabinet's front) would have put
    # the near end on the drawer's front
    centre = cab.axes(ctx.perception.drawer("drawer_right").interior_center[:2])[0]
    assert centre - REMOTE[0] / 2 < cab.front_along - opening + cab.interior[0]


def test_the_approach_over_a_drawer_carries_the_item_above_the_drawer_front():
    ctx, cab = _ctx(0.205, REMOTE)
    above, _ = _release(ctx, [0.0, 0.0, 0.05])
    at, _ = _release(ctx)
    assert above[2] - HEIGHT_IN_HAND >= cab.front_top_z + DRAWER_CARRY_CLEAR_M - 1e-9
    np.testing.assert_allclose(above[:2], at[:2], atol=1e-9)  # then straight down
    assert at[2] - HEIGHT_IN_HAND < cab.floor_z + 0.044  # let go below the walls' top


def _pull(opening_items, ctx):
    leaf = PullDrawer("pull", "right", "drawer_right", 0.17)
    leaf.ctx = ctx
    step = ("put-in", ["right", *opening_items, "drawer_right"])
    pre = {("holding", ("right", *opening_items)), ("open", ("drawer_right",))}
    add = {("in", (*opening_items, "drawer_right")), ("hand-empty", ("right",))}
    leaf.plan_successors([(step, pre, add)])
    return leaf._opening_needed(ctx.perception.furniture.cabinet_of("drawer_right"))


def test_a_drawer_is_pulled_as_far_as_the_item_put_into_it_needs():
    ctx, cab = _ctx(0.0, REMOTE)
    need = _pull(["remote"], ctx)
    assert 0.17 < need <= cab.travel
    # the opening it reaches (the pull stops within 1 cm of its distance) takes the remote with room
    got = need - 0.01
    assert got - cab.interior[0] - 2 * DRAWER_END_CLEAR_M >= REMOTE[0]
    ctx, _ = _ctx(0.0, MOUSE, item="mouse")
    assert _pull(["mouse"], ctx) < 0.17  # a mouse fits the usual 17 cm pull: no wider
    assert _pull(["nothing_seen"], ctx) == 0.0
    # looking into the drawer for what may be there is no reason to pull it wide
    ctx, _ = _ctx(0.0, REMOTE)
    leaf = PullDrawer("pull", "right", "drawer_right", 0.17)
    leaf.ctx = ctx
    look = ("inspect", ["drawer_right", "remote"])
    leaf.plan_successors(
        [(look, {("maybe-in", ("remote", "drawer_right"))}, {("in", ("remote", "drawer_right"))})]
    )
    assert leaf.fit_for == []


def test_a_grasp_under_a_wide_open_drawers_tab_moves_along_the_item():
    opening = 0.21
    ctx, cab = _ctx(opening, REMOTE, item_xy=(0.30, -0.13))
    bar = cab.handle_position("drawer_right", opening)
    start = SimpleNamespace(
        ee_pos=np.array([0.3, -0.3, 0.3]), ee_quat=top_down_quat(0.0), q=HOME_Q
    )  # wrist mid-range
    plain = ctx.perception.estimate("remote").grasp.position
    assert _hand_meets_tab(plain, 0.0, bar, cab)  # the centred grasp would come down on the tab
    pos, quat = parse_target({"grasp": "remote"}, "test").resolve(ctx, "right", start)
    assert not _hand_meets_tab(pos, 0.0, bar, cab)
    shift = pos - plain
    assert shift[0] < 0 and abs(shift[1]) < 1e-9 and abs(shift[2]) < 1e-9  # toward the robots, along it
    assert abs(shift[0]) <= REMOTE[0] / 2 - GRASP_END_M + 1e-9
    # a drawer at the usual 17 cm leaves the grasp where perception put it
    ctx, _ = _ctx(0.17, REMOTE, item_xy=(0.30, -0.13))
    pos, _ = parse_target({"grasp": "remote"}, "test").resolve(ctx, "right", start)
    np.testing.assert_allclose(pos, ctx.perception.estimate("remote").grasp.position)


def test_climb_first_rises_over_the_hand_before_it_crosses():
    spec = parse_target({"pose": [0.5, 0.0, 0.2, 0.0]}, "test")
    leaf = Reach("r", "right", spec, descend_lead=0.03, climb_first=True)
    goal = (np.array([0.5, 0.0, 0.2]), top_down_quat(0.0))
    carrot, _ = leaf._carrot(np.array([0.3, -0.1, 0.14]), goal)
    np.testing.assert_allclose(carrot, [0.3, -0.1, 0.2])  # straight up first
    carrot, _ = leaf._carrot(np.array([0.3, -0.1, 0.195]), goal)
    np.testing.assert_allclose(carrot, goal[0])  # at height: across
    plain = Reach("r", "right", spec, descend_lead=0.03)
    carrot, _ = plain._carrot(np.array([0.3, -0.1, 0.14]), goal)
    np.testing.assert_allclose(carrot, goal[0])  # without it, the diagonal the office keeps
    assert math.isclose(float(np.linalg.norm(goal[0])), float(np.linalg.norm([0.5, 0.0, 0.2])))


def _gripper_ctx(neighbour_xy):
    from vlinbt.perception.grasp import top_down_grasp as grasp

    def est(xy, size):
        pos = np.array([xy[0], xy[1], 0.02 + size[2] / 2])
        return SimpleNamespace(position=pos, size=np.array(size), grasp=grasp(pos, 0.0, size), inside=None)

    ests = {"mouse": est((0.52, 0.035), MOUSE), "remote": est(neighbour_xy, REMOTE)}
    ests["drawer_floor_pad"] = SimpleNamespace(  # what the mouse lies on does not count
        position=np.array([0.52, 0.035, 0.01]), size=np.array([0.2, 0.2, 0.02]), grasp=None, inside=None
    )
    sent = {}
    robots = SimpleNamespace(set_gripper=lambda arm, w: sent.update(width=w), finger_width=lambda arm: 0.08)
    perception = SimpleNamespace(
        names=list(ests), estimate=ests.get, furniture=Furniture((office_cabinet(),))
    )
    return SimpleNamespace(perception=perception, robots=robots, grips={}, clock=lambda: 0.0), sent


def test_the_fingers_open_only_as_wide_as_the_item_when_another_lies_beside_it():
    from vlinbt.behaviours.gripper import Gripper

    for neighbour, narrow in (((0.56, -0.045), True), ((0.56, -0.30), False)):
        ctx, sent = _gripper_ctx(neighbour)
        leaf = Gripper("open", "left", 0.08, fit="mouse")
        leaf.ctx = ctx
        leaf.now = lambda: 0.0
        leaf.initialise()
        want = ctx.perception.estimate("mouse").grasp.opening if narrow else 0.08
        assert sent["width"] == pytest.approx(want), neighbour
        assert (sent["width"] < 0.08) == narrow


def test_a_grasp_beside_a_drawer_wall_moves_toward_the_middle_within_the_opening():
    from vlinbt.behaviours.room import DRAWER_FIT_CLEARANCE_M, DRAWER_WALL_TOP_M, WALL_INSET_M, finger_outer_m
    from vlinbt.behaviours.targets import WALL_CLEAR_M, _clear_of_drawer_wall

    cab = office_cabinet()
    ctx = SimpleNamespace(perception=SimpleNamespace(furniture=Furniture((cab,))))
    y_mid = cab.bay_across("drawer_middle")
    for across, moves in ((-0.045, True), (0.0, False)):
        pos = np.array([0.52, y_mid + across, 0.04])
        g = top_down_grasp(pos, 0.0, REMOTE)
        est = SimpleNamespace(inside="drawer_middle", grasp=g)
        out = _clear_of_drawer_wall(ctx, pos, 0.0, est)
        if not moves:
            np.testing.assert_allclose(out, pos)
            continue
        opening = min(g.opening, g.width + DRAWER_FIT_CLEARANCE_M)  # as Gripper(fit=...) opens in a drawer
        assert out[1] > pos[1] and out[0] == pos[0]  # toward the middle, across only
        assert out[1] - pos[1] <= (opening - g.width) / 2  # the item stays between the fingers
        finger = finger_outer_m(
            cab.floor_z + DRAWER_WALL_TOP_M - g.position[2]
        )  # the taper at the wall's top
        reach = abs(out[1] - y_mid) + opening / 2 + finger
        before = abs(across) + opening / 2 + finger
        wall = cab.interior[2] - WALL_INSET_M - WALL_CLEAR_M
        assert reach < before and (
            reach <= wall + 1e-9 or out[1] - pos[1] >= (opening - g.width) / 2 - 0.0011
        )


def test_an_item_partly_under_a_pull_tab_is_drawn_out_before_it_is_lifted():
    opening = 0.21
    ctx, cab = _ctx(opening, MOUSE, item="mouse", item_xy=(0.30, -0.16))
    ctx.grips = {"right": Grip("mouse", 0.02, 0.0)}
    start = SimpleNamespace(
        ee_pos=np.array([0.30, -0.16, 0.02]), ee_quat=top_down_quat(0.0), q=HOME_Q
    )  # wrist mid-range
    bar = cab.handle_position("drawer_right", opening)
    assert 0.30 + MOUSE[0] / 2 > bar[0] - 0.007  # its far end lies under the bar
    goal, _ = parse_target({"lift": 0.15}, "test").resolve(ctx, "right", start)
    assert goal[2] == pytest.approx(0.17)
    # out the shorter way: sideways off the bar (4.2 cm along, 2.7 cm across), the footprint then clear
    assert goal[0] == pytest.approx(0.30) and goal[1] > -0.16
    assert goal[1] - MOUSE[1] / 2 >= bar[1] + 0.03 + TAB_CLEAR_M - 1e-9
    # an item lying across, its side deep under the bar: drawn toward the robots instead
    ctx, cab = _ctx(opening, MOUSE, item="mouse", item_xy=(0.30, -0.20))
    ctx.grips = {"right": Grip("mouse", 0.02, 0.0)}
    start = SimpleNamespace(
        ee_pos=np.array([0.30, -0.20, 0.02]), ee_quat=top_down_quat(0.0), q=HOME_Q
    )  # wrist mid-range
    goal, _ = parse_target({"lift": 0.15}, "test").resolve(ctx, "right", start)
    assert goal[1] == pytest.approx(-0.20)
    assert goal[0] + MOUSE[0] / 2 <= bar[0] - 0.007 - TAB_CLEAR_M + 1e-9
    leaf = Reach("lift", "right", parse_target({"lift": 0.15}, "test"), slide_first=True)
    leaf.start = start
    first, _ = leaf._slide(start.ee_pos, (goal, top_down_quat(0.0)))
    assert first[2] <= 0.02 + 0.008 + 1e-9 and first[0] == pytest.approx(goal[0])  # across first
    # then up, led a few centimetres at a time straight over the goal (not swung back under the bar)
    leaf.ctx = SimpleNamespace(motion=SimpleNamespace(closed_loop=True))
    up, _ = leaf._slide(np.array([goal[0], goal[1], 0.03]), (goal, top_down_quat(0.0)))
    np.testing.assert_allclose(up, [goal[0], goal[1], 0.03 + SLIDE_RISE_LEAD_M])
    # nothing over it (the drawer at 17 cm): straight up, as before
    ctx, _ = _ctx(0.17, MOUSE, item="mouse", item_xy=(0.25, -0.16))
    ctx.grips = {"right": Grip("mouse", 0.02, 0.0)}
    start = SimpleNamespace(
        ee_pos=np.array([0.25, -0.16, 0.02]), ee_quat=top_down_quat(0.0), q=HOME_Q
    )  # wrist mid-range
    goal, _ = parse_target({"lift": 0.15}, "test").resolve(ctx, "right", start)
    np.testing.assert_allclose(goal, [0.25, -0.16, 0.17])

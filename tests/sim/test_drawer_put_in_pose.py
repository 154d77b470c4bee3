"""The release pose for a put-in to a drawer: the held item's long side along the drawer, let go just
above the drawer's floor (below its walls' top), over the part of the drawer out of the cabinet."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from vlinbt.behaviours.context import Grip
from vlinbt.behaviours.targets import DRAWER_DROP_M, parse_target
from vlinbt.furniture import Furniture, office_cabinet
from vlinbt.geometry import top_down_quat, yaw_of_quat
from vlinbt.sim.panda import HOME_Q

HEIGHT_IN_HAND = 0.011


def _context(yaw_in_hand: float):
    cab = office_cabinet()
    opening = 0.17
    centre = cab.to_world([-opening + 0.085, cab.bay_y("drawer_right")])
    drawer = SimpleNamespace(
        interior_center=np.array([centre[0], centre[1], cab.floor_z]),
        floor_z=cab.floor_z,
        opening=opening,
    )
    perception = SimpleNamespace(
        drawer=lambda name: drawer, furniture=Furniture((cab,)), estimate=lambda name: None
    )
    hand = SimpleNamespace(grip_centre_y=0.0)
    robots = SimpleNamespace(state=lambda arm: hand)
    grips = {"right": Grip("remote", HEIGHT_IN_HAND, yaw_in_hand)}
    return SimpleNamespace(perception=perception, robots=robots, grips=grips), drawer


def _resolve(yaw_in_hand: float, hand_yaw: float):
    ctx, drawer = _context(yaw_in_hand)
    start = SimpleNamespace(
        ee_pos=np.array([0.3, -0.2, 0.2]), ee_quat=top_down_quat(hand_yaw), q=HOME_Q
    )  # wrist mid-range
    spec = parse_target({"put_in": "drawer_right", "item": "remote"}, "test")
    return spec.resolve(ctx, "right", start), drawer


def test_a_held_remote_goes_in_long_side_along_the_drawer():
    for yaw_in_hand, hand_yaw in ((0.0, 1.2), (math.pi / 2, 0.3), (0.4, -0.5)):
        (pos, quat), _ = _resolve(yaw_in_hand, hand_yaw)
        item_yaw = yaw_of_quat(quat) + yaw_in_hand
        assert abs(math.sin(item_yaw)) < 1e-6, (yaw_in_hand, hand_yaw, item_yaw)


def test_the_item_is_let_go_just_above_the_drawer_floor_over_its_open_part():
    (pos, _), drawer = _resolve(0.0, 0.0)
    bottom = pos[2] - HEIGHT_IN_HAND
    assert drawer.floor_z < bottom <= drawer.floor_z + DRAWER_DROP_M + 0.005
    assert bottom < drawer.floor_z + 0.044  # below the top of the drawer's walls
    np.testing.assert_allclose(pos[:2], drawer.interior_center[:2], atol=1e-9)

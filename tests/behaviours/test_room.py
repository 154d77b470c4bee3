"""Room for the fingers beside an item in a drawer: the finger's taper is the Panda's own (measured on its
collision mesh in PyBullet), and an item too near a wall or the item beside it is slid clear before a grasp.
Real room geometry on a small stand-in of perception (the cabinet model's own sizes)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest

from vlinbt.behaviours.room import finger_outer_m, room_moves, side_room
from vlinbt.furniture import Furniture, office_cabinet
from vlinbt.geometry import top_down_quat
from vlinbt.perception.grasp import top_down_grasp
from vlinbt.sim.panda import EE_LINK, FINGER_JOINTS, RENDER_URDF

MOUSE = (0.10, 0.058, 0.035)
REMOTE = (0.18, 0.048, 0.022)


def _outer_face(client: int, body: int, ee: np.ndarray, dz: float) -> float:
    """How far out (hand y) the finger on +y reaches at ``dz`` over the grasp frame: a thin plate moved out."""
    plate = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.05, 0.0005, 0.001], physicsClientId=client)
    reach = 0.0
    for dy in np.arange(0.0, 0.09, 0.0005):
        probe = p.createMultiBody(0, plate, basePosition=ee + [0.0, dy, dz], physicsClientId=client)
        if p.getClosestPoints(body, probe, 0.0, linkIndexA=FINGER_JOINTS[1], physicsClientId=client):
            reach = float(dy)
        p.removeBody(probe, physicsClientId=client)
    return reach


def test_the_finger_taper_is_the_panda_fingers_own():
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(RENDER_URDF), useFixedBase=True, physicsClientId=client)
        half = 0.03
        for j in FINGER_JOINTS:
            p.resetJointState(body, j, half, physicsClientId=client)
        q = p.calculateInverseKinematics(
            body, EE_LINK, [0.5, 0.0, 0.3], top_down_quat(0.0), maxNumIterations=300, physicsClientId=client
        )
        for i in range(7):
            p.resetJointState(body, i, q[i], physicsClientId=client)
        ee = np.array(p.getLinkState(body, EE_LINK, physicsClientId=client)[4])
        for dz in (-0.005, 0.0, 0.02, 0.035):
            assert _outer_face(client, body, ee, dz) - half == pytest.approx(
                finger_outer_m(dz), abs=0.0015
            ), dz
    finally:
        p.disconnect(client)
    # far thicker at a drawer wall's top than at the tips, and nothing below the tips
    assert finger_outer_m(0.02) > 0.024 > 0.015 > finger_outer_m(-0.009) and finger_outer_m(-0.02) == 0.0


def _perception(items: dict[str, tuple[float, tuple]]):
    """Items lying in the open middle drawer, each at ``across`` m from its middle, 7-12 cm behind its front."""
    cab = office_cabinet()
    mid = cab.bay_across("drawer_middle")
    ests = {}
    for k, (name, (across, size)) in enumerate(items.items()):
        along = cab.front_along - 0.19 + 0.07 + 0.05 * k
        xy = cab.from_axes(along, mid + across)
        pos = np.array([xy[0], xy[1], cab.floor_z + size[2] / 2])
        g = top_down_grasp(pos, 0.0, size)
        ests[name] = SimpleNamespace(
            position=pos, size=np.array(size), yaw=0.0, grasp=g, inside="drawer_middle"
        )
    return SimpleNamespace(names=list(ests), estimate=ests.get, furniture=Furniture((cab,))), ests


def _slide(ests, moves):
    for name, shift in moves:
        ests[name].position = ests[name].position + np.array([0.0, shift, 0.0])
        ests[name].grasp = top_down_grasp(ests[name].position, 0.0, ests[name].size)


def test_an_item_with_room_beside_it_is_not_moved():
    perception, _ = _perception({"mouse": (0.0, MOUSE)})
    assert room_moves(perception, "drawer_middle", "mouse") == []
    assert all(r.short < 0 for r in side_room(perception, "drawer_middle", "mouse"))


def test_a_mouse_near_the_wall_beside_a_remote_gets_room_from_both():
    # the scenario's layout: 2 cm between the mouse and the wall, 2.7 cm to the remote; the finger needs ~3 cm
    # at the wall's top and ~2.5 cm at the remote's
    perception, ests = _perception({"mouse": (0.035, MOUSE), "remote": (-0.045, REMOTE)})
    wall_side, middle_side = side_room(perception, "drawer_middle", "mouse")
    assert wall_side.what is None and wall_side.short > 0.01
    assert middle_side.what == "remote"
    moves = room_moves(perception, "drawer_middle", "mouse")
    names = [n for n, _ in moves]
    assert names == ["remote", "mouse"]  # the remote toward its wall first, then the mouse off its own
    assert moves[0][1] < 0 and moves[1][1] < 0
    _slide(ests, moves)
    assert all(r.short <= 1e-9 for r in side_room(perception, "drawer_middle", "mouse"))
    # picked, the mouse leaves the remote against its wall: the remote is slid back toward the middle
    perception.names.remove("mouse")
    moves = room_moves(perception, "drawer_middle", "remote")
    assert [n for n, _ in moves] == ["remote"] and moves[0][1] > 0.01
    _slide(ests, moves)
    assert all(r.short <= 1e-9 for r in side_room(perception, "drawer_middle", "remote"))


def test_an_item_not_seen_in_the_drawer_gets_no_slide():
    perception, ests = _perception({"mouse": (0.07, MOUSE)})
    ests["mouse"].inside = None
    assert side_room(perception, "drawer_middle", "mouse") is None
    assert room_moves(perception, "drawer_middle", "mouse") == []


def test_in_a_drawer_the_fingers_open_just_wider_than_the_item():
    from vlinbt.behaviours.gripper import Gripper
    from vlinbt.behaviours.room import DRAWER_FIT_CLEARANCE_M

    perception, ests = _perception({"mouse": (0.0, MOUSE)})
    sent = {}
    robots = SimpleNamespace(set_gripper=lambda arm, w: sent.update(width=w), finger_width=lambda arm: 0.08)
    leaf = Gripper("open", "left", 0.08, fit="mouse")
    leaf.ctx = SimpleNamespace(perception=perception, robots=robots, grips={}, clock=lambda: 0.0)
    leaf.initialise()
    assert sent["width"] == pytest.approx(MOUSE[1] + DRAWER_FIT_CLEARANCE_M)
    assert sent["width"] < ests["mouse"].grasp.opening  # narrower than on the desk
    ests["mouse"].inside = None  # the same mouse alone on the desk: fully open
    leaf.initialise()
    assert sent["width"] == pytest.approx(0.08)

"""A half-turn-symmetric grasp or release picks the yaw the wrist can turn to the short way.

The rule in ``nearest_equivalent_yaw`` rests on a fact about the Panda: with the hand pointing down, the
last joint turns the hand about the downward axis, so the hand's yaw changes by minus the joint's change.
The first test checks that fact on the real arm (PyBullet forward kinematics), for both the home pose and
a pose with the base joint turned; the others check the choice against the joint limits.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from vlinbt.behaviours.targets import WRIST_MARGIN_RAD, nearest_equivalent_yaw
from vlinbt.geometry import yaw_of_quat
from vlinbt.sim.panda import HOME_Q, JOINT_UPPER, load_panda, read_arm_state, reset_arm


@pytest.fixture
def panda():
    client = p.connect(p.DIRECT)
    try:
        yield client, load_panda(client, [0, 0, 0], [0, 0, 0, 1])
    finally:
        p.disconnect(client)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@pytest.mark.parametrize("q1", [0.0, 0.6])
def test_top_down_hand_yaw_moves_against_the_last_joint(panda, q1):
    client, body = panda
    q = HOME_Q.copy()
    q[0] = q1
    reset_arm(client, body, q, 0.04)
    before = read_arm_state(client, body)
    z_axis = np.array(p.getMatrixFromQuaternion(before.ee_quat.tolist())).reshape(3, 3)[:, 2]
    assert z_axis[2] < -0.95, "the home pose's hand points down"
    q[6] += 0.5
    reset_arm(client, body, q, 0.04)
    after = read_arm_state(client, body)
    d_yaw = _wrap(yaw_of_quat(after.ee_quat) - yaw_of_quat(before.ee_quat))
    assert d_yaw == pytest.approx(-0.5, abs=0.02)


def test_without_a_wrist_the_nearer_half_turn_wins():
    assert nearest_equivalent_yaw(0.1, 0.0) == pytest.approx(0.1)
    assert nearest_equivalent_yaw(math.pi - 0.1, 0.0) == pytest.approx(-0.1)


def test_a_wrist_near_its_limit_takes_the_other_half_turn():
    # two_goals seed 0: the hand at yaw -90 degrees with the last joint at 2.41 rad; the box wants the
    # held remote at yaw 0.2 or 0.2 - 180 degrees, the second 20 degrees nearer the hand's yaw
    hand, wrist, near, far = -math.pi / 2, 2.41, 0.2 - math.pi, 0.2
    assert abs(_wrap(near - hand)) < abs(_wrap(far - hand))
    assert wrist - _wrap(near - hand) > JOINT_UPPER[6], "the nearer one needs the wrist past its limit"
    chosen = nearest_equivalent_yaw(far, hand, wrist)
    assert chosen == pytest.approx(far)
    assert wrist - _wrap(chosen - hand) <= JOINT_UPPER[6] - WRIST_MARGIN_RAD
    # with the wrist mid-range the nearer one is taken, whichever of the two is asked for
    assert nearest_equivalent_yaw(far, hand, 0.0) == pytest.approx(near)
    assert nearest_equivalent_yaw(near, hand, 0.0) == pytest.approx(near)


def test_when_neither_fits_the_nearer_wins():
    # a wrist far outside any use (beyond both limits after either turn) falls back to the nearer yaw
    assert nearest_equivalent_yaw(0.2, 0.0, 10.0) == pytest.approx(0.2)

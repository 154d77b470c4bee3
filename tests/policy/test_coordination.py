"""The two arms' look-ahead (``vlinbt.policy.coordination``): capsule gaps between arms, who waits, and
what it does on the shipped dynamic split's tasks the line prior fails by arm-arm contact."""

from __future__ import annotations

import numpy as np
import pytest

from vlinbt.policy import kinematics as kin
from vlinbt.policy.coordination import Coordinator, CoordinatorConfig, pair_clearance
from vlinbt.sim.panda import MAX_DELTA_Q

Q_HOME = np.array([0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8])


def _bases(gap: float) -> np.ndarray:
    """Two bases facing each other along x, ``gap`` metres apart."""
    a = kin.base_matrix(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    b = kin.base_matrix(np.array([gap, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 0.0]))  # yaw 180 degrees
    return np.stack([a, b])


def _reach_out(q: np.ndarray) -> np.ndarray:
    """Joints that stretch the arm forward along its base x axis (toward the other base)."""
    out = q.copy()
    out[1], out[3] = 0.9, -0.6
    return out


def test_pair_clearance_is_large_far_apart_and_negative_when_the_arms_overlap():
    far, near = _bases(3.0), _bases(0.0)
    assert pair_clearance(Q_HOME, far[0], Q_HOME, far[1]) > 2.0
    assert pair_clearance(Q_HOME, near[0], Q_HOME, near[1]) < 0.0
    # batched rows and broadcast bases give the per-row answers
    rows = pair_clearance(np.stack([Q_HOME, Q_HOME]), far[0], np.stack([Q_HOME, Q_HOME]), far[1])
    assert rows.shape == (2,) and np.allclose(rows, rows[0])


def test_both_arms_move_when_clear_and_one_waits_when_their_lines_meet():
    base = _bases(1.2)[None]  # (1, 2, 4, 4)
    q = np.stack([Q_HOME, Q_HOME])[None]
    # far apart and moving away from each other: both go, each by the straight step
    calm = Coordinator()
    goal_back = q.copy()
    goal_back[0, :, 1] -= 0.3
    dq = calm.step(q, goal_back, _bases(3.0)[None])
    assert np.allclose(np.abs(dq).max(axis=-1), MAX_DELTA_Q)
    # both reach toward each other across a 1.2 m gap: their lines meet in the middle
    goal = np.stack([_reach_out(Q_HOME), _reach_out(Q_HOME)])[None]
    reach = pair_clearance(goal[0, 0], base[0, 0], goal[0, 1], base[0, 1])
    assert reach < 0.0, "the scene must make the two straight lines collide"
    c = Coordinator(CoordinatorConfig(horizon=40))
    dq = c.step(q, goal, base)
    moving = np.abs(dq[0]).max(axis=-1) > 0
    assert moving.sum() <= 1, "at most one arm may move into the shared space"
    assert c.holds >= 1
    # one arm without a target is an obstacle where it stands: the other goes when its line stays clear
    # of it, and holds (its goal flagged to be solved afresh) when its line runs into it
    lone = Coordinator(CoordinatorConfig(horizon=40))
    one = np.array([[True, False]])
    dq = lone.step(q, goal, _bases(3.0)[None], active=one)
    assert np.abs(dq[0, 1]).max() == 0.0 and np.abs(dq[0, 0]).max() > 0.0
    assert pair_clearance(goal[0, 0], base[0, 0], Q_HOME, base[0, 1]) < 0.0
    dq = lone.step(q, goal, base, active=one)
    assert np.abs(dq[0]).max() == 0.0
    assert lone.stuck()[0].tolist() == [True, False]


def test_an_arm_that_waited_too_long_is_flagged_for_a_fresh_goal():
    base = _bases(1.2)[None]
    q = np.stack([Q_HOME, Q_HOME])[None]
    goal = np.stack([_reach_out(Q_HOME), _reach_out(Q_HOME)])[None]
    c = Coordinator(CoordinatorConfig(horizon=40, resolve_after=3, back_off=False))
    for _ in range(3):
        assert not c.stuck().any()
        c.step(q, goal, base)  # the arms never move here, so the same arm keeps waiting
    stuck = c.stuck()
    assert stuck.sum() >= 1
    assert not c.stuck().any(), "a flagged wait starts again from zero"


def test_the_meshes_see_an_arm_reach_into_a_still_one():
    """The line checker walks its first arm's line: with the still arm first, the mover's line was checked
    where it stands only, and the look-ahead let it run into the still arm."""
    from vlinbt.policy.collision_checks import LineChecker

    checker = LineChecker()
    try:
        base = _bases(1.2)
        q = np.stack([Q_HOME, Q_HOME])
        reach = _reach_out(Q_HOME)
        reach[1], reach[3] = 1.3, -0.3  # far out over the still arm's base
        assert checker.hits(base[1], q[1], reach, (base[0], q[0], q[0])), "the scene must make them meet"
        assert not checker.hits(base[0], q[0], q[0], (base[1], q[1], reach)), "the checker's order matters"
        c = Coordinator(checker=checker)
        assert c._meets(base, q, q[0], reach)
        assert c._meets(base, q, reach, q[1]) == checker.hits(base[0], q[0], reach, (base[1], q[1], q[1]))
        assert not c._meets(base, q, q[0], Q_HOME)
    finally:
        checker.close()


# Of the first 300 dynamic tasks, the line prior ends in a collision on 27 (mesh checks, 64 envs; found with
# ``run_tasks(..., outcomes=...)`` on 2026-12-25): 1, 18, 22, 38, 46, 60, 72, 79, 80, 91, 99, 123, 127, 128, 134,
# 136, 139, 150, 155, 181, 215, 233, 235, 242, 246, 259, 285. The coordinated line avoids the contact on these
# five (and succeeds on four of them); over all 300 it collides on 10 (95.33% / 3.33% against the line's
# 91.0% / 9.0%). A regression test of the mechanism on these five tasks.
AVOIDED = [127, 134, 181, 233, 242]


@pytest.mark.slow
def test_on_dynamic_tasks_the_line_prior_collides_on_the_look_ahead_avoids_the_contact():
    from vlinbt.policy.evaluate import CoordinatedLineController, GoalLineController, run_tasks, split_tasks

    tasks = split_tasks("dynamic", 300, 2).subset(np.array(AVOIDED))
    line, coord = {}, {}
    run_tasks(tasks, lambda e, n: GoalLineController(), 64, outcomes=line)
    run_tasks(tasks, CoordinatedLineController, 64, outcomes=coord)
    assert line["coll"].all(), "these are tasks the line prior ends in contact on"
    assert coord["coll"].sum() <= 1
    assert coord["succ"].sum() >= 3

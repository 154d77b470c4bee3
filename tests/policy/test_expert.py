"""The demonstration expert: jointly collision-free goals, RRT-Connect detours out of deadlocks."""

from __future__ import annotations

import numpy as np
import pytest
from ompl import util as ou

from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.dataset import TEST_SPLIT_PATH, load_tasks
from vlinbt.policy.env import VecReach
from vlinbt.policy.expert import CollisionAwareExpert
from vlinbt.policy.goal_tracker import BranchChoice, GoalTracker
from vlinbt.policy.joint_paths import plan_joint_path, scale_step
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

pytestmark = pytest.mark.slow  # drives the expert through many tasks

# Shipped test-split tasks on which the expert of commit 57e4b26 (straight lines + retract/hold
# lookahead only) timed out because the nearest IK branches of the two arms collide with each other at
# the targets (the tracker's own branch choice avoids that, so these run with ``nearest=True``).
# Deadlocks: with the tracker's verified branches (``BranchChoice``, ``LineChecker``), the first tasks on
# which the lookahead alone holds safely until the step limit and a detour gets there (100/119/163 were
# such tasks with the nearest branches; the branch choice resolves them).
GOAL_CLASH_TASKS = (116, 196)
DEADLOCK_TASKS = (140, 230, 318)
# The detours are searched for a fixed number of RRT-Connect iterations, not 0.5 s of wall time (on a busy
# machine 0.5 s bought so few that task 318 timed out in 3 runs of 4), with OMPL's sampling seeded here,
# at collection, before any test in the process plans: the same search on every machine. 2,000 iterations
# found each detour on its first plan for seeds 1 to 4.
DETOUR_ITERATIONS = 2000
ou.RNG.setSeed(1)


@pytest.fixture(scope="module")
def test_tasks():
    return load_tasks(TEST_SPLIT_PATH)


def _run(tasks, k: int, nearest: bool = False, **kw):
    """One episode of the expert on test task k; returns (success, collision, expert, goal_clashes).
    ``nearest``: the env's tracker takes the nearest IK branch (no clearance choice, no mesh check)."""
    env = VecReach(1, 2)
    if nearest:
        env.goals = GoalTracker(2, choice=BranchChoice(restarts=0))
    env.set_task(0, tasks, k)
    ex = CollisionAwareExpert(1, 2, **kw)
    ex.reset(np.arange(1))
    check = CollisionWorld(2, 1)
    check.set_bases(0, tasks.base_pos[k], tasks.base_quat[k])
    clashes = 0
    try:
        for _ in range(env.cfg.max_steps):
            dq = ex.act(env)
            goal = ex.ik.goal.reshape(2, 7)
            for a in range(2):
                check.set_q(0, a, goal[a])
            clashes += int(check.collisions()[0].any())
            _, _, done, info = env.step(dq)
            if done[0]:
                break
    finally:
        env.close()
        check.close()
    return bool(info["success"][0]), bool(info["collision"][0]), ex, clashes


@pytest.mark.parametrize("k", GOAL_CLASH_TASKS)
def test_goals_are_replaced_by_jointly_collision_free_branches(test_tasks, k):
    ok, hit, ex, clashes = _run(test_tasks, k, nearest=True)
    assert ex.stats["goal_repairs"] >= 1  # the nearest branches did clash here
    assert clashes == 0  # ... and no tick kept a clashing goal pair
    assert ok and not hit


@pytest.mark.parametrize("k", DEADLOCK_TASKS)
def test_rrt_detour_resolves_deadlocks_the_lookahead_alone_cannot(test_tasks, k):
    ok0, hit0, ex0, _ = _run(test_tasks, k, plan=False)
    assert not ok0 and not hit0 and ex0.stats["plans"] == 0  # holds safely but never gets there
    ok, hit, ex, _ = _run(test_tasks, k, plan_iterations=DETOUR_ITERATIONS)
    assert ex.stats["plans"] >= 1
    assert ok and not hit


def test_expert_never_steps_into_a_collision_it_can_see():
    """Both arms' straight lines cross: the expert must hold or detour, never step into contact."""
    tasks = load_tasks(TEST_SPLIT_PATH).subset(slice(0, 40))
    env = VecReach(len(tasks), 2)
    for i in range(len(tasks)):
        env.set_task(i, tasks, i)
    ex = CollisionAwareExpert(len(tasks), 2)
    ex.reset(np.arange(len(tasks)))
    hits = np.zeros(len(tasks), bool)
    done_any = np.zeros(len(tasks), bool)
    for _ in range(120):
        dq = ex.act(env)
        dq[done_any] = 0.0
        _, _, done, info = env.step(dq)
        hits |= info["collision"] & ~done_any
        done_any |= done
        if done_any.all():
            break
    env.close()
    assert not hits.any()


def test_plan_joint_path_goes_around_what_the_straight_line_hits():
    world = CollisionWorld(1, 1)
    rng = np.random.default_rng(3)
    try:

        def hit(q):
            world.set_q(0, 0, q)
            return bool(world.collisions()[0].any())

        # Find free start/goal configurations whose straight joint line passes through a collision.
        for _ in range(2000):
            s, g = rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 7))
            line = s + np.linspace(0, 1, 60)[:, None] * (g - s)
            if not hit(s) and not hit(g) and any(hit(q) for q in line):
                break
        else:
            pytest.fail("no blocked straight line found")
        path = plan_joint_path(world, 0, s[None], g[None], time_limit=5.0)
        assert path is not None
        np.testing.assert_allclose(world._q[0, 0], s)  # the world's joints are restored to the start
        np.testing.assert_allclose(path[0, 0], s)
        np.testing.assert_allclose(path[-1, 0], g, atol=1e-9)
        steps = np.abs(np.diff(path[:, 0], axis=0)).max(axis=1)
        assert steps.max() <= MAX_DELTA_Q + 1e-9
        assert not any(hit(q) for q in path[:, 0])
        # Following it with bounded steps lands on the goal.
        q = s.copy()
        for wp in path[1:, 0]:
            q = q + scale_step((wp - q)[None])[0]
        np.testing.assert_allclose(q, g, atol=1e-9)
    finally:
        world.close()


def _swap_arms(tasks):
    """The same tasks with the two arms listed in the other order."""
    import dataclasses

    arrays = {f.name: getattr(tasks, f.name) for f in dataclasses.fields(tasks)}
    # a static task has no target schedule (None): nothing to swap there
    return dataclasses.replace(tasks, **{k: v[:, ::-1].copy() for k, v in arrays.items() if v is not None})


def _labels(tasks, steps: int, **kw) -> np.ndarray:
    """Expert labels (steps, episodes, 2, 7) while the expert drives (no RRT: plans are timing-dependent)."""
    env = VecReach(len(tasks), 2)
    env.goals.restarts = 0  # random IK restarts draw per row: the arm order would change the goals
    for i in range(len(tasks)):
        env.set_task(i, tasks, i)
    ex = CollisionAwareExpert(len(tasks), 2, plan=False, repair=False, **kw)
    ex.reset(np.arange(len(tasks)))
    out = []
    try:
        for _ in range(steps):
            dq = ex.act(env)
            out.append(dq)
            env.step(dq)
    finally:
        env.close()
    return np.array(out)


def test_right_of_way_by_distance_does_not_depend_on_which_arm_is_listed_first():
    """With ``yield_rule="farther"`` the labels are a function of the two arms' states, not their order: a
    policy shared by both arms can learn them. With ``"index"`` arm 0 always has the right of way, so the
    same situation listed the other way round gets other labels."""
    # 40 tasks holding test task 140, where the two rules disagree (with the tracker's verified branches
    # and via points the first 160 have no other such task)
    tasks = load_tasks(TEST_SPLIT_PATH).subset(slice(120, 160))
    swapped = _swap_arms(tasks)
    a = _labels(tasks, 60, yield_rule="farther")
    b = _labels(swapped, 60, yield_rule="farther")
    np.testing.assert_allclose(a, b[:, :, ::-1], atol=1e-9)
    ai = _labels(tasks, 60, yield_rule="index")
    bi = _labels(swapped, 60, yield_rule="index")
    assert np.abs(ai - bi[:, :, ::-1]).max() > 1e-3  # the index rule is not symmetric on these tasks
    assert (np.abs(a).max(axis=3) < 1e-12).any()  # some arm did yield (held still) on these tasks


def test_farther_rule_gives_the_first_mode_to_the_arm_with_more_joint_distance_left():
    ex = CollisionAwareExpert(2, 2, yield_rule="farther")
    q = np.zeros((2, 2, 7))
    goal = q.copy()
    goal[0, 1, 3] = 0.8  # episode 0: arm 1 is farther
    goal[1, 0, 2] = 0.5  # episode 1: arm 0 is farther
    np.testing.assert_array_equal(ex._first_arm(goal, q), [1, 0])
    order = np.array([[1, 0], [0, 1]])
    direction = {"D": goal - q, "H": np.zeros_like(q), "R": -np.ones_like(q)}
    steps = ex._combo_steps(direction, "DH", order)
    np.testing.assert_array_equal(steps[0, 1], goal[0, 1])  # the farther arm goes straight
    np.testing.assert_array_equal(steps[0, 0], 0.0)  # the other holds
    np.testing.assert_array_equal(steps[1, 0], goal[1, 0])
    np.testing.assert_array_equal(steps[1, 1], 0.0)
    np.testing.assert_array_equal(CollisionAwareExpert(2, 2)._first_arm(goal, q), [0, 0])  # "index"


def test_expert_rejects_unknown_yield_rules_and_mode_lists():
    with pytest.raises(ValueError, match="yield_rule"):
        CollisionAwareExpert(1, 2, yield_rule="oldest")
    with pytest.raises(ValueError, match="modes"):
        CollisionAwareExpert(1, 2, modes=("DD", "DX", "HH"))
    with pytest.raises(ValueError, match="modes"):
        CollisionAwareExpert(1, 2, modes=("DD", "DH"))  # no all-hold fallback


def test_three_arms_get_the_all_straight_retract_hold_combinations():
    ex = CollisionAwareExpert(1, 3)
    assert ex.modes == ("DDD", "RRR", "HHH")

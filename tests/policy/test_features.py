"""The IK goal block of the observation: GoalTracker, the clearance lookahead, train/deploy agreement."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vlinbt.policy import kinematics as kin
from vlinbt.policy.env import VecReach
from vlinbt.policy.evaluate import split_tasks
from vlinbt.policy.features import FRAME_DIM, OBS, ahead_in_both_frames, arm_frames, links_ahead
from vlinbt.policy.goal_tracker import GoalTracker
from vlinbt.policy.inference import ReachPolicy, arm_state_from_arrays
from vlinbt.policy.joint_paths import scale_step
from vlinbt.policy.model import Actor, NetConfig, load_actor
from vlinbt.sim.panda import HOME_Q, JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

pytestmark = pytest.mark.slow  # searches IK branches over many tasks


def _targets(rng, n):
    q = rng.uniform(JOINT_LOWER * 0.8, JOINT_UPPER * 0.8, (n, 7))
    p, r = kin.fk(q)
    return q, p, r


def test_tracker_goals_reach_their_targets_and_stay_on_the_nearby_branch():
    rng = np.random.default_rng(0)
    q_t, p, r = _targets(rng, 40)
    q0 = np.clip(q_t + rng.uniform(-0.2, 0.2, q_t.shape), JOINT_LOWER, JOINT_UPPER)
    tr = GoalTracker(40)
    goal = tr.update(np.arange(40), q0, p, r)
    gp, gr = kin.fk(goal)
    ep, er = kin.pose_error(gp, gr, p, r)
    assert tr.ok.mean() >= 0.95
    assert np.linalg.norm(ep, axis=1)[tr.ok].max() < 2e-3
    # Seeded 0.2 rad from a solution, the solve lands on that branch, not on a far-away one.
    assert np.median(np.abs(goal - q_t).max(axis=1)[tr.ok]) < 0.1


def test_tracker_follows_a_moving_target_without_jumping_branches():
    rng = np.random.default_rng(1)
    q_t, p, r = _targets(rng, 20)
    tr = GoalTracker(20)
    rows = np.arange(20)
    g = tr.update(rows, q_t, p, r).copy()
    assert tr.ok.all()
    jumps = []
    for _ in range(10):  # the object drifts 1 cm per step
        p = p + np.array([0.01, 0.0, 0.0])
        prev, g = g, tr.update(rows, q_t, p, r).copy()
        jumps.append(np.abs(g - prev).max(axis=1))
    gp, _ = kin.fk(g)
    conv = tr.ok
    assert conv.mean() >= 0.9
    assert np.linalg.norm(gp - p, axis=1)[conv].max() < 2e-3
    # Refined step by step (a 1 cm move is a small joint change), not re-solved onto other branches.
    assert np.median(np.concatenate(jumps)) < 0.05
    tr.reset(rows[:5])
    assert not tr.has[:5].any() and tr.has[5:].all()


def test_goal_block_is_the_straight_step_and_the_clearance_along_it():
    rng = np.random.default_rng(2)
    n = 6
    q = np.tile(HOME_Q, (n, 1)) + rng.uniform(-0.3, 0.3, (n, 7))
    goal = q + rng.uniform(-1.0, 1.0, (n, 7))
    base_pos = np.tile([0.0, 0.0, 0.1], (n, 1))  # bases 10 cm above the desk
    base_rot = np.tile(np.eye(3), (n, 1, 1))
    bm = kin.base_matrix(base_pos, np.tile([0, 0, 0, 1.0], (n, 1)))
    ee, rot, links = kin.fk_links(q, bm)
    _, _, other = kin.fk_links(
        np.tile(HOME_Q, (n, 1)), kin.base_matrix(base_pos + [0, 0.7, 0], np.tile([0, 0, 0, 1.0], (n, 1)))
    )
    ok = np.ones(n, bool)
    f = arm_frames(base_pos, base_rot, q, ee, rot, links, ee, rot, other, (goal, ok))
    block = f[:, OBS.goal_step.start : OBS.both_ahead.start]
    assert block.shape == (n, OBS.both_ahead.start - OBS.goal_step.start) and f.shape[1] == FRAME_DIM
    np.testing.assert_allclose(block[:, :7], scale_step(goal - q) / MAX_DELTA_Q, atol=1e-6)
    assert (block[:, 14] == 1.0).all()
    # At the goal: lowest link height (world z, links after the base), nearest other-arm link distance.
    _, _, at_goal = kin.fk_links(goal, bm)
    low = at_goal[:, 1:, 2].min(axis=1)
    near = np.linalg.norm(at_goal[:, :, None] - other[:, None], axis=-1).reshape(n, -1).min(axis=1)
    np.testing.assert_allclose(block[:, 15 + 6], low, atol=1e-5)
    np.testing.assert_allclose(block[:, 15 + 7], np.minimum(near, 1.0), atol=1e-5)
    # Alone, the other-arm clearance reads 1 everywhere; without a goal the block is zeros.
    alone = arm_frames(base_pos, base_rot, q, ee, rot, links, ee, rot, None, (goal, ok))[
        :, OBS.goal_step.start :
    ]
    assert (alone[:, [16, 19, 22]] == 1.0).all()
    none = arm_frames(base_pos, base_rot, q, ee, rot, links, ee, rot, other)[:, OBS.goal_step.start :]
    assert (none == 0).all()
    # Both arms moving: the other arm on its own straight line to its own goal.
    other_q = np.tile(HOME_Q, (n, 1))
    other_goal = other_q + rng.uniform(-1.0, 1.0, (n, 7))
    other_bm = kin.base_matrix(base_pos + [0, 0.7, 0], np.tile([0, 0, 0, 1.0], (n, 1)))
    ahead = links_ahead(other_q, other_goal, other_bm)
    assert ahead.shape == (n, 3, 9, 3)
    np.testing.assert_allclose(ahead[:, -1], kin.fk_links(other_goal, other_bm)[2], atol=1e-9)
    both = arm_frames(base_pos, base_rot, q, ee, rot, links, ee, rot, other, (goal, ok), ahead)
    at_both = np.linalg.norm(at_goal[:, :, None] - ahead[:, -1][:, None], axis=-1).reshape(n, -1).min(axis=1)
    np.testing.assert_allclose(both[:, OBS.both_ahead.start + 2], np.minimum(at_both, 1.0), atol=1e-5)
    np.testing.assert_array_equal(both[:, : OBS.both_ahead.start], f[:, : OBS.both_ahead.start])


def test_the_env_and_the_deployed_policy_build_the_same_observation():
    """Train/deploy agreement: ReachPolicy's frames for the env's arm states equal the env's frames."""
    tasks = split_tasks("test", 3, 2)
    env = VecReach(3, 2)
    for i in range(3):
        env.set_task(i, tasks, i)
    policy = ReachPolicy(Actor(NetConfig(embed=16, hidden=16)))
    assert policy.goals is not None
    for i in range(3):
        policy.reset()
        arms = [
            arm_state_from_arrays(
                tasks.base_pos[i, a],
                tasks.base_quat[i, a],
                env.q[i, a],
                env.ee_pos[i, a],
                env.ee_rot[i, a],
                env.links[i, a],
            )
            for a in range(2)
        ]
        targets = [(tasks.target_pos[i, a], tasks.target_quat[i, a]) for a in range(2)]
        live, obs = policy.observe(arms, targets)
        assert live == [0, 1]
        np.testing.assert_allclose(obs[:, -1], env.obs()[i, :, -1], atol=2e-4)


def test_an_actor_trained_on_the_v1_frame_reads_its_prefix_of_the_current_one(tmp_path):
    """Checkpoints of the 146-wide frame still load and see exactly what they were trained on."""
    from vlinbt.policy.model import save_actor

    path = tmp_path / "v1.pt"
    save_actor(path, Actor(NetConfig(frame_dim=OBS.goal_step.start, embed=16, hidden=16)))
    actor, _ = load_actor(path)
    policy = ReachPolicy(actor)
    assert policy.goals is None  # it does not read the IK goal block: no IK per step
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(4, 2, FRAME_DIM)).astype(np.float32)
    junk = obs.copy()
    junk[..., OBS.goal_step.start :] = 99.0
    np.testing.assert_array_equal(policy.fast.mean_action(obs), policy.fast.mean_action(junk))
    np.testing.assert_allclose(
        policy.fast.mean_action(obs), actor.mean_action(torch.from_numpy(obs)).detach().numpy(), atol=1e-5
    )


def test_the_expert_steers_to_the_goal_the_observation_shows():
    """The teacher's straight moves head for the env's GoalTracker goal, so its labels are learnable."""
    from vlinbt.policy.expert import CollisionAwareExpert

    tasks = split_tasks("test", 8, 1)
    env = VecReach(8, 1)
    for i in range(8):
        env.set_task(i, tasks, i)
    expert = CollisionAwareExpert(8, 1)
    expert.reset(np.arange(8))
    agree = []
    for _ in range(5):
        step = env.obs()[:, 0, -1, OBS.goal_step] * MAX_DELTA_Q
        a = expert.act(env)[:, 0]
        agree.append(np.abs(a - step).max(axis=1) < 1e-4)
        env.step(a[:, None])
    assert np.mean(agree) >= 0.75


def test_an_arm_without_a_target_counts_as_holding_still_in_the_ahead_block():
    tasks = split_tasks("test", 1, 2)
    env = VecReach(1, 2)
    env.set_task(0, tasks, 0)
    arms = [
        arm_state_from_arrays(
            tasks.base_pos[0, a],
            tasks.base_quat[0, a],
            env.q[0, a],
            env.ee_pos[0, a],
            env.ee_rot[0, a],
            env.links[0, a],
        )
        for a in range(2)
    ]
    policy = ReachPolicy(Actor(NetConfig(embed=16, hidden=16)))
    live, obs = policy.observe(arms, [(tasks.target_pos[0, 0], tasks.target_quat[0, 0]), None])
    assert live == [0]
    ahead = obs[0, -1, OBS.both_ahead]
    goal = policy.goals.goal[0]
    own = links_ahead(env.q[0, 0][None], goal[None], env.base_mat[0, 0][None])[0]  # world frame
    other_now = env.links[0, 1]
    want = [np.linalg.norm(own[k][:, None] - other_now[None], axis=-1).min() for k in range(3)]
    np.testing.assert_allclose(ahead, np.minimum(want, 1.0), atol=1e-5)


def test_goal_tracker_keeps_an_exact_goal_and_answers_a_moved_target_or_a_reset_row_afresh():
    """The same target as last tick, for which the goal was exact, keeps its goal; a moved target gets a new
    one (the other arm's stays); a reset row is answered as a new tracker answers it."""
    from vlinbt.policy import goal_tracker
    from vlinbt.policy import kinematics as kin

    q = np.tile(np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.7]), (2, 1))
    p, r = kin.fk(q + 0.05)
    tr = goal_tracker.GoalTracker(2)
    g1 = tr.update(np.arange(2), q, p, r).copy()
    g2 = tr.update(np.arange(2), q, p, r).copy()
    g3 = tr.update(np.arange(2), q, p, r).copy()
    assert tr.ok.all()
    np.testing.assert_array_equal(g3, g2)
    p2 = p.copy()
    p2[0, 0] += 0.01
    g4 = tr.update(np.arange(2), q, p2, r).copy()
    assert np.abs(g4[0] - g3[0]).max() > 1e-4 and np.array_equal(g4[1], g3[1])
    tr.reset(1)
    again = tr.update(np.arange(2), q, p2, r)
    new = goal_tracker.GoalTracker(2).update(np.arange(2), q, p2, r)
    np.testing.assert_allclose(again[1], new[1], atol=1e-9)
    assert np.abs(g1 - g2).max() < 0.5


def test_one_lookahead_fk_gives_both_frames_of_links_ahead():
    """The shared FK (an arm's own block reads the base frame, the other arm the world frame) agrees with
    links_ahead computed in each frame on its own."""
    rng = np.random.default_rng(11)
    q, goal = rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 3, 7))
    quat = rng.normal(size=(3, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    pos = rng.uniform(-0.5, 0.5, (3, 3))
    bm = kin.base_matrix(pos, quat)
    own, world = ahead_in_both_frames(q, goal, bm[:, :3, :3], pos)
    np.testing.assert_array_equal(own, links_ahead(q, goal))
    np.testing.assert_allclose(world, links_ahead(q, goal, bm), atol=1e-12)


def _line_hits(env, checker) -> np.ndarray:
    """Per episode of a 2-arm VecReach, whether either arm's straight line to its tracker goal (both arms
    moving together) touches anything, by the mesh check."""
    out = np.zeros(env.n_envs, dtype=bool)
    g = env.goals.goal.reshape(env.n_envs, 2, 7)
    for i in range(env.n_envs):
        for a in range(2):
            b = 1 - a
            other = (env.base_mat[i, b], env.q[i, b], g[i, b])
            out[i] |= checker.hits(env.base_mat[i, a], env.q[i, a], g[i, a], other)
    return out


def test_branch_choice_finds_clear_straight_lines_where_the_nearest_branch_collides():
    """On shipped dual test tasks the nearest IK branches' straight lines often hit the desk, the arm
    itself or the other arm; the tracker's scored and mesh-verified branches rarely do."""
    from vlinbt.policy.collision_checks import LineChecker
    from vlinbt.policy.goal_tracker import BranchChoice

    tasks = split_tasks("test", 60, 2)
    checker = LineChecker()
    hits = {}
    try:
        for name, tracker in [
            ("nearest", GoalTracker(120, choice=BranchChoice(restarts=0))),
            ("scored", GoalTracker(120)),
            ("verified", GoalTracker(120, checker=checker)),
        ]:
            env = VecReach(60, 2)
            env.goals = tracker
            for i in range(60):
                env.set_task(i, tasks, i)
            hits[name] = int(_line_hits(env, checker).sum())
            env.close()
    finally:
        checker.close()
    assert hits["nearest"] >= 12, hits  # the problem is real on these tasks
    assert hits["scored"] <= hits["nearest"] // 2, hits
    assert hits["verified"] <= min(hits["scored"], 3), hits


def test_branch_choice_of_a_row_does_not_depend_on_the_rows_solved_with_it():
    """The restart seeds are the tracker's fixed table, so a task's goals are the same solved alone or in
    a batch (which the env's rigid-motion invariance and the deployed policy rely on)."""
    tasks = split_tasks("test", 8, 2)
    env1, env8 = VecReach(1, 2), VecReach(8, 2)
    try:
        env1.set_task(0, tasks, 5)
        for i in range(8):
            env8.set_task(i, tasks, i)
        np.testing.assert_array_equal(env1.goals.goal[:2], env8.goals.goal[10:12])
    finally:
        env1.close()
        env8.close()


def test_line_checker_sees_the_desk_the_arm_itself_and_the_other_arm():
    from vlinbt.policy.collision_checks import LineChecker

    checker = LineChecker()
    try:
        base = kin.base_matrix(np.array([0.0, 0.0, 0.0]), np.array([0, 0, 0, 1.0]))
        q0 = HOME_Q.copy()
        assert not checker.hits(base, q0, q0)  # home is clear
        down = q0.copy()
        down[1], down[3] = 1.6, -0.3  # shoulder forward, elbow straight: the hand goes through the desk
        assert checker.hits(base, q0, down)
        assert not checker.hits(base, q0, q0 + np.array([0.8, 0, 0, 0, 0, 0, 0]))  # turning at the base
        # A second arm whose base is 0.5 m away in y, turned toward the first: reaching over runs into it.
        near = kin.base_matrix(np.array([0.0, 0.5, 0.0]), np.array([0, 0, 0, 1.0]))
        reach = q0.copy()
        reach[0], reach[1], reach[3] = np.pi / 2, 0.6, -1.2
        assert checker.hits(base, q0, reach, (near, q0, q0))
        assert not checker.hits(base, q0, reach)  # the same line with no one there
    finally:
        checker.close()


# Shipped dual test tasks (among the first 600) on which none of the 16 verified branches' straight
# lines is clear: the straight line to the verified goal collided on every one before via points.
_NO_CLEAR_LINE = np.array([99, 100, 144, 302, 342, 507, 544])


def _goal_line_outcomes(tasks, tracker) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per task: success, collision, and whether a row went through a via point, with the straight line
    to the tracker's goal as controller (``evaluate --baseline goal``)."""
    from vlinbt.policy.evaluate import GoalLineController

    n = len(tasks)
    env = VecReach(n, 2)
    env.goals = tracker
    for i in range(n):
        env.set_task(i, tasks, i)
    ctl = GoalLineController()
    active = np.ones(n, bool)
    succ, coll, via = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    try:
        while active.any():
            via |= tracker.on_via.reshape(n, 2).any(axis=1)
            dq = ctl.act(env)
            dq[~active] = 0.0
            frozen = env.q[~active].copy()
            _, _, done, info = env.step(dq)
            env.q[~active] = frozen
            for i in np.flatnonzero(done & active):
                succ[i], coll[i], active[i] = info["success"][i], info["collision"][i], False
    finally:
        env.close()
    return succ, coll, via


def test_a_row_without_a_clear_straight_line_goes_through_a_via_point():
    """Where every checked branch's straight line collides, the tracker's goal is first a via point whose
    two segments the mesh check finds clear (the other arm moving on its line), then the branch: the
    straight line to the goal then succeeds where it collided."""
    from vlinbt.policy.collision_checks import shared_line_checker
    from vlinbt.policy.goal_tracker import BranchChoice

    tasks = split_tasks("test", 600, 2).subset(_NO_CLEAR_LINE)
    n = len(tasks)
    checker = shared_line_checker()
    _, coll, via = _goal_line_outcomes(tasks, GoalTracker(2 * n, checker=checker, choice=BranchChoice(via=0)))
    assert coll.sum() >= n - 1 and not via.any()  # the problem is real on these tasks
    tracker = GoalTracker(2 * n, checker=checker)
    succ, coll, via = _goal_line_outcomes(tasks, tracker)
    assert via.sum() >= n - 1
    assert succ.sum() >= n - 1 and coll.sum() <= 1
    assert not tracker.on_via.reshape(n, 2)[succ].any()  # every via point passed, its branch taken

"""The fast observation builder, kinematics and numpy actor give the numbers of the code they replaced.

The shipped checkpoint and runs in training read these observations, so a speed-up must not move them:
every function is compared with its frozen copy (``frozen_policy_reference``) on random states and on
the states of real episodes, for a control tick's batch (2 rows) and a collector's (128 rows), with and
without the other arm, with absent (NaN) other-arm rows, with and without an IK goal.
"""

from __future__ import annotations

import frozen_policy_reference as ref
import numpy as np
import pytest

from vlinbt.policy import env as env_module
from vlinbt.policy import kinematics as kin
from vlinbt.policy.env import VecReach
from vlinbt.policy.evaluate import GoalLineController, split_tasks
from vlinbt.policy.features import ahead_in_both_frames, arm_frames, links_ahead
from vlinbt.policy.frames_small import arm_frames_small
from vlinbt.policy.goal_tracker import EINSUM_ORDER, pair_dist2
from vlinbt.policy.inference import NumpyActor, ReachPolicy
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER

TOL = 1e-9


def _base(rng, b):
    """Random bases (B, 4, 4): on or near the desk, turned about z and a little tilted."""
    yaw, tilt = rng.uniform(-np.pi, np.pi, b), rng.uniform(-0.3, 0.3, b)
    quat = np.stack([np.sin(tilt / 2), np.zeros(b), np.zeros(b), np.cos(tilt / 2)], axis=1)
    rz = kin.quat_to_matrix(np.stack([np.zeros(b), np.zeros(b), np.sin(yaw / 2), np.cos(yaw / 2)], 1))
    t = np.tile(np.eye(4), (b, 1, 1))
    t[:, :3, :3] = rz @ kin.quat_to_matrix(quat)
    t[:, :3, 3] = rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 0.3], (b, 3))
    return t


def _random_inputs(rng, b, other: bool, goal: bool, ahead: bool, own: bool, absent: float = 0.0):
    """arm_frames' arguments for b random rows (world frame), the other arm's rows NaN with
    probability ``absent``."""
    base = _base(rng, b)
    q = rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7))
    ee, rot, links = kin.fk_links(q, base)
    t_pos, t_rot = kin.fk(rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7)), base)
    if rng.uniform() < 0.3:  # some targets right at the grasp (errors near zero, rotvec near 0)
        t_pos, t_rot = ee + rng.normal(0, 1e-4, ee.shape), rot
    other_links = other_ahead = None
    if other:
        ob = _base(rng, b)
        oq = rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7))
        other_links = kin.fk_links(oq, ob)[2]
        if ahead:
            og = np.clip(oq + rng.normal(0, 0.6, oq.shape), JOINT_LOWER, JOINT_UPPER)
            other_ahead = links_ahead(oq, og, ob)
        gone = rng.uniform(size=b) < absent
        other_links[gone] = np.nan
        if other_ahead is not None:
            other_ahead[gone] = np.nan
            other_ahead[rng.uniform(size=b) < absent] = np.nan  # its line unknown, the arm there
    g = None
    if goal:
        g = (np.clip(q + rng.normal(0, 0.8, q.shape), JOINT_LOWER, JOINT_UPPER), rng.uniform(size=b) < 0.7)
    own_ahead = None
    if own and g is not None:
        own_ahead = ahead_in_both_frames(q, g[0], base[:, :3, :3], base[:, :3, 3])[0]
    return (
        base[:, :3, 3],
        base[:, :3, :3],
        q,
        ee,
        rot,
        links,
        t_pos,
        t_rot,
        other_links,
        g,
        other_ahead,
        own_ahead,
    )


def _assert_same_frames(args):
    """``arm_frames`` on ``args`` against the reference; a 13th argument (the Jacobian a caller computed
    with its lookahead, ``own_kinematics``) goes to ``arm_frames`` alone: the reference computes its own."""
    new = arm_frames(*args)
    old = ref.ref_arm_frames(*args[:12])
    assert new.dtype == np.float32 and new.shape == old.shape
    assert np.isfinite(new).all()
    # float64 to float32 once: the shipped frames are the reference's, cast
    assert np.abs(new.astype(float) - old.astype(np.float32).astype(float)).max() <= TOL
    # and within float32 rounding of the reference's float64 values
    assert np.abs(new - old).max() <= 1e-6 * max(1.0, np.abs(old).max())


@pytest.mark.parametrize("b", [1, 2, 128])
@pytest.mark.parametrize(
    "other,goal,ahead,own,absent",
    [
        (False, False, False, False, 0.0),
        (False, True, False, False, 0.0),
        (False, True, False, True, 0.0),
        (True, False, False, False, 0.0),
        (True, True, False, False, 0.0),
        (True, True, True, False, 0.0),
        (True, True, True, True, 0.0),
        (True, True, True, True, 0.4),
        (True, False, False, False, 0.5),
    ],
)
def test_arm_frames_match_the_frozen_reference_on_random_states(b, other, goal, ahead, own, absent):
    rng = np.random.default_rng(hash((b, other, goal, ahead, own, absent)) % 2**32)
    for _ in range(20 if b < 128 else 4):
        _assert_same_frames(_random_inputs(rng, b, other, goal, ahead, own, absent))


def test_arm_frames_with_every_other_arm_absent_match_the_reference():
    rng = np.random.default_rng(5)
    args = list(_random_inputs(rng, 2, True, True, True, True))
    args[8] = np.full_like(args[8], np.nan)
    args[10] = np.full_like(args[10], np.nan)
    _assert_same_frames(tuple(args))


def test_kinematics_match_the_frozen_reference():
    rng = np.random.default_rng(1)
    for b in (1, 2, 7, 65, 95, 96, 130, 520):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7))
        base = _base(rng, b)
        for mine, old in zip(kin.fk_links(q, base), ref.fk_links(q, base)):
            assert np.abs(mine - old).max() <= TOL
        for mine, old in zip(kin.fk(q), ref.fk(q)):
            assert np.abs(mine - old).max() <= TOL
        for mine, old in zip(kin.jacobian(q), ref.jacobian(q)):
            assert np.abs(mine - old).max() <= TOL
        p_t, r_t = kin.fk(rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7)))
        r_t[: b // 3] = kin.fk(q[: b // 3])[1]  # zero rotation errors
        for mine, old in zip(kin.pose_error(*kin.fk(q), p_t, r_t), ref.pose_error(*ref.fk(q), p_t, r_t)):
            assert np.abs(mine - old).max() <= TOL
        for ng in (0.0, 0.05):
            for mine, old in zip(
                kin.solve_ik(p_t, r_t, q, iters=5, null_gain=ng),
                ref.solve_ik(p_t, r_t, q, iters=5, null_gain=ng),
            ):
                assert np.abs(mine - old).max() <= TOL


def _actor():
    return ReachPolicy.load(None).actor


@pytest.mark.parametrize("b", [1, 2, 3, 4, 128])
def test_numpy_actor_matches_the_frozen_reference(b):
    actor = _actor()
    fast = NumpyActor(actor)
    rng = np.random.default_rng(b)
    for _ in range(5):
        obs = rng.normal(0, 0.5, (b, 2, actor.cfg.frame_dim)).astype(np.float32)
        obs[:, :, ref.OBS.goal_step] = rng.uniform(-1, 1, (b, 2, 7))  # goal_prior's atanh domain
        assert np.abs(fast.mean_action(obs).astype(float) - ref.ref_mean_action(actor, obs)).max() <= TOL


@pytest.mark.parametrize("b", [1, 2, 3])
def test_numpy_actor_on_kept_input_products_matches_the_frozen_reference(b):
    """A frame's input product computed with other frames (``ReachPolicy`` keeps last tick's current
    frame's) gives the reference's actions."""
    actor = _actor()
    fast = NumpyActor(actor)
    rng = np.random.default_rng(10 + b)
    frames = rng.normal(0, 0.5, (b + 3, actor.cfg.frame_dim)).astype(np.float32)
    frames[:, ref.OBS.goal_step] = rng.uniform(-1, 1, (b + 3, 7))
    gates = fast.input_gates(frames)  # odd and even counts, each frame paired with another
    prev, cur = rng.permutation(b + 3)[:b], rng.permutation(b + 3)[:b]
    obs = np.stack([frames[prev], frames[cur]], axis=1)
    kept = np.stack([gates[prev], gates[cur]], axis=1)
    want = ref.ref_mean_action(actor, obs)
    np.testing.assert_array_equal(fast.mean_action(obs, kept), want)  # to the bit
    np.testing.assert_array_equal(fast.mean_action(obs), want)
    if fast._transposed_ok(2) and fast._transposed_ok(b):  # the column layout ReachPolicy.act uses
        cols = fast.input_gate_columns(frames)
        got = fast.mean_action_columns(
            obs, [np.stack([cols[:, j] for j in idx], axis=1) for idx in (prev, cur)]
        )
        np.testing.assert_array_equal(got, want)


def test_numpy_actor_without_the_transposed_products_matches_the_frozen_reference():
    """Where the transposed products are not the plain ones' numbers (another BLAS), the actor falls
    back to ``x @ W`` everywhere and still gives the reference's actions."""
    actor = _actor()
    fast = NumpyActor(actor)
    fast._ok = dict.fromkeys(range(1, 9), False)  # as if every row count had failed the check
    rng = np.random.default_rng(11)
    for b in (1, 2, 3):
        obs = rng.normal(0, 0.5, (b, 2, actor.cfg.frame_dim)).astype(np.float32)
        obs[:, :, ref.OBS.goal_step] = rng.uniform(-1, 1, (b, 2, 7))
        np.testing.assert_array_equal(fast.mean_action(obs), ref.ref_mean_action(actor, obs))


@pytest.mark.slow
@pytest.mark.parametrize("n_envs,n_arms", [(1, 2), (64, 2), (8, 1)])
def test_env_frames_of_real_episodes_match_the_reference(monkeypatch, n_envs, n_arms):
    """Every arm_frames call of real episodes (the prior's steps on test tasks), against the reference."""
    calls = []

    def checked(*args):
        _assert_same_frames(args)
        calls.append(len(args[2]))
        return arm_frames(*args)

    monkeypatch.setattr(env_module, "arm_frames", checked)
    tasks = split_tasks("test", n_envs, n_arms)
    env = VecReach(n_envs, n_arms, collisions="capsule_only")
    try:
        for i in range(n_envs):
            env.set_task(i, tasks, i)
        ctl = GoalLineController()
        for _ in range(15):
            env.step(ctl.act(env))
    finally:
        env.close()
    assert n_envs * n_arms in calls


@pytest.mark.slow
@pytest.mark.parametrize("n_arms,with_target", [(2, (True, True)), (2, (True, False)), (1, (True,))])
def test_reach_policy_frames_and_actions_of_real_episodes_match_the_reference(
    monkeypatch, n_arms, with_target
):
    """The shipped policy driven through real episodes (its own steps, on the env's kinematics): every
    arm_frames call against the reference, and every action against the reference actor on the
    reference frames."""
    from vlinbt.policy import inference
    from vlinbt.policy.inference import arm_state_from_arrays
    from vlinbt.sim.panda import MAX_DELTA_Q

    frames = []
    small = []  # frames the Python-float path built (the deployed case), each checked as arm_frames'
    world_targets = {}  # this step's targets in the world frame (the small path takes them in the base frame)

    def checked(*args):
        _assert_same_frames(args)
        frames.append(ref.ref_arm_frames(*args[:12]).astype(np.float32))
        return arm_frames(*args)

    def checked_small(*args):
        got = arm_frames_small(*args)
        if got is not None:
            full = args[:6] + (world_targets["pos"], world_targets["rot"]) + args[8:]
            _assert_same_frames(full)
            np.testing.assert_array_equal(got, arm_frames(*full))  # to the bit
            frames.append(ref.ref_arm_frames(*full[:12]).astype(np.float32))
            small.append(got)
        return got

    monkeypatch.setattr(inference, "arm_frames", checked)
    monkeypatch.setattr(inference, "arm_frames_small", checked_small)
    policy = ReachPolicy.load(None)
    tasks = split_tasks("test", 3, n_arms)
    env = VecReach(3, n_arms, collisions="capsule_only")
    try:
        for i in range(3):
            env.set_task(i, tasks, i)
            policy.reset()
            prev = {}
            for _ in range(12):
                arms = [
                    arm_state_from_arrays(
                        tasks.base_pos[i, a], tasks.base_quat[i, a], env.q[i, a], env.ee_pos[i, a],
                        env.ee_rot[i, a], env.links[i, a],
                    )
                    for a in range(n_arms)
                ]  # fmt: skip
                targets = [
                    (env.t_pos[i, a], tasks.target_quat[i, a]) if with_target[a] else None
                    for a in range(n_arms)
                ]
                live = [a for a in range(n_arms) if with_target[a]]
                world_targets["pos"] = np.array([targets[a][0] for a in live])
                world_targets["rot"] = kin.quat_to_matrix(np.array([targets[a][1] for a in live], float))
                dq = policy.act(arms, targets)
                cur = frames[-1]
                obs = np.stack([np.stack([prev.get(a, cur[j]), cur[j]]) for j, a in enumerate(live)])
                want = np.clip(
                    ref.ref_mean_action(policy.actor, obs).astype(float) * MAX_DELTA_Q,
                    -MAX_DELTA_Q,
                    MAX_DELTA_Q,
                )
                for j, a in enumerate(live):
                    assert np.abs(dq[a] - want[j]).max() <= TOL
                    prev[a] = cur[j]
                step = np.zeros((3, n_arms, 7))
                step[i] = [dq[a] for a in range(n_arms)]
                env.step(step)
    finally:
        env.close()
    assert len(small) == (36 if n_arms == 2 else 0)  # two arms: every tick takes the small path


@pytest.mark.slow
@pytest.mark.parametrize("n_arms", [2, 1])
def test_remembered_episode_starts_are_the_starts_computed_afresh(n_arms):
    """A VecReach with ``start_cache`` gives the same frames, goals and steps, to the bit, as one that
    searches every start again, over episodes that start on the same tasks again."""
    tasks = split_tasks("test", 3, n_arms)
    envs = [VecReach(2, n_arms, collisions="capsule_only", start_cache=c) for c in (0, 100)]
    ctl = GoalLineController()
    try:
        for round_ in range(3):
            for e in envs:
                e.set_task(0, tasks, round_ % 2)
                e.set_task(1, tasks, 2 - round_ % 2)
            for _ in range(8):
                outs = [e.step(ctl.act(e)) for e in envs]
                np.testing.assert_array_equal(outs[0][0], outs[1][0])
                np.testing.assert_array_equal(outs[0][1], outs[1][1])
                for name in ("goal", "ok", "has", "on_via", "final"):
                    np.testing.assert_array_equal(getattr(envs[0].goals, name), getattr(envs[1].goals, name))
        assert len(envs[1]._starts) == 3 and envs[1].starts_reused == 3  # each task searched once
    finally:
        for e in envs:
            e.close()


@pytest.mark.slow
@pytest.mark.parametrize("n_arms", [2, 1])
def test_episode_starts_searched_together_are_the_starts_searched_one_by_one(n_arms):
    """``VecReach.set_tasks`` (one batched branch search, a task twice among them) gives the frames,
    goals and steps, to the bit, of one ``set_task`` after the other, and remembers the same starts."""
    tasks = split_tasks("test", 6, n_arms)
    ks = np.array([0, 1, 2, 3, 1, 4, 5])  # task 1 twice: the second time from the start cache
    envs = [VecReach(7, n_arms, collisions="capsule", start_cache=c) for c in (100, 100, 0)]
    ctl = GoalLineController()
    try:
        for i, k in enumerate(ks):
            envs[0].set_task(i, tasks, k)
        envs[1].set_tasks(np.arange(7), tasks, ks)
        envs[2].set_tasks(np.arange(7), tasks, ks)
        assert envs[0].starts_reused == envs[1].starts_reused == 1 and envs[2].starts_reused == 0
        with pytest.raises(ValueError, match="distinct envs"):
            envs[2].set_tasks([0, 0], tasks, [1, 2])
        assert envs[0]._starts.keys() == envs[1]._starts.keys()
        for a, b in zip(envs[0]._starts.values(), envs[1]._starts.values()):
            for x, y in zip(a, b):
                np.testing.assert_array_equal(x, y)
        for _ in range(6):
            outs = [e.step(ctl.act(e)) for e in envs]
            for o in outs[1:]:
                np.testing.assert_array_equal(outs[0][0], o[0])
                np.testing.assert_array_equal(outs[0][1], o[1])
            for e in envs[1:]:
                for name in ("goal", "ok", "has", "on_via", "final", "_exact", "_still"):
                    np.testing.assert_array_equal(getattr(envs[0].goals, name), getattr(e.goals, name))
    finally:
        for e in envs:
            e.close()


@pytest.mark.parametrize("shape", [(2, 9), (128, 9), (12, 65, 9), (12, 65, 2, 3)])
def test_pair_distances_sum_the_squares_as_the_numpy_calls_they_replace(shape):
    """``pair_dist2`` reproduces np.linalg.norm's and np.einsum's sums to the bit (the einsum order is
    numpy's: if a numpy release changes it, this fails and the frames would drift by round-off)."""
    rng = np.random.default_rng(len(shape))
    own, other = rng.normal(size=shape + (3,)), rng.normal(size=shape[:-1] + (9, 3))
    diff = other[..., None, :, :] - own[..., :, None, :]
    np.testing.assert_array_equal(
        pair_dist2(other, own), np.add.reduce(diff * diff, axis=-1)
    )  # np.linalg.norm squared
    np.testing.assert_array_equal(
        pair_dist2(other, own, EINSUM_ORDER), np.einsum("...k,...k->...", diff, diff)
    )


def test_small_batch_quaternion_matrices_are_quat_to_matrix_byte_for_byte():
    """``ReachPolicy.observe`` turns the hand quaternions into matrices on Python floats; the bytes
    (signed zeros included) are ``quat_to_matrix``'s."""
    from vlinbt.geometry import quat_to_matrix

    rng = np.random.default_rng(7)
    for b in (1, 2, 3):
        for _ in range(300):
            q = rng.normal(size=(b, 4))
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            if rng.uniform() < 0.3:
                q[:, rng.integers(4)] = 0.0  # exact zeros: the signs of zero products
            assert kin.quat_matrices_small(list(q)).tobytes() == quat_to_matrix(q).tobytes()


def test_hand_links_and_chain_helpers_match_the_frozen_reference():
    """``links_of_chain`` (the hand's origin read off the flange's product) and ``own_kinematics``
    (one chain for the Jacobian and the lookahead) against the reference's separate calls, to the bit."""
    from vlinbt.policy.features import own_kinematics

    rng = np.random.default_rng(8)
    for b in (1, 2, 3, 40, 96, 130):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7))
        g = np.clip(q + rng.normal(0, 0.8, q.shape), JOINT_LOWER, JOINT_UPPER)
        base = _base(rng, b)
        for mine, old in zip(kin.fk_links(q, base), ref.fk_links(q, base)):
            np.testing.assert_array_equal(mine, old)
        jac, own, world = own_kinematics(q, g, base[:, :3, :3], base[:, :3, 3])
        np.testing.assert_array_equal(jac, ref.jacobian(q)[0])
        want_own, want_world = ref.ref_ahead_in_both_frames(q, g, base[:, :3, :3], base[:, :3, 3])
        np.testing.assert_array_equal(own, want_own)
        np.testing.assert_array_equal(world, want_world)

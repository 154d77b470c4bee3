"""ReachPolicy, the behaviours' entry point: shipped checkpoint, bounded steps, reaching easy targets."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from vlinbt.errors import CheckpointError
from vlinbt.policy import kinematics as kin
from vlinbt.policy.features import OBS
from vlinbt.policy.inference import DEFAULT_CHECKPOINT, ReachPolicy, base_link_origin
from vlinbt.ports import MotionPlanner
from vlinbt.sim.panda import HOME_Q, MAX_DELTA_Q, load_panda, read_arm_state, reset_arm

BASES = [np.array([0.0, 0.35, 0.0]), np.array([0.0, -0.35, 0.0])]


@pytest.fixture(scope="module")
def policy() -> ReachPolicy:
    return ReachPolicy.load()


@pytest.fixture()
def office():
    """Two Pandas at the office base poses in a fresh PyBullet client."""
    client = p.connect(p.DIRECT)
    bodies = [load_panda(client, b, [0, 0, 0, 1]) for b in BASES]
    yield client, bodies
    p.disconnect(client)


def _easy_targets(rng, n: int) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """Per task, per arm, a world grasp pose of a joint configuration near HOME_Q."""
    out = []
    for _ in range(n):
        task = []
        for b in BASES:
            q = HOME_Q + rng.uniform(-0.3, 0.3, 7)
            pos, rot = kin.fk(q[None], kin.base_matrix(b, np.array([0, 0, 0, 1.0]))[None])
            task.append((pos[0], kin.matrix_to_quat(rot)[0]))
        out.append(task)
    return out


def test_shipped_checkpoint_loads_by_default_and_satisfies_the_planner_protocol(policy):
    from vlinbt.policy.features import FRAME_DIM

    assert policy.path == DEFAULT_CHECKPOINT
    assert isinstance(policy, MotionPlanner)
    assert policy.actor.cfg.frame_dim == FRAME_DIM and policy.goals is not None  # the full frame


def test_missing_checkpoint_is_a_checkpoint_error(tmp_path):
    with pytest.raises(CheckpointError, match="missing.pt"):
        ReachPolicy.load(tmp_path / "missing.pt")


def test_base_frame_is_recovered_from_pybullet_arm_state(office):
    client, bodies = office
    s = read_arm_state(client, bodies[0])
    np.testing.assert_allclose(base_link_origin(s), BASES[0], atol=1e-6)


def test_steps_are_bounded_and_zero_without_a_target(policy, office):
    client, bodies = office
    states = [read_arm_state(client, b) for b in bodies]
    far = (np.array([0.5, 0.35, 0.6]), np.array([1.0, 0, 0, 0]))
    policy.reset()
    dq = policy.act(states, [far, None])
    assert dq[0].shape == (7,) and np.abs(dq[0]).max() <= MAX_DELTA_Q + 1e-9
    np.testing.assert_array_equal(dq[1], np.zeros(7))


def test_policy_reaches_easy_targets_with_both_arms(policy, office):
    """The shipped checkpoint (a residual actor) drives real PyBullet arms to easy dual-arm targets
    through ``ReachPolicy``."""
    assert policy.actor.cfg.residual and policy.fast.residual
    client, bodies = office
    rng = np.random.default_rng(3)
    reached = 0
    tasks = _easy_targets(rng, 4)
    for targets in tasks:
        for b in bodies:
            reset_arm(client, b, HOME_Q)
        policy.reset()
        for _ in range(300):
            states = [read_arm_state(client, b) for b in bodies]
            errs = [
                (
                    np.linalg.norm(s.ee_pos - t[0]),
                    2 * np.arccos(min(1.0, abs(float(np.dot(s.ee_quat, t[1]))))),
                )
                for s, t in zip(states, targets)
            ]
            if all(e[0] <= 0.02 and e[1] <= 0.1 for e in errs):
                reached += 1
                break
            for s, b, d in zip(states, bodies, policy.act(states, targets)):
                reset_arm(client, b, s.q + d)
    assert reached >= 3, f"reached {reached} of {len(tasks)} easy dual-arm tasks"


def test_a_moved_base_or_a_turned_target_is_not_served_from_the_policy_caches(office):
    """ReachPolicy keeps base rotations and target rotations between calls; a base moved or a target
    quaternion changed must give the observation a fresh policy computes."""
    client, bodies = office
    rng = np.random.default_rng(3)
    targets = _easy_targets(rng, 1)[0]
    warm = ReachPolicy.load()
    warm.act([read_arm_state(client, b) for b in bodies], targets)
    p.resetBasePositionAndOrientation(
        bodies[0], [0.05, 0.4, 0.0], p.getQuaternionFromEuler([0, 0, 0.4]), physicsClientId=client
    )
    turned = [(targets[0][0], p.getQuaternionFromEuler([np.pi, 0, 0.3])), targets[1]]
    states = [read_arm_state(client, b) for b in bodies]
    _, cached = warm.observe(states, turned)
    _, fresh = ReachPolicy.load().observe(states, turned)
    np.testing.assert_array_equal(cached[:, -1], fresh[:, -1])


def test_a_base_moved_by_a_millimetre_is_seen_by_a_warm_policy(office):
    """The base frame is kept while the reported base pose stays put (its first link point drifts ~1e-8 m
    as joint 1 turns); a base moved by a millimetre gives a warm policy the same current frame as a fresh
    one."""
    client, bodies = office
    for b, base in zip(bodies, BASES):
        p.resetBasePositionAndOrientation(
            b, base, p.getQuaternionFromEuler([0, 0, 0.7]), physicsClientId=client
        )
    policy = ReachPolicy.load()
    targets = _easy_targets(np.random.default_rng(5), 1)[0]
    for _ in range(8):
        states = [read_arm_state(client, b) for b in bodies]
        dq = policy.act(states, targets)
        for b, s, d in zip(bodies, states, dq):
            reset_arm(client, b, s.q + d)
    p.resetBasePositionAndOrientation(
        bodies[0], BASES[0] + [0.001, 0, 0], p.getQuaternionFromEuler([0, 0, 0.7]), physicsClientId=client
    )
    states = [read_arm_state(client, b) for b in bodies]
    _, warm = policy.observe(states, targets)
    _, fresh = ReachPolicy.load().observe(states, targets)
    # the frame's blocks before the goal tracker's (whose goals a warm policy has refined already)
    own = slice(0, OBS.goal_step.start)
    np.testing.assert_array_equal(warm[0, -1, own], fresh[0, -1, own])  # the moved base, converted again
    np.testing.assert_allclose(warm[1, -1, own], fresh[1, -1, own], atol=1e-6)  # the kept one: drift only


def test_the_line_planner_reaches_easy_targets_with_bounded_steps(office):
    """``--motion line`` (the analytic prior, no network) drives real PyBullet arms to easy dual-arm
    targets through the MotionPlanner port, never stepping a joint more than MAX_DELTA_Q."""
    from vlinbt.motion import make_motion_planner
    from vlinbt.policy.line_policy import LinePolicy

    planner = make_motion_planner("line", None)
    assert isinstance(planner, LinePolicy) and isinstance(planner, MotionPlanner)
    client, bodies = office
    tasks = _easy_targets(np.random.default_rng(4), 3)
    reached = 0
    for targets in tasks:
        for b in bodies:
            reset_arm(client, b, HOME_Q)
        planner.reset()
        for _ in range(300):
            states = [read_arm_state(client, b) for b in bodies]
            if all(np.linalg.norm(s.ee_pos - t[0]) <= 0.02 for s, t in zip(states, targets)):
                reached += 1
                break
            steps = planner.act(states, targets)
            assert max(float(np.abs(d).max()) for d in steps) <= MAX_DELTA_Q + 1e-12
            for s, b, d in zip(states, bodies, steps):
                reset_arm(client, b, s.q + d)
    assert reached >= 2, f"reached {reached} of {len(tasks)} easy dual-arm tasks"
    assert planner.act(states, [None, None])[0].tolist() == [0.0] * 7

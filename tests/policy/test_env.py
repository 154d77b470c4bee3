"""The WsReach env: registered with Gymnasium, observations in each base frame, rewards, termination."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import vlinbt.policy  # noqa: F401  (registers the env)
from vlinbt.geometry import quat_from_yaw, quat_multiply
from vlinbt.policy import kinematics as kin
from vlinbt.policy.dataset import Tasks
from vlinbt.policy.env import ReachConfig, VecReach
from vlinbt.policy.features import FRAME_DIM, HISTORY
from vlinbt.sim.panda import HOME_Q, MAX_DELTA_Q


def _task(base_y=(0.35, -0.35), q_start=None, q_target=None) -> Tasks:
    n = len(base_y)
    base_pos = np.array([[[0.0, y, 0.0] for y in base_y]])
    base_quat = np.tile([0, 0, 0, 1.0], (1, n, 1))
    q_start = np.tile(HOME_Q, (1, n, 1)) if q_start is None else q_start
    q_target = np.tile(HOME_Q + [0.3, 0.2, 0, 0.2, 0, 0, 0], (1, n, 1)) if q_target is None else q_target
    bm = kin.base_matrix(base_pos[0], base_quat[0])
    tp, tr = kin.fk(q_target[0], bm)
    return Tasks(
        base_pos,
        base_quat,
        q_start,
        q_target,
        tp[None],
        kin.matrix_to_quat(tr)[None],
        np.zeros((1, n), np.int8),
    )


def test_gymnasium_make_gives_per_arm_two_frame_observations():
    env = gym.make("vlinbt/WsReach-v0")
    obs, info = env.reset(seed=0)
    assert obs.shape == (2, HISTORY, FRAME_DIM)
    np.testing.assert_array_equal(obs[:, 0], obs[:, 1])  # no past yet: the previous frame repeats
    assert env.action_space.shape == (2, 7) and env.action_space.high.max() == MAX_DELTA_Q
    obs2, r, term, trunc, info = env.step(np.zeros((2, 7), np.float32))
    np.testing.assert_array_equal(obs2[:, 0], obs[:, 1])  # history shifts by one frame
    assert info["arm_rewards"].shape == (2,)
    env.close()


def test_observation_is_the_same_when_the_whole_scene_moves_rigidly():
    t = _task()
    # Rotate and shift the world: bases and targets move together, so base-frame observations don't change.
    yaw, shift = 0.7, np.array([0.4, -1.2, 0.0])
    qz = quat_from_yaw(yaw)
    rz = kin.quat_to_matrix(qz)
    moved = Tasks(
        (t.base_pos @ rz.T) + shift,
        np.array([[quat_multiply(qz, q) for q in t.base_quat[0]]]),
        t.q_start,
        t.q_target,
        (t.target_pos @ rz.T) + shift,
        np.array([[quat_multiply(qz, q) for q in t.target_quat[0]]]),
        t.kind,
    )
    env = VecReach(2, 2)
    env.set_task(0, t, 0)
    env.set_task(1, moved, 0)
    obs = env.obs()
    np.testing.assert_allclose(obs[0], obs[1], atol=1e-5)
    env.close()


def test_approaching_the_target_is_rewarded_and_retreating_penalised():
    t = _task(base_y=(0.0,))
    env = VecReach(1, 1, ReachConfig())
    env.set_task(0, t, 0)
    toward = np.sign(t.q_target[0] - t.q_start[0]) * 0.02
    _, r_toward, _, _ = env.step(toward[None])
    env.set_task(0, t, 0)
    _, r_away, _, _ = env.step(-toward[None])
    assert r_toward[0, 0] > 0 > r_away[0, 0]
    env.close()


def test_episode_ends_with_success_when_every_arm_is_at_its_target():
    q = np.tile(HOME_Q, (1, 2, 1))
    t = _task(q_start=q, q_target=q)
    env = VecReach(1, 2)
    env.set_task(0, t, 0)
    _, r, done, info = env.step(np.zeros((1, 2, 7)))
    assert done[0] and info["success"][0] and not info["collision"][0]
    assert np.all(r[0] >= ReachConfig().r_reach)


def test_collision_ends_the_episode_with_the_collision_penalty():
    t = _task(base_y=(0.0,))
    env = VecReach(1, 1)
    env.set_task(0, t, 0)
    # Drive the shoulder and elbow down into the desk.
    for _ in range(60):
        _, r, done, info = env.step(np.array([[[0, MAX_DELTA_Q, 0, MAX_DELTA_Q, 0, 0, 0]]]))
        if done[0]:
            break
    assert info["collision"][0] and r[0, 0] <= ReachConfig().r_collision + 0.5
    env.close()


def test_episode_times_out_after_max_steps():
    t = _task(base_y=(0.0,))
    env = VecReach(1, 1, ReachConfig(max_steps=3))
    env.set_task(0, t, 0)
    dones = [env.step(np.zeros((1, 1, 7)))[2][0] for _ in range(3)]
    assert dones == [False, False, True]


def test_actions_are_clipped_to_the_joint_step_bound():
    t = _task(base_y=(0.0,))
    env = VecReach(1, 1)
    env.set_task(0, t, 0)
    q0 = env.q.copy()
    env.step(np.full((1, 1, 7), 1.0))
    assert np.abs(env.q - q0).max() <= MAX_DELTA_Q + 1e-12

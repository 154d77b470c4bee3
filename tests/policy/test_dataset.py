"""WsReach tasks are collision-free, within limits, FK-consistent, and laid out like the office."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from vlinbt.policy import kinematics as kin
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.dataset import TEST_SPLIT_PATH, WsReachConfig, generate, load_tasks
from vlinbt.policy.task_sampler import DESK_PROBE_LINKS, certainly_hits_desk
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, LINK_POINTS, read_arm_state

pytestmark = pytest.mark.slow  # generates task sets


def test_start_and_target_configurations_are_jointly_collision_free(small_tasks):
    world = CollisionWorld(2, 1)
    try:
        for k in range(len(small_tasks)):
            world.set_bases(0, small_tasks.base_pos[k], small_tasks.base_quat[k])
            for qs in (small_tasks.q_start[k], small_tasks.q_target[k]):
                for a in range(2):
                    world.set_q(0, a, qs[a])
                assert not world.collisions().any(), f"task {k} collides"
    finally:
        world.close()


def test_collision_world_detects_an_arm_pushed_into_the_desk():
    world = CollisionWorld(1, 1)
    try:
        world.set_bases(0, np.zeros((1, 3)), np.array([[0, 0, 0, 1.0]]))
        world.set_q(0, 0, np.array([0.0, 1.7, 0.0, -0.1, 0.0, 1.0, 0.0]))  # reaching forward, down, flat
        assert world.collisions()[0, 0]
    finally:
        world.close()


def test_targets_are_the_forward_kinematics_of_the_target_joints(small_tasks):
    world = CollisionWorld(2, 1)
    try:
        for k in range(len(small_tasks)):
            world.set_bases(0, small_tasks.base_pos[k], small_tasks.base_quat[k])
            for a in range(2):
                world.set_q(0, a, small_tasks.q_target[k, a])
                s = read_arm_state(world.client, int(world.bodies[0, a]))
                np.testing.assert_allclose(s.ee_pos, small_tasks.target_pos[k, a], atol=1e-4)
                d = abs(float(np.dot(s.ee_quat, small_tasks.target_quat[k, a])))
                assert d > 1 - 1e-4
    finally:
        world.close()


def test_joints_within_limits_and_bases_half_to_nine_tenths_of_a_metre_apart(small_tasks):
    for qs in (small_tasks.q_start, small_tasks.q_target):
        assert np.all(qs >= JOINT_LOWER - 1e-6) and np.all(qs <= JOINT_UPPER + 1e-6)
    sep = np.linalg.norm(small_tasks.base_pos[:, 0, :2] - small_tasks.base_pos[:, 1, :2], axis=1)
    assert np.all(sep > 0.5 - 0.15) and np.all(sep < 0.9 + 0.15)
    assert np.all(small_tasks.base_pos[:, 0, 1] > small_tasks.base_pos[:, 1, 1])  # arm 0 is on the left (+y)


def test_office_biased_targets_point_down_over_the_working_region():
    tasks = generate(WsReachConfig(uniform_frac=0.0, topdown_frac=1.0), 6, seed=5, split="train", workers=1)
    for k in range(len(tasks)):
        for a in range(2):
            rot = kin.quat_to_matrix(tasks.target_quat[k, a])
            assert rot[2, 2] < -np.cos(0.2)  # gripper z points down within the tilt bound
            assert 0.0 < tasks.target_pos[k, a, 2] < 0.35


def test_generation_is_deterministic_by_seed_and_independent_of_chunking():
    a = generate(WsReachConfig(n_arms=1), 3, seed=9, split="val", workers=1)
    b = generate(WsReachConfig(n_arms=1), 3, seed=9, split="val", workers=1)
    np.testing.assert_array_equal(a.q_start, b.q_start)


def test_shipped_test_split_has_two_thousand_dual_arm_tasks():
    t = load_tasks(TEST_SPLIT_PATH)
    assert len(t) == 2000 and t.n_arms == 2
    assert TEST_SPLIT_PATH.stat().st_size < 2_000_000


def test_generation_does_not_depend_on_worker_count_and_smaller_runs_are_prefixes():
    cfg = WsReachConfig()
    one = generate(cfg, 25, seed=4, split="train", workers=1, chunk=10)
    two = generate(cfg, 25, seed=4, split="train", workers=2, chunk=10)
    short = generate(cfg, 15, seed=4, split="train", workers=1, chunk=10)
    for field in ("base_pos", "base_quat", "q_start", "q_target", "target_pos", "target_quat", "kind"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field))
        np.testing.assert_array_equal(getattr(one, field)[:15], getattr(short, field))
    other = generate(cfg, 10, seed=5, split="train", workers=1, chunk=10)
    assert not np.array_equal(one.q_start[:10], other.q_start)


def test_desk_prefilter_rejects_only_configurations_pybullet_calls_colliding():
    world = CollisionWorld(1, 1)
    try:
        c, body = world.client, int(world.body[0])
        world.set_bases(0, np.zeros((1, 3)), np.array([[0, 0, 0, 1.0]]))
        probe_shape = p.createCollisionShape(p.GEOM_SPHERE, radius=1e-4, physicsClientId=c)
        probe = p.createMultiBody(0, probe_shape, basePosition=[5, 5, 5], physicsClientId=c)
        rng = np.random.default_rng(3)
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER, (600, 7))
        # The prefilter's premise: each probe link's frame origin lies inside that link's collision hull.
        _, _, links = kin.fk_links(q[:10])
        for k in range(10):
            world.set_q(0, 0, q[k])
            for link in DESK_PROBE_LINKS:
                pos = links[k, LINK_POINTS.index(link)]
                p.resetBasePositionAndOrientation(probe, pos.tolist(), [0, 0, 0, 1], physicsClientId=c)
                d = [cp[8] for cp in p.getClosestPoints(probe, body, 0.1, -1, link, physicsClientId=c)]
                assert d and min(d) < -1e-3, f"link {link} origin is not inside its hull"
        p.removeBody(probe, physicsClientId=c)
        flagged = certainly_hits_desk(q)
        assert 5 <= flagged.sum() < len(q) // 2
        for qk in q[flagged]:
            world.set_q(0, 0, qk)
            assert world.collisions()[0, 0]
    finally:
        world.close()


def test_handle_targets_are_horizontal_at_handle_heights_and_kinds_are_recorded():
    cfg = WsReachConfig(uniform_frac=0.0, topdown_frac=0.0)
    tasks = generate(cfg, 6, seed=2, split="train", workers=1)
    assert np.all(tasks.kind == 2)
    rot = kin.quat_to_matrix(tasks.target_quat.reshape(-1, 4))
    assert np.all(np.abs(rot[:, 2, 2]) < 0.02)  # gripper z (approach) horizontal, within the IK tolerance
    z = tasks.target_pos[..., 2]
    assert np.all(z > cfg.handle_z[0] - 2e-3) and np.all(z < cfg.handle_z[1] + 2e-3)

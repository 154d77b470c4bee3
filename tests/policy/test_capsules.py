"""The capsule checks bound the Panda's collision meshes, and the capsule env gives the meshes' answers."""

from __future__ import annotations

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.capsules import CapsuleChecker, CapsuleLineChecker
from vlinbt.policy.collision_checks import CollisionWorld, LineChecker
from vlinbt.policy.env import VecReach
from vlinbt.policy.evaluate import GoalLineController
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER


def test_every_mesh_contact_is_in_the_broad_phase(small_tasks):
    """Random configurations on the tasks' bases: wherever PyBullet finds a contact, the capsules
    (radius scale 1) flag the arm ``maybe`` (they bound the hulls); ``hit`` is exactly a negative gap."""
    rng = np.random.default_rng(0)
    world = CollisionWorld(2, 1)
    qs, bases, truth = [], [], []
    for k in range(150):
        i = k % len(small_tasks)
        world.set_bases(0, small_tasks.base_pos[i], small_tasks.base_quat[i])
        q = (
            rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 7))
            if k % 2
            else small_tasks.q_start[i] + rng.normal(0, 0.4, (2, 7))
        )
        q = np.clip(q, JOINT_LOWER, JOINT_UPPER)
        for a in range(2):
            world.set_q(0, a, q[a])
        truth.append(world.collisions()[0])
        qs.append(q)
        bases.append(kin.base_matrix(small_tasks.base_pos[i], small_tasks.base_quat[i]))
    world.close()
    truth = np.array(truth)
    hit, gap, maybe = CapsuleChecker().check(np.array(qs), np.array(bases))
    assert truth.sum() > 10  # the states do contain contacts
    assert not (truth & ~maybe).any()
    assert np.all(gap[hit] < 0) and np.all(gap[~hit] >= 0)


def test_capsule_env_and_line_checks_give_the_mesh_answers(small_tasks):
    tasks = small_tasks.subset(slice(0, 6))
    runs = {}
    for mode in ("mesh", "capsule"):
        env = VecReach(6, 2, collisions=mode)
        for i in range(6):
            env.set_task(i, tasks, i)
        ctl, hits, qs = GoalLineController(), [], []
        for _ in range(40):
            _, _, _, info = env.step(ctl.act(env))
            hits.append(info["arm_collision"].copy())
            qs.append(env.q.copy())
        runs[mode] = (np.array(hits), np.array(qs), env.mesh_checked)
        env.close()
    assert np.array_equal(runs["mesh"][0], runs["capsule"][0])
    assert np.allclose(runs["mesh"][1], runs["capsule"][1])
    assert runs["capsule"][2] < runs["mesh"][2]  # the broad phase spared mesh checks
    base = kin.base_matrix(tasks.base_pos[0, 0], tasks.base_quat[0, 0])
    other = (
        kin.base_matrix(tasks.base_pos[0, 1], tasks.base_quat[0, 1]),
        tasks.q_start[0, 1],
        tasks.q_target[0, 1],
    )
    mesh, cap = LineChecker(), CapsuleLineChecker()
    rng = np.random.default_rng(1)
    for _ in range(8):
        g = np.clip(tasks.q_start[0, 0] + rng.normal(0, 1.0, 7), JOINT_LOWER, JOINT_UPPER)
        assert mesh.hits(base, tasks.q_start[0, 0], g, other) == cap.hits(base, tasks.q_start[0, 0], g, other)
    mesh.close()


def test_the_shipped_wrist_table_is_what_the_meshes_say():
    from vlinbt.policy.capsules import WRIST_TABLE_PATH, wrist_contact_table

    with np.load(WRIST_TABLE_PATH) as z:
        shipped, lower, step = z["table"], z["lower"], float(z["step"])
    tab, lo, st = wrist_contact_table(step)
    assert np.array_equal(tab, shipped) and np.allclose(lo, lower) and st == step
    assert 0.0 < tab.mean() < 0.5

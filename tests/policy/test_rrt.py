"""The RRT-Connect baseline plans around the desk and its path reaches the target."""

from __future__ import annotations

import time

import numpy as np
import pybullet as p

from vlinbt.policy import kinematics as kin
from vlinbt.policy.dataset import Tasks
from vlinbt.policy.env import VecReach
from vlinbt.policy.expert import CollisionAwareExpert
from vlinbt.policy.joint_paths import cpu_time_limit
from vlinbt.policy.rrt_connect import RRTConnectPlanner
from vlinbt.sim.panda import HOME_Q, MAX_DELTA_Q, load_panda, read_arm_state, reset_arm


def test_rrt_connect_finds_and_follows_a_path_on_an_easy_task():
    client = p.connect(p.DIRECT)
    try:
        body = load_panda(client, [0, 0, 0], [0, 0, 0, 1])
        q_goal = HOME_Q + np.array([0.8, 0.3, 0.0, 0.4, 0.0, -0.2, 0.0])
        pos, rot = kin.fk(q_goal[None])
        target = (pos[0], kin.matrix_to_quat(rot)[0])
        planner = RRTConnectPlanner(n_arms=1, time_limit=5.0)
        for _ in range(300):
            s = read_arm_state(client, body)
            if np.linalg.norm(s.ee_pos - target[0]) < 0.005:
                break
            dq = planner.act([s], [target])[0]
            assert planner.last_plan_ok
            assert np.abs(dq).max() <= MAX_DELTA_Q + 1e-9
            reset_arm(client, body, s.q + dq)
        assert np.linalg.norm(read_arm_state(client, body).ee_pos - target[0]) < 0.005
        planner.close()
    finally:
        p.disconnect(client)


def test_collision_aware_expert_reaches_a_single_arm_task_without_collision():
    q_target = HOME_Q + np.array([-0.6, 0.4, 0.0, 0.5, 0.0, -0.3, 0.5])
    bm = kin.base_matrix(np.zeros((1, 3)), np.array([[0, 0, 0, 1.0]]))
    tp, tr = kin.fk(q_target[None], bm)
    t = Tasks(
        np.zeros((1, 1, 3)), np.array([[[0, 0, 0, 1.0]]]), HOME_Q[None, None], q_target[None, None],
        tp[None], kin.matrix_to_quat(tr)[None], np.zeros((1, 1), np.int8),
    )  # fmt: skip
    env = VecReach(1, 1)
    env.set_task(0, t, 0)
    expert = CollisionAwareExpert(1, 1)
    for _ in range(300):
        _, _, done, info = env.step(expert.act(env))
        if done[0]:
            break
    assert info["success"][0] and not info["collision"][0]
    env.close()


def _one_arm_task():
    client = p.connect(p.DIRECT)
    body = load_panda(client, [0, 0, 0], [0, 0, 0, 1])
    q_goal = HOME_Q + np.array([0.8, 0.3, 0.0, 0.4, 0.0, -0.2, 0.0])
    pos, rot = kin.fk(q_goal[None])
    return client, body, (pos[0], kin.matrix_to_quat(rot)[0])


def test_cpu_time_limit_counts_this_threads_cpu_not_the_wall_clock():
    limit = cpu_time_limit(0.02)
    time.sleep(0.05)  # waiting uses no CPU
    assert not limit.eval()
    t = time.thread_time()
    while time.thread_time() - t < 0.03:
        pass
    assert limit.eval()


def test_a_plan_is_charged_its_cpu_time_and_counted_once_per_new_target(monkeypatch):
    client, body, target = _one_arm_task()
    try:
        planner = RRTConnectPlanner(n_arms=1, time_limit=5.0)
        real_valid = planner._valid

        def slow_valid(q):  # the wall clock runs on while the planner waits, as on a busy machine
            time.sleep(0.0005)
            return real_valid(q)

        monkeypatch.setattr(planner, "_valid", slow_valid)
        s = read_arm_state(client, body)
        planner.act([s], [target])
        assert planner.plan_count == 1 and planner.last_plan_ok
        assert 0 < planner.last_plan_s < 0.5 * planner.last_plan_wall_s
        planner.act([s], [target])  # the same target: follows the plan
        assert planner.plan_count == 1
        planner.reset(0)
        planner.act([s], [target])  # forgotten: planned again
        assert planner.plan_count == 2
        planner.close()
    finally:
        p.disconnect(client)


def test_timed_rrt_charges_each_plan_once():
    from vlinbt.motion import TimedRRT

    client, body, target = _one_arm_task()
    try:
        timed = TimedRRT(1)
        s = read_arm_state(client, body)
        timed.act([s], [target])
        timed.act([s], [target])
        assert timed.plans == 1
        assert timed.take_planning_time() == timed.planning_s == timed.planner.last_plan_s > 0
        assert timed.take_planning_time() == 0.0
        assert timed.planning_wall_s > 0
        timed.planner.close()
    finally:
        p.disconnect(client)

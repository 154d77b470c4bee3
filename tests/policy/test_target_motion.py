"""The dynamic WsReach split: schedules drawn by seed, checked like static targets, played by VecReach."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vlinbt.policy import kinematics as kin
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.dataset import DYNAMIC_SPLIT_PATH, generate_dynamic, load_tasks
from vlinbt.policy.env import VecReach
from vlinbt.policy.evaluate import main
from vlinbt.policy.target_motion import DT, TargetMotionConfig
from vlinbt.policy.task_sampler import certainly_hits_desk


def segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    """Shortest distance between the segments a0-a1 and b0-b1 (3-vectors), by dense sampling of one."""
    u = np.linspace(0.0, 1.0, 201)[:, None]
    pts = a0 + u * (a1 - a0)
    d = b1 - b0
    w = np.clip(((pts - b0) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(pts - (b0 + w[:, None] * d), axis=1).min())


@pytest.fixture(scope="module")
def dynamic_tasks():
    return generate_dynamic(12, seed=7, workers=1)


def test_the_dynamic_split_is_the_same_for_the_same_seed(dynamic_tasks):
    again = generate_dynamic(12, seed=7, workers=1)
    for k, v in dynamic_tasks.schedule.arrays().items():
        np.testing.assert_array_equal(v, getattr(again.schedule, k), err_msg=k)
    np.testing.assert_array_equal(dynamic_tasks.q_start, again.q_start)
    other = generate_dynamic(12, seed=8, workers=1)
    assert not np.array_equal(other.schedule.move_start, again.schedule.move_start)


def test_every_move_is_reachable_clear_and_within_the_limits(dynamic_tasks):
    """Each move's pose is the FK of its stored joints, clear of the desk and of the partner's final
    joints; a jump moves at most 15 cm / 0.5 rad, a glide at most 0.2 m/s, and every move ends by 220."""
    s, cfg = dynamic_tasks.schedule, TargetMotionConfig()
    assert (s.move_start >= 0).any(axis=(1, 2)).all()  # every task moves some target
    world = CollisionWorld(2, 1)
    try:
        for k in range(len(dynamic_tasks)):
            bm = kin.base_matrix(dynamic_tasks.base_pos[k], dynamic_tasks.base_quat[k])
            world.set_bases(0, dynamic_tasks.base_pos[k], dynamic_tasks.base_quat[k])
            final_q = dynamic_tasks.q_target[k].astype(float).copy()
            for a in range(2):
                prev = dynamic_tasks.target_pos[k, a]
                for j in np.flatnonzero(s.move_start[k, a] >= 0):
                    p, _ = kin.fk(s.move_q[k, a, j][None].astype(float), bm[a][None])
                    assert np.linalg.norm(p[0] - s.move_pos[k, a, j]) < 2e-3
                    assert not certainly_hits_desk(s.move_q[k, a, j][None])[0]
                    dist = np.linalg.norm(s.move_pos[k, a, j] - prev)
                    dur = s.move_end[k, a, j] - s.move_start[k, a, j]
                    if dur == 0:
                        assert dist <= cfg.jump_dist[1] + 1e-5
                    if dur > 0:
                        assert dist / (dur * DT) <= cfg.glide_speed[1] + 1e-5
                    assert s.move_end[k, a, j] <= cfg.last_end
                    prev = s.move_pos[k, a, j]
                    final_q[a] = s.move_q[k, a, j]
            for a in range(2):
                world.set_q(0, a, final_q[a])
            assert not world.collisions()[0].any(), k
    finally:
        world.close()


def test_a_crossing_move_passes_through_the_partners_path():
    tasks = generate_dynamic(40, seed=3, workers=1)
    s = tasks.schedule
    crossing = np.flatnonzero(s.crossing)
    assert 0 < len(crossing) < len(tasks)
    for k in crossing:
        bm = kin.base_matrix(tasks.base_pos[k], tasks.base_quat[k])
        ok = False
        for b in range(2):
            a = 1 - b
            if (s.move_start[k, b] >= 0).sum() != 1 or s.move_start[k, b, 0] < 0:
                continue
            a_start, _ = kin.fk(tasks.q_start[k, a][None].astype(float), bm[a][None])
            used = np.flatnonzero(s.move_start[k, a] >= 0)
            a_end = s.move_pos[k, a, used[-1]] if len(used) else tasks.target_pos[k, a]
            d = segment_distance(tasks.target_pos[k, b], s.move_pos[k, b, 0], a_start[0], a_end)
            ok |= d < 5e-3
        assert ok, k


def test_vecreach_puts_the_target_where_the_schedule_says(dynamic_tasks):
    """A still arm's observed target: the start target before a move, the new pose from a jump's step on,
    halfway along a glide at its midpoint; success waits for the last move."""
    s = dynamic_tasks.schedule
    k, a, j = next(
        (k, a, j)
        for k in range(len(dynamic_tasks))
        for a in range(2)
        for j in range(2)
        if s.move_start[k, a, j] >= 0 and (j == 0 or s.move_start[k, a, 0] >= 0)
    )
    env = VecReach(1, 2)
    try:
        env.set_task(0, dynamic_tasks, k)
        t0, t1 = int(s.move_start[k, a, j]), int(s.move_end[k, a, j])
        prev = dynamic_tasks.target_pos[k, a] if j == 0 else s.move_pos[k, a, j - 1]
        seen = {}
        for _ in range(t1 + 1):
            env.step(np.zeros((1, 2, 7)))
            seen[int(env.steps[0])] = env.t_pos[0, a].copy()
        if t0 - 1 >= 1:
            np.testing.assert_allclose(seen[t0 - 1], prev, atol=1e-6)
        np.testing.assert_allclose(seen[t1], s.move_pos[k, a, j], atol=1e-6)
        if t1 > t0 + 1:
            mid = (t0 + t1) // 2
            f = (mid - t0) / (t1 - t0)
            np.testing.assert_allclose(seen[mid], prev + f * (s.move_pos[k, a, j] - prev), atol=1e-5)
        # The observation's target columns follow: the env's frames are built from t_pos.
        p_b, _ = env.targets_in_base()
        rb = env.base_rot[0, a]
        np.testing.assert_allclose(rb @ p_b[a] + env.base_pos[0, a], env.t_pos[0, a], atol=1e-9)
    finally:
        env.close()


def test_an_arm_at_its_first_target_has_not_succeeded_before_the_target_moves(dynamic_tasks):
    """Both arms placed on their start targets: a static task succeeds at once, a moving one not."""
    env = VecReach(1, 2)
    try:
        k = int(np.argmax(dynamic_tasks.schedule.move_start.max(axis=(1, 2)) > 5))
        env.set_task(0, dynamic_tasks, k)
        env.q[0] = dynamic_tasks.q_target[k]
        _, _, done, info = env.step(np.zeros((1, 2, 7)))
        assert env.at_target()[0].all() and not info["success"][0]
        static = dynamic_tasks.subset(slice(k, k + 1))
        static.schedule = None
        env.set_task(0, static, 0)
        env.q[0] = static.q_target[0]
        _, _, done, info = env.step(np.zeros((1, 2, 7)))
        assert info["success"][0]
    finally:
        env.close()


@pytest.mark.skipif(not DYNAMIC_SPLIT_PATH.is_file(), reason="the dynamic split file is not shipped")
def test_the_shipped_dynamic_split_is_2000_dual_arm_tasks_with_schedules():
    tasks = load_tasks(DYNAMIC_SPLIT_PATH)
    assert len(tasks) == 2000 and tasks.n_arms == 2 and tasks.schedule is not None
    assert 0.05 < tasks.schedule.crossing.mean() < 0.5
    again = generate_dynamic(4, seed=0, workers=1)
    np.testing.assert_array_equal(tasks.schedule.move_start[:4], again.schedule.move_start)


@pytest.mark.slow
def test_evaluate_runs_the_dynamic_split(tmp_path):
    out = tmp_path / "r.json"
    args = ["--split", "dynamic", "--tasks", "4", "--arms", "2", "--json", "--out", str(out)]
    assert main([*args, "--baseline", "goal"]) == 0
    res = json.loads(out.read_text())
    assert res["split"] == "dynamic" and res["tasks"] == 4
    assert {"success_rate", "collision_rate", "median_pos_error_m", "mean_steps_to_success"} <= set(res)


def test_rrt_replans_when_a_target_moves_and_is_charged_its_planning(dynamic_tasks):
    """A task where one arm's target jumps: the RRT baseline plans at the start and again after the
    jump, and with charging its planned arms stand still for the plans' CPU time."""
    from vlinbt.policy.rrt_connect import evaluate_rrt

    s = dynamic_tasks.schedule
    jumps = (s.move_start >= 0) & (s.move_end == s.move_start)
    k = int(np.flatnonzero(jumps.any(axis=(1, 2)) & ~s.crossing)[0])
    res = evaluate_rrt(dynamic_tasks.subset(slice(k, k + 1)), charge_planning=True)
    assert res["mean_plans_per_episode"] >= 2
    assert res["planning_charged_to_episode"] and res["mean_charged_steps"] >= 1
    assert res["mean_charged_steps"] >= np.ceil(res["mean_planning_time_s"] / DT)  # each plan rounded up

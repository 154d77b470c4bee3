"""The executor's per-tick hand-over (``TickTrace``): raw rows in, the same series out when it flushes."""

from __future__ import annotations

import math
import time

import numpy as np
import pybullet as p
import pybullet_data
import pytest

from vlinbt.sim.panda import HOME_Q, load_panda, read_arm_state, reset_arm
from vlinbt.telemetry import Telemetry, read_recording, verify_recording


@pytest.fixture
def arms():
    cid = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    bodies = {
        "left": load_panda(cid, [0.0, 0.35, 0.0], [0.0, 0.0, 0.0, 1.0]),
        "right": load_panda(cid, [0.0, -0.35, 0.0], [0.0, 0.0, 0.0, 1.0]),
    }
    yield cid, bodies
    p.disconnect(cid)


def test_trace_rows_become_tick_ms_progress_paths_and_robot_poses(tmp_path, arms):
    cid, bodies = arms
    rrd = tmp_path / "trace.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=7)  # flushes in the middle of the samples, too
    calls: list[float] = []
    trace = tele.tick_trace(["left", "right"], cid, bodies, calls)
    goal = (np.array([0.5, 0.3, 0.3]), np.array([1.0, 0.0, 0.0, 0.0]))
    right_goal = (np.array([0.5, -0.3, 0.3]), np.array([1.0, 0.0, 0.0, 0.0]))
    right = read_arm_state(cid, bodies["right"])  # at rest: one state object, sampled again and again
    right_dist = float(np.linalg.norm(right.ee_pos - right_goal[0]))
    expected_ee, expected_dist = {}, {}
    for t in range(15):
        q = HOME_Q.copy()
        q[0] += 0.05 * t
        reset_arm(cid, bodies["left"], q)
        tele.set_time(t, t / 30.0)
        if t in (2, 4, 5):
            calls.append(float(t))
        if t % 3 == 0:
            states = [read_arm_state(cid, bodies["left"]), right]
            expected_ee[t] = states[0].ee_pos
            goals = [("left", goal), ("right", None)] if t < 9 else [("right", right_goal)]
            if t < 9:
                expected_dist[t] = float(np.linalg.norm(states[0].ee_pos - goal[0]))
            trace.sample(t, t / 30.0, states, goals, t // 6, 0, t % 6 == 0)
        trace.tick(t, t / 30.0, time.perf_counter() - 0.002)  # a tick that took 2 ms
    tele.close()
    ok, said = verify_recording(rrd)
    assert ok, said

    rec = read_recording(rrd)
    tick_ms = rec.scalars("tick_ms")
    assert [t for t, _ in tick_ms] == list(range(15))
    assert all(2.0 <= v < 1000.0 for _, v in tick_ms)
    row = rec.rows("metrics/tick_ms", "Scalars:scalars")[4]
    assert row.times["sim_time"] == pytest.approx(4 / 30.0)
    assert rec.scalars("distance_to_goal/left") == [(t, pytest.approx(d)) for t, d in expected_dist.items()]
    # its Reach had a goal from tick 9 on, its arm stood still (flushed at 7: the state of the batch before)
    assert rec.scalars("distance_to_goal/right") == [
        (9, pytest.approx(right_dist)),
        (12, pytest.approx(right_dist)),
    ]
    assert rec.scalars("retargets") == [(t, t // 6) for t in range(0, 15, 3)]
    assert rec.scalars("replans") == [(t, 0) for t in range(0, 15, 3)]
    # the mean of the policy calls since the sample before: (2) at 3, (4, 5) at 6
    assert rec.scalars("policy_latency_ms") == [(3, 2.0), (6, 4.5)]

    strip = rec.latest("world/trajectories/left", "LineStrips3D:strips", 14)[0]
    np.testing.assert_allclose(strip, [expected_ee[t] for t in sorted(expected_ee)], atol=1e-6)
    assert len(rec.latest("world/trajectories/right", "LineStrips3D:strips", 14)[0]) == 1  # at rest
    link1 = [
        r.tick
        for r in rec.rows("world/robots/left/joints", "Transform3D:child_frame")
        if r.data["Transform3D:child_frame"] == ["left/panda_link1"]
    ]
    assert link1 == [0, 6, 12]  # drawn at the samples that asked for it (the first when the trace was made)
    q0 = HOME_Q[0] + 0.05 * 12
    quat = rec.latest("world/robots/left/joints", "Transform3D:quaternion", 12)
    rows = [
        r
        for r in rec.rows("world/robots/left/joints", "Transform3D:quaternion")
        if r.tick == 12 and r.data["Transform3D:child_frame"] == ["left/panda_link1"]
    ]
    assert quat is not None and len(rows) == 1
    np.testing.assert_allclose(
        rows[0].data["Transform3D:quaternion"][0], [0.0, 0.0, math.sin(q0 / 2), math.cos(q0 / 2)], atol=1e-6
    )


def test_a_trace_made_by_disabled_telemetry_is_none():
    assert Telemetry(enabled=False).tick_trace(["left"], 0, {"left": 0}) is None

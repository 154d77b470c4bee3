"""The executor's per-tick hand-over (``TickTrace``): raw rows in, the same series out when it flushes."""

from __future__ import annotations

import math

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
        trace.rows.extend((t, t / 30.0, 0.002))  # a tick that took 2 ms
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


def test_object_truth_is_read_at_its_cadence_and_when_perception_sees_an_object_move(tmp_path):
    rrd = tmp_path / "objects.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=1000)
    trace = tele.tick_trace([], 0, {})
    true_pos = {"cup": (0.5, 0.1, 0.05), "mouse": (0.4, -0.2, 0.02)}
    reads: list[tuple[int, str]] = []
    tick = 0

    def truth(name):
        reads.append((tick, name))
        return true_pos[name], (0.0, 0.0, 0.0, 1.0)

    cup, mouse = np.array(true_pos["cup"]), np.array(true_pos["mouse"])
    carried = trace.truth_every + 2  # the sample at which the cup is seen to move
    for sample in range(2 * trace.truth_every + 1):  # the executor's samples: every sample_every ticks
        tick = trace.sample_every * sample
        tele.set_time(tick, tick / 30.0)
        if sample == carried:  # the cup is carried 5 cm, and perception sees it there
            true_pos["cup"] = (0.55, 0.1, 0.05)
            cup = np.array(true_pos["cup"])
        if sample == carried + 1:  # the estimate jitters by less than truth_step_m: nothing to read
            cup = cup + 0.002
        trace.objects({"cup": (cup, 0.0), "mouse": (mouse, 0.0)}, truth, ["cup", "mouse"])
    tele.close()

    every = trace.truth_every * trace.sample_every  # ticks between two reads of every object
    moved = carried * trace.sample_every
    assert reads == [
        (0, "cup"),
        (0, "mouse"),
        (every, "cup"),
        (every, "mouse"),
        (moved, "cup"),  # at the sample the cup was seen to move, and only the cup
        (2 * every, "cup"),
        (2 * every, "mouse"),
    ]
    rec = read_recording(rrd)
    # the truth is logged when it changed: at the first sample and at the one the cup moved
    assert [r.tick for r in rec.rows("world/objects/truth", "Boxes3D:centers")] == [0, moved]
    assert rec.latest("world/objects/truth", "Boxes3D:labels", moved) == ["cup", "mouse"]
    np.testing.assert_allclose(
        rec.latest("world/objects/truth", "Boxes3D:centers", moved)[0], true_pos["cup"]
    )
    assert len(rec.rows("world/objects/estimated", "Boxes3D:centers")) == 3  # at 0, at the move, the jitter


def test_a_trace_made_by_disabled_telemetry_is_none():
    assert Telemetry(enabled=False).tick_trace(["left"], 0, {"left": 0}) is None

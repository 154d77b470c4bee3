"""The busy neighbour of ``bench policy --busy-neighbour`` and how ``bench all`` reports its figures."""

from __future__ import annotations

import os

import pytest

from vlinbt.bench import all as bench_all
from vlinbt.bench.neighbour import busy_neighbour


def _children() -> set[int]:
    path = f"/proc/{os.getpid()}/task/{os.getpid()}/children"
    if not os.path.exists(path):
        pytest.skip("no /proc children list here")
    with open(path) as f:
        return {int(x) for x in f.read().split()}


def test_neighbour_spins_on_the_last_core_and_is_gone_after_the_block():
    before = _children()
    with busy_neighbour(settle_s=0.05) as core:
        spinning = _children() - before
        assert len(spinning) == 1
        (pid,) = spinning
        cores = sorted(os.sched_getaffinity(0))
        if len(cores) > 1:
            assert core == cores[-1] and os.sched_getaffinity(pid) == {core}
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            assert b"while True" in f.read()
    assert not (_children() - before)


def test_bench_all_reports_quiet_and_busy_latency():
    lat = {
        "quiet": {
            "inference_ms_per_arm_step": 0.41,
            "inference_ms_per_arm_step_median": 0.4,
            "goal_tracker_ms_per_tick": 0.05,
            "goal_tracker_ms_first_tick": 12.0,
        },
        "busy": {
            "inference_ms_per_arm_step": 0.47,
            "inference_ms_per_arm_step_median": 0.45,
            "goal_tracker_ms_per_tick": 0.06,
            "goal_tracker_ms_first_tick": 14.0,
        },
        "busy_blas_pool": {"inference_ms_per_arm_step": 8.0, "goal_tracker_ms_per_tick": 0.3},
        "blas_pool_threads": 2,
        "line_quiet": {"inference_ms_per_arm_step": 0.11, "inference_ms_per_arm_step_median": 0.1},
        "line_busy": {"inference_ms_per_arm_step": 0.13, "inference_ms_per_arm_step_median": 0.12},
    }
    out = {"generated_utc": "now", "results": {"policy": {"sac_actor": {}, "latency": lat}}, "errors": {}}
    text = bench_all.render_markdown(out)
    assert "0.410 ms / 0.470 ms (0.400 / 0.450 ms; 8.00 ms)" in text and "2-thread BLAS pool" in text
    assert "0.050 ms / 0.060 ms; 12.0 ms" in text
    assert "default motion (`line`" in text and "0.110 ms / 0.130 ms (0.100 / 0.120 ms)" in text

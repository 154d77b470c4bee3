"""policy.evaluate --ray runs the tasks in chunks on Ray and reports the figures one process reports."""

from __future__ import annotations

import json

import pytest

from vlinbt.cluster.evaluation import chunk_bounds
from vlinbt.policy.evaluate import main as evaluate_main


def test_chunks_cover_every_task_once_and_share_the_work():
    for n, envs, workers in ((12, 3, 2), (1, 64, 2), (1000, 64, 16), (7, 2, 3)):
        bounds = chunk_bounds(n, envs, workers)
        assert [i for a, b in bounds for i in range(a, b)] == list(range(n))
        assert len(bounds) >= min(n, workers) and all(b - a <= 4 * envs for a, b in bounds)


@pytest.mark.slow
def test_evaluate_on_ray_gives_the_figures_of_one_process(ray_session, tmp_path):
    common = ["--tasks", "8", "--envs", "2", "--baseline", "goal", "--json"]
    assert evaluate_main([*common, "--out", str(tmp_path / "here.json")]) == 0
    assert evaluate_main([*common, "--ray", "--out", str(tmp_path / "ray.json")]) == 0
    here, ray = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("here", "ray"))
    assert ray.pop("chunks") == 2
    wall_clock = {"controller_ms_per_arm_step_batched", "inference_ms_per_arm_step"}
    for key in set(here) - wall_clock:
        assert ray[key] == pytest.approx(here[key], abs=1e-9), key
    assert ray["success_rate"] == here["success_rate"] and ray["mean_steps"] == here["mean_steps"]

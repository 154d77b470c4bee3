"""The evaluate command: its JSON keys, and the analytic baselines on the same shipped test tasks."""

from __future__ import annotations

import json

import pytest

from vlinbt.policy.evaluate import main

pytestmark = pytest.mark.slow  # evaluates controllers on test tasks

KEYS = {
    "success_rate",
    "collision_rate",
    "median_pos_error_m",
    "mean_pos_error_m",
    "median_orient_error_rad",
    "mean_steps",
    "inference_ms_per_arm_step",
}


def _run(tmp_path, *args) -> dict:
    out = tmp_path / "r.json"
    assert main(["--split", "test", "--tasks", "40", "--arms", "2", "--json", "--out", str(out), *args]) == 0
    return json.loads(out.read_text())


def test_the_straight_line_to_the_tracker_goal_beats_plain_ik_interpolation(tmp_path):
    """``--baseline goal`` steers straight to the observation's IK goal (branch chosen for clearance);
    ``--baseline ik`` interpolates to the nearest PyBullet-style IK solution. Same 40 dual tasks."""
    goal = _run(tmp_path, "--baseline", "goal")
    ik = _run(tmp_path, "--baseline", "ik")
    assert set(goal) >= KEYS and goal["controller"] == "goal" and goal["tasks"] == 40
    assert goal["success_rate"] >= 0.85
    assert goal["success_rate"] >= ik["success_rate"] + 0.2
    assert goal["median_pos_error_m"] < 0.005

"""One reach model at load and at plan time: ``vlinbt.plan --scenario`` and ``vlinbt.run`` write the same
problem for a scene, the desk counts by the items on it (not by a fixed centre), and a desk object beyond
a top-down reach of every arm is refused at load instead of planning as "unsolvable"."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from scenario_copies import copy_scenario

from vlinbt.errors import ConfigError
from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import MAX_TOP_DOWN_REACH_M, SCENARIOS_DIR, load_scenario, restrict_reach
from vlinbt.telemetry import Telemetry


def _find_mouse(tmp_path, mutate):
    return copy_scenario(tmp_path, mutate)


def _back(raw):  # both arms 15 cm further from the desk
    for arm in raw["scene"]["arms"].values():
        arm["base"][0] -= 0.15


def test_arms_further_back_plan_and_the_plan_cli_writes_the_runs_problem(tmp_path):
    path = _find_mouse(tmp_path, _back)
    env = {**os.environ, "PYTHONPATH": str(SCENARIOS_DIR.parents[1])}
    p = subprocess.run(
        [sys.executable, "-m", "vlinbt.plan", "--scenario", str(path), "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-1500:] + p.stderr[-1500:]
    cli = json.loads(p.stdout)
    sc = load_scenario(path)
    ex = Executor(sc, RunOptions(telemetry=False))
    ex.telemetry = Telemetry(enabled=False)
    res = ex._plan(restrict_reach(sc.initial_scene(), sc))
    assert res.ok and res.problem == cli["problem"]
    assert "(can-reach left desk)" in res.problem and "(can-reach left mouse_pad)" in res.problem


def test_a_desk_object_out_of_top_down_reach_is_refused_at_load(tmp_path):
    def far(raw):
        raw["scene"]["objects"]["mouse_pad"]["xy"] = [0.70, 0.60]  # 0.71 m from the left base

    with pytest.raises(ConfigError, match=rf"mouse_pad\.xy: .* unreachable .* {MAX_TOP_DOWN_REACH_M} m"):
        load_scenario(_find_mouse(tmp_path, far))

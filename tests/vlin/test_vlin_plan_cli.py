"""``python -m vlinbt.plan``: JSON contract, exit codes, one-line errors; the bench module's shape."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "vlinbt" / "domains" / "office.pddl"
BAD = ROOT / "tests" / "data" / "bad_problems"


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "vlinbt.plan", *args],
        cwd=ROOT,
        env=full_env,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_problem_file_plans_with_json_and_exit_0():
    p = _cli("--domain", str(DOMAIN), "--problem", str(BAD / "timeout_planner_limit.pddl"), "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert {"ok", "category", "message", "plan", "rounds"} <= set(out)
    assert out["ok"] is True and out["category"] is None
    assert out["plan"][-1][0] == "place" and out["plan"][-1][1][1:] == ["mouse", "mouse_pad"]
    assert len(out["rounds"]) == 1 and out["rounds"][0]["latency_ms"] > 0


def test_rejected_problem_file_exits_1_with_category():
    p = _cli("--domain", str(DOMAIN), "--problem", str(BAD / "undefined_type_crate.pddl"), "--json")
    assert p.returncode == 1
    out = json.loads(p.stdout)
    assert out["ok"] is False and out["category"] == "undefined-type" and "crate" in out["message"]


def test_scenario_find_mouse_prints_problem_plan_and_rounds():
    p = _cli("--scenario", "find_mouse", "--checked-empty", "drawer_left")
    assert p.returncode == 0, p.stderr
    assert "(maybe-in mouse drawer_middle)" in p.stdout and "(maybe-in mouse drawer_left)" not in p.stdout
    assert "round 1: ok" in p.stdout and "(place " in p.stdout


def test_scenario_with_instruction_override_json():
    p = _cli("--scenario", "dynamic_pick_place", "--instruction", "drop the tv remote into the bin", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert "(in remote box)" in out["problem"] and out["plan"][-1] == [
        "put-in",
        [out["plan"][-1][1][0], "remote", "box"],
    ]


@pytest.mark.parametrize(
    "args",
    [
        ("--scenario", "find_mouse", "--instruction", "put the keyboard in the box"),
        ("--scenario", "no_such_scenario"),
        ("--domain", str(DOMAIN), "--problem", "/nonexistent/problem.pddl"),
        ("--problem", str(BAD / "arity_on_one_argument.pddl")),
    ],
)
def test_usage_errors_exit_2_in_one_line_without_traceback(args):
    p = _cli(*args)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("vlinbt.plan:")]
    assert len(lines) == 1


def test_openai_without_endpoint_is_a_usage_error_and_hides_the_key():
    env = {"VLINBT_LLM_API_KEY": "sk-cli-secret-77", "VLINBT_LLM_BASE_URL": "", "VLINBT_LLM_MODEL": ""}
    p = _cli("--scenario", "find_mouse", "--llm", "openai", env=env)
    assert p.returncode == 2 and "VLINBT_LLM_BASE_URL" in p.stderr
    assert "sk-cli-secret-77" not in p.stderr + p.stdout


def test_bench_run_reports_medians_per_scenario():
    from vlinbt.bench import planning_latency as bench

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    out = bench.run(parser.parse_args(["--repeats", "1"]))
    for name in ("find_mouse", "dynamic_pick_place"):
        entry = out["scenarios"][name]
        assert entry["ok"] is True
        assert entry["median_total_ms"] >= entry["median_planner_ms"] > 0

"""Runs map to records the same way on Ray as on the local pool; a run whose worker dies is tried once
more and then recorded, never dropped."""

from __future__ import annotations

import json

import pytest
from cluster_probes import die_once, lost, square_or_die

from vlinbt.bench.__main__ import main as bench_main
from vlinbt.cluster.runs import map_runs
from vlinbt.cluster.session import LOCAL

TASKS = [0, 1, -1, 2, -2, 3]


def _by_task(records):
    return {r["task"]: r for r in records}


@pytest.mark.parametrize("backend", ["processes", "ray"])
def test_a_run_that_kills_its_worker_or_raises_is_recorded_lost_and_the_others_finish(backend, request):
    ray = None
    if backend == "ray":
        request.getfixturevalue("ray_session")
        ray = LOCAL
    out = _by_task(map_runs(square_or_die, TASKS, workers=2, ray=ray, lost=lost))
    assert sorted(out) == sorted(TASKS)  # every task answered once, none dropped
    assert all(out[t]["square"] == t * t and out[t]["error"] is None for t in (0, 1, 2, 3))
    dead, raised = out[-1]["error"], out[-2]["error"]
    assert dead.startswith("run lost after 2 tries:")
    assert ("WorkerCrashedError" if ray else "BrokenProcessPool") in dead
    assert raised.startswith("run lost after 2 tries:") and "this run raises" in raised


@pytest.mark.parametrize("backend", ["processes", "ray"])
def test_a_run_whose_worker_dies_once_succeeds_on_its_second_try(backend, request, tmp_path):
    ray = None
    if backend == "ray":
        request.getfixturevalue("ray_session")
        ray = LOCAL
    marker = str(tmp_path / "died")
    [rec] = map_runs(die_once, [marker], workers=2, ray=ray, lost=lost)
    assert rec == {"task": marker, "square": None, "error": None}


@pytest.mark.slow
def test_tables_give_the_same_records_on_ray_as_on_the_local_pool(ray_session, tmp_path):
    common = ["tables", "--runs", "2", "--scenarios", "dynamic_pick_place", "--methods", "vlinbt", "rl_only",
              "--llm-latency-s", "1.0", "--max-sim-s", "3", "--no-progress"]  # fmt: skip
    tables = {}
    for name, extra in (("local", ["--workers", "2"]), ("ray", ["--ray"])):
        path = tmp_path / f"{name}.json"
        assert (
            bench_main([*common, *extra, "--json", str(path), "--records", str(tmp_path / f"{name}.jsonl")])
            == 0
        )
        tables[name] = json.loads(path.read_text())["dynamic_pick_place"]
    wall_clock = {"wall_time_s", "planning_ms", "wall_time_mean_s", "wall_time_std_s"}
    for method in ("vlinbt", "rl_only"):
        local, ray = tables["local"][method], tables["ray"][method]
        assert [r["seed"] for r in local["per_run"]] == [r["seed"] for r in ray["per_run"]] == [0, 1]
        for a, b in zip(local["per_run"], ray["per_run"]):
            assert a["error"] is None and b["error"] is None
            assert set(a) == set(b)
            for key in set(a) - wall_clock:
                assert a[key] == b[key], (method, a["seed"], key)  # sim-time figures exactly
            assert len(a["planning_ms"]) == len(b["planning_ms"])
        for key in set(local) - wall_clock - {"per_run"}:
            assert local[key] == ray[key], (method, key)
    # records written by the local pool answer a Ray run's tasks (--reuse works across backends)
    again = tmp_path / "again.jsonl"
    reuse = [
        "--reuse",
        str(tmp_path / "local.jsonl"),
        "--records",
        str(again),
        "--json",
        str(tmp_path / "r.json"),
    ]
    assert bench_main([*common, "--ray", *reuse]) == 0
    assert not again.exists() or again.read_text() == ""
    reused = json.loads((tmp_path / "r.json").read_text())["dynamic_pick_place"]
    assert reused["vlinbt"]["per_run"] == tables["local"]["vlinbt"]["per_run"]

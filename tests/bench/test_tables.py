"""The tables bench runs real scenarios per method and reports figures that follow from the runs."""

from __future__ import annotations

import json
import statistics

import pytest

from vlinbt.bench.__main__ import main as bench_main
from vlinbt.bench.baselines import EscalateOnMove, FixedPlan
from vlinbt.bench.methods import METHODS, MethodSettings, make_options, method_llm_latency_s
from vlinbt.bench.tables import aggregate, run_one
from vlinbt.scenario import load_scenario

pytestmark = pytest.mark.slow  # runs whole scenarios per method

FIGURES = {
    "success_rate",
    "time_mean_s",
    "time_std_s",
    "llm_wait_mean_s",
    "collision_rate",
    "pos_error_mean_m",
    "pos_error_std_m",
    "replans_mean",
    "retargets_mean",
    "runs",
}


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("tables")
    rc = bench_main(
        [
            "tables",
            "--runs", "1",
            "--scenarios", "dynamic_pick_place",
            "--methods", "rl_only", "vla_only",
            "--llm-latency-s", "2.0",
            "--motion-override", "ik",  # the harness under test, not the checkpoint of the day
            "--max-sim-s", "20",  # VLA-only's replans would otherwise run on for a minute
            "--no-progress",
            "--records", str(out / "records.jsonl"),
            "--json", str(out / "tables.json"),
            "--markdown", str(out / "tables.md"),
        ]
    )  # fmt: skip
    assert rc == 0
    return out, json.loads((out / "tables.json").read_text())


def test_tables_json_has_one_entry_per_scenario_and_method_with_every_figure(bench):
    _, result = bench
    assert set(result) == {"dynamic_pick_place"}
    assert set(result["dynamic_pick_place"]) == {"rl_only", "vla_only"}
    for entry in result["dynamic_pick_place"].values():
        assert set(entry) >= FIGURES
        assert entry["runs"] == 1 and entry["seeds"] == [0]
        assert 0.0 <= entry["success_rate"] <= 1.0 and 0.0 <= entry["collision_rate"] <= 1.0
        assert entry["errors"] == 0, entry["per_run"][0].get("traceback")


def test_tables_figures_follow_from_the_run_records(bench):
    _, result = bench
    for entry in result["dynamic_pick_place"].values():
        (r,) = entry["per_run"]
        assert entry["success_rate"] == float(r["success"])
        assert entry["collision_rate"] == float(r["collisions"] >= 1)
        assert entry["replans_mean"] == r["replans"] and entry["retargets_mean"] == r["retargets"]
        if r["success"]:
            assert entry["time_mean_s"] == pytest.approx(r["sim_time_s"])
            assert entry["pos_error_mean_m"] == pytest.approx(r["final_pos_error_m"])
        else:
            assert entry["time_mean_s"] is None and entry["pos_error_mean_m"] is None


def test_rl_only_record_matches_a_direct_run_of_the_same_seed(bench):
    from vlinbt.executor import Executor
    from vlinbt.scenario import load_scenario

    _, result = bench
    (r,) = result["dynamic_pick_place"]["rl_only"]["per_run"]
    sc = load_scenario("dynamic_pick_place", seed=0)
    sc.limits["max_sim_time_s"] = 20.0
    assert r["max_sim_time_s"] == 20.0
    rep = Executor(
        sc, make_options("rl_only", "dynamic_pick_place", 0, MethodSettings(motion_override="ik"))
    ).run()
    assert rep.plans == [["(pick right remote desk)", "(put-in right remote box)"]]
    assert (rep.success, len(rep.replans), rep.retargets) == (r["success"], r["replans"], r["retargets"])
    assert rep.sim_time_s == pytest.approx(r["sim_time_s"])


def test_vla_only_escalates_perceived_moves_and_waits_for_the_language_model(bench):
    _, result = bench
    rl, vla = (result["dynamic_pick_place"][m]["per_run"][0] for m in ("rl_only", "vla_only"))
    assert rl["replans"] == 0 and rl["llm_latency_s"] == 0.0 and rl["motion"] == "ik"
    assert vla["motion"] == "waypoints" and vla["llm_latency_s"] == 2.0
    assert vla["replans"] >= 1 and "target-moved" in vla["replan_reasons"]
    assert vla["sim_time_s"] >= 2.0 * vla["replans"]
    # the first plan and each replan wait 2 s, each rounded up to a whole control tick; an escalation past
    # the replan limit ends the run without a call
    calls = 1 + vla["replans"] - (vla["failure"] or "").startswith("gave up after")
    assert calls * 2.0 <= vla["llm_wait_s"] <= calls * (2.0 + 1 / 30) + 1e-9
    assert rl["llm_wait_s"] == 0.0
    if vla["success"]:
        assert result["dynamic_pick_place"]["vla_only"]["llm_wait_mean_s"] == pytest.approx(vla["llm_wait_s"])


def test_the_lower_bound_note_compares_vlinbt_less_its_wait_with_rl_only_seed_by_seed():
    from vlinbt.bench.table_report import _twin_note

    def rec(method, seed, t, wait, ok=True):
        return {"method": method, "seed": seed, "success": ok, "sim_time_s": t, "llm_wait_s": wait}

    per_run = {
        "vlinbt": [rec("vlinbt", 0, 10.0, 5.0), rec("vlinbt", 1, 10.5, 5.0), rec("vlinbt", 2, 9.0, 5.0)],
        "rl_only": [
            rec("rl_only", 0, 4.9, 0.0),
            rec("rl_only", 1, 5.7, 0.0),
            rec("rl_only", 2, 1.0, 0.0, False),
        ],
    }
    note = _twin_note({"dynamic_pick_place": {m: {"per_run": r} for m, r in per_run.items()}})
    # seeds 0 and 1 (RL-Only failed seed 2): +0.10 and -0.20 s
    assert "the 2 seeds both solve" in note and "-0.05 s on average (-0.20 to +0.10 s)" in note
    # records from before the executor reported the wait: the modelled wait times the VLIN calls
    old = {"llm_latency_s": 5.3, "planning_ms": [90.0, 80.0]}
    from vlinbt.bench.table_report import llm_wait_s

    assert llm_wait_s(old) == pytest.approx(10.6)


def test_markdown_shows_our_table_beside_the_papers_cells_with_a_chart(bench):
    out, _ = bench
    text = (out / "tables.md").read_text()
    assert "Table II" in text and "| RL-Only | ik |" in text and "| VLA-Only | waypoints |" in text
    assert "12.7±1.5 s / 82.5%" in text and "2.1%" in text and "missing" in text
    png = out / "tables.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_that_raises_is_recorded_as_a_failure_with_its_error():
    rec = run_one(("no_such_scenario", "vlinbt", 0, MethodSettings()))
    assert rec["success"] is False and "no_such_scenario" in rec["error"]
    entry = aggregate([rec])
    assert entry["errors"] == 1 and entry["success_rate"] == 0.0 and entry["time_mean_s"] is None


def test_methods_configure_the_same_executor_differently():
    opts = {m: make_options(m, "find_mouse", 3) for m in METHODS}
    assert {m: o.motion for m, o in opts.items()} == {
        "vlin_rrt": "rrt",
        "rl_only": "rl",
        "vla_only": "waypoints",
        "vlinbt": "line",
    }
    sc = load_scenario("find_mouse", seed=3)
    fixed = opts["rl_only"].task_planner(sc, None)
    assert isinstance(fixed, FixedPlan) and not fixed.replans
    assert fixed.plan("", None).plan[0] == ("open-drawer", ["left", "drawer_left"])
    assert isinstance(opts["vla_only"].escalation(sc), EscalateOnMove) and opts["vlinbt"].escalation is None
    assert all(o.seed == 3 for o in opts.values())
    ik = MethodSettings(motion_override="ik")
    assert make_options("vlinbt", "find_mouse", 0, ik).motion == "ik"
    assert make_options("vlin_rrt", "find_mouse", 0, ik).motion == "rrt"
    assert make_options("rl_only", "find_mouse", 0, ik).motion == "ik"
    assert make_options("vla_only", "find_mouse", 0, ik).motion == "waypoints"
    settings = MethodSettings()
    assert (
        statistics.fmean([method_llm_latency_s(m, settings) for m in ("vlin_rrt", "vla_only", "vlinbt")]) > 0
    )
    assert method_llm_latency_s("rl_only", settings) == 0.0


def test_reuse_takes_finished_runs_from_the_records_and_runs_only_the_rest(bench, tmp_path):
    out, first = bench
    args = ["tables", "--runs", "1", "--scenarios", "dynamic_pick_place", "--llm-latency-s", "2.0",
            "--motion-override", "ik", "--max-sim-s", "20", "--no-progress"]  # fmt: skip
    again = tmp_path / "again.jsonl"
    rc = bench_main(
        [*args, "--methods", "rl_only", "vla_only", "--reuse", str(out / "records.jsonl"),
         "--records", str(again), "--json", str(tmp_path / "t.json"), "--markdown", str(tmp_path / "t.md")]
    )  # fmt: skip
    assert rc == 0
    assert not again.exists() or again.read_text() == ""  # nothing was run again
    second = json.loads((tmp_path / "t.json").read_text())
    for m in ("rl_only", "vla_only"):
        assert second["dynamic_pick_place"][m]["per_run"] == first["dynamic_pick_place"][m]["per_run"]
    assert "were reused from earlier runs" in (tmp_path / "t.md").read_text()
    # a run under other settings (here a lower sim-time limit) does not answer the task: it is made again
    rc = bench_main(
        [*args[:-2], "19", "--no-progress", "--methods", "rl_only", "--reuse", str(out / "records.jsonl"),
         "--records", str(again), "--json", str(tmp_path / "t2.json")]
    )  # fmt: skip
    assert rc == 0
    rerun = [json.loads(x) for x in again.read_text().splitlines()]
    assert [(r["method"], r["max_sim_time_s"]) for r in rerun] == [("rl_only", 19.0)]
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not json\n")
    assert bench_main([*args, "--methods", "rl_only", "--reuse", str(bad)]) == 2


def test_runs_with_two_arms_pressed_together_are_counted_among_the_collisions():
    from vlinbt.bench.table_report import _collisions

    def rec(seed, collisions, presses):
        return {
            "seed": seed,
            "success": True,
            "sim_time_s": 10.0,
            "wall_time_s": 5.0,
            "collisions": collisions,
            "arm_presses": presses,
            "final_pos_error_m": 0.001,
            "replans": 0,
            "retargets": 0,
            "error": None,
        }

    entry = aggregate([rec(0, 0, 0), rec(1, 1, 1), rec(2, 2, 0), rec(3, 3, 2)])
    assert entry["collision_rate"] == 0.75 and entry["arm_press_rate"] == 0.5
    assert _collisions(entry) == "75% (50% arms pressed)"
    assert _collisions(aggregate([rec(0, 1, 0)])) == "100%"

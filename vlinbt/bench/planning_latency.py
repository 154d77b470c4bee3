"""Planning latency: rule-based interpret + checks + Fast Downward + plan replay, per scenario.

``python -m vlinbt.bench plan --json PATH [--repeats N] [--busy-neighbour] [--translators warm process]
[--compare-tools]``. Targets: median end to end (interpret + check + plan) <= 150 ms on a quiet machine and
<= 250 ms with a busy neighbour (``--busy-neighbour``: another process spinning on the other core,
``vlinbt.bench.neighbour``). ``--translators`` times Fast Downward's translator ways side by side, their
calls interleaved so that both see the same machine: ``warm`` (the warm server, the default) and
``process`` (a Python process per call, as before); the first is the scenario's entry, the others under
``by_translator``, each with the plans compared to the first's. ``median_total_cpu_ms`` is the CPU time
the call took in this process and in Fast Downward's (the wall time less the waits for a core). ``--compare-tools`` also times the
alternatives weighed for each stage (unified-planning / tarski / pddl parsers, unified-planning's plan
validator, the Fast Downward driver script) on the same problem.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from vlinbt.bench.neighbour import busy_neighbour
from vlinbt.vlin.checks import check_problem, simulate_plan
from vlinbt.vlin.downward import TRANSLATORS, FastDownward
from vlinbt.vlin.loop import load_domain, plan_instruction
from vlinbt.vlin.pddl_reader import read_domain, read_problem
from vlinbt.vlin.rule_based import RuleInterpreter

__all__ = ["add_arguments", "run"]

TARGET_TOTAL_MS = 150.0  # quiet machine
TARGET_TOTAL_BUSY_MS = 250.0  # with a busy neighbour
TARGET_PLANNER_MS = 150.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenarios", nargs="+", default=["find_mouse", "dynamic_pick_place"])
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per scenario (after one warm-up)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--compare-tools", action="store_true", help="also time the alternative tools")
    parser.add_argument(
        "--busy-neighbour", action="store_true", help="also time with a process spinning on the other core"
    )
    parser.add_argument(
        "--translators", nargs="+", choices=TRANSLATORS, default=["warm"], help="translator ways, interleaved"
    )


def _median(xs: list[float]) -> float:
    return round(statistics.median(xs), 2)


def _time(fn, repeats: int) -> tuple[float, object]:
    out = fn()  # warm-up (and the value)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1000)
    return _median(ts), out


def _compare(domain_text: str, problem: str, plan, repeats: int) -> dict:
    out: dict = {}
    warnings.filterwarnings("ignore", message="Name .* already defined")  # unified-planning's name clashes
    out["vlinbt_checks_ms"], _ = _time(lambda: _checks(domain_text, problem), repeats)
    out["vlinbt_replay_ms"], _ = _time(lambda: _replay(domain_text, problem, plan), repeats)
    try:
        from unified_planning.io import PDDLReader
        from unified_planning.plans import ActionInstance, SequentialPlan
        from unified_planning.shortcuts import PlanValidator, get_environment

        env = get_environment()
        env.error_used_name = False  # the office names an object like its type (box - box)
        env.credits_stream = None
        ms, up_prob = _time(
            lambda: PDDLReader(environment=env).parse_problem_string(domain_text, problem), repeats
        )
        out["unified_planning_parse_ms"] = ms
        acts = [ActionInstance(up_prob.action(n), [up_prob.object(a) for a in args]) for n, args in plan]
        up_plan = SequentialPlan(acts)
        with PlanValidator(name="sequential_plan_validator") as v:
            out["unified_planning_validate_ms"], r = _time(lambda: v.validate(up_prob, up_plan), repeats)
            out["unified_planning_validate_status"] = str(r.status)
    except Exception as exc:  # a comparison only: report, do not fail the benchmark
        out["unified_planning_error"] = f"{type(exc).__name__}: {exc}"[:200]
    try:
        from tarski.io import PDDLReader as TarskiReader

        def tarski_parse():
            r = TarskiReader(raise_on_error=True)
            r.parse_domain_string(domain_text)
            return r.parse_instance_string(problem)

        out["tarski_parse_ms"], _ = _time(tarski_parse, repeats)
    except Exception as exc:
        out["tarski_error"] = f"{type(exc).__name__}: {exc}"[:200]
    try:
        from pddl.parser.problem import ProblemParser

        out["pddl_package_parse_ms"], _ = _time(lambda: ProblemParser()(problem), repeats)
    except Exception as exc:
        out["pddl_package_error"] = f"{type(exc).__name__}: {exc}"[:200]
    driver = FastDownward(use_driver=True)
    out["fd_driver_script_ms"], _ = _time(lambda: driver.solve(domain_text, problem), max(3, repeats // 3))
    return out


def _checks(domain_text: str, problem: str):
    return check_problem(read_domain(domain_text), problem)


def _replay(domain_text: str, problem: str, plan):
    domain = read_domain(domain_text)
    return simulate_plan(domain, read_problem(problem), plan)


def _load(name: str, seed: int):
    from vlinbt.scenario import load_scenario

    s = load_scenario(name, seed=seed)
    return s.instruction, s.initial_scene(), s.domain_path


def _timed_rounds(instruction, scene, domain_path, interp, planners: dict, repeats: int) -> dict:
    """``repeats`` plans with each planner, interleaved: per planner its times (ms) and last result."""
    out = {name: {"t": [], "res": None} for name in planners}
    for _ in range(repeats):
        for name, planner in planners.items():
            t0, c0 = time.perf_counter(), time.process_time()
            res = plan_instruction(instruction, scene, domain_path, interp, planner=planner)
            total = (time.perf_counter() - t0) * 1000
            cpu = (time.process_time() - c0) * 1000 + planner.last_cpu_ms  # this process and FD's children
            out[name]["t"].append((total, dict(res.rounds[-1].timings_ms, total_cpu=cpu)))
            out[name]["res"] = res
    return out


def _entry(times: list, res, target_ms: float) -> dict:
    totals = [t for t, _ in times]

    def med(key: str) -> float:
        return _median([timings.get(key, 0.0) for _, timings in times])

    return {
        "ok": bool(res and res.ok),
        "rounds": len(res.rounds) if res else 0,
        "plan_length": len(res.plan) if res else 0,
        "median_total_ms": _median(totals),
        "max_total_ms": round(max(totals), 2),
        "median_planner_ms": med("planner"),
        "median_translate_ms": med("translate"),
        "median_search_ms": med("search"),
        "median_interpret_ms": med("interpret"),
        "median_check_ms": med("check"),
        "median_validate_ms": med("validate"),
        # CPU time of the call (this process and Fast Downward's processes): what it costs without waits
        # for a core, about its wall time on a quiet machine
        "median_total_cpu_ms": med("total_cpu"),
        "target_total_ms": target_ms,
        "meets_targets": _median(totals) <= target_ms,
    }


def run(args: argparse.Namespace) -> dict:
    interp = RuleInterpreter()
    planners = {name: FastDownward(translator=name) for name in dict.fromkeys(args.translators)}
    first = next(iter(planners))
    result: dict = {
        "scenarios": {},
        "translator": first,
        "targets": {"total_ms": TARGET_TOTAL_MS, "total_busy_ms": TARGET_TOTAL_BUSY_MS},
    }
    for name in args.scenarios:
        instruction, scene, domain_path = _load(name, args.seed)
        for planner in planners.values():  # warm-up (page cache, the warm translator's start)
            plan_instruction(instruction, scene, domain_path, interp, planner=planner)
        runs = {"quiet": _timed_rounds(instruction, scene, domain_path, interp, planners, args.repeats)}
        if args.busy_neighbour:
            with busy_neighbour() as core:
                runs["busy"] = _timed_rounds(instruction, scene, domain_path, interp, planners, args.repeats)
            result["neighbour_core"] = core
        entries = {}
        for tr in planners:
            entry = _entry(runs["quiet"][tr]["t"], runs["quiet"][tr]["res"], TARGET_TOTAL_MS)
            if "busy" in runs:
                busy = _entry(runs["busy"][tr]["t"], runs["busy"][tr]["res"], TARGET_TOTAL_BUSY_MS)
                entry["busy_neighbour"] = busy
                entry["meets_targets"] = entry["meets_targets"] and busy["meets_targets"]
            entry["same_plan_as_" + first] = all(
                r[tr]["res"].plan == r[first]["res"].plan for r in runs.values()
            )
            entries[tr] = entry
        entry = entries.pop(first)
        entry.pop("same_plan_as_" + first)
        if entries:
            entry["by_translator"] = entries
        res = runs["quiet"][first]["res"]
        if args.compare_tools and res is not None and res.ok:
            entry["compare"] = _compare(load_domain(domain_path), res.problem, res.plan, args.repeats)
        result["scenarios"][name] = entry
    return result

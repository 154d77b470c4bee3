"""Planning latency: rule-based interpret + checks + Fast Downward + plan replay, per scenario.

``python -m vlinbt.bench plan --json PATH [--repeats N] [--compare-tools]``. Targets: median end to end
<= 300 ms, Fast Downward (translator + search processes) <= 150 ms. ``--compare-tools`` also times the
alternatives weighed for each stage (unified-planning / tarski / pddl parsers, unified-planning's plan
validator, the Fast Downward driver script) on the same problem.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from vlinbt.vlin.checks import check_problem, simulate_plan
from vlinbt.vlin.downward import FastDownward
from vlinbt.vlin.loop import load_domain, plan_instruction
from vlinbt.vlin.pddl_reader import read_domain, read_problem
from vlinbt.vlin.rule_based import RuleInterpreter

__all__ = ["add_arguments", "run"]

TARGET_TOTAL_MS = 300.0
TARGET_PLANNER_MS = 150.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenarios", nargs="+", default=["find_mouse", "dynamic_pick_place"])
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per scenario (after one warm-up)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--compare-tools", action="store_true", help="also time the alternative tools")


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


def run(args: argparse.Namespace) -> dict:
    interp = RuleInterpreter()
    planner = FastDownward()
    result: dict = {
        "scenarios": {},
        "targets": {"total_ms": TARGET_TOTAL_MS, "planner_ms": TARGET_PLANNER_MS},
    }
    for name in args.scenarios:
        instruction, scene, domain_path = _load(name, args.seed)
        plan_instruction(instruction, scene, domain_path, interp, planner=planner)  # warm-up (page cache)
        totals, planner_ms, translate, search, interpret, checks, validate = [], [], [], [], [], [], []
        res = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = plan_instruction(instruction, scene, domain_path, interp, planner=planner)
            totals.append((time.perf_counter() - t0) * 1000)
            t = res.rounds[-1].timings_ms
            planner_ms.append(t.get("planner", 0.0))
            translate.append(t.get("translate", 0.0))
            search.append(t.get("search", 0.0))
            interpret.append(t.get("interpret", 0.0))
            checks.append(t.get("check", 0.0))
            validate.append(t.get("validate", 0.0))
        entry = {
            "ok": bool(res and res.ok),
            "rounds": len(res.rounds) if res else 0,
            "plan_length": len(res.plan) if res else 0,
            "median_total_ms": _median(totals),
            "max_total_ms": round(max(totals), 2),
            "median_planner_ms": _median(planner_ms),
            "median_translate_ms": _median(translate),
            "median_search_ms": _median(search),
            "median_interpret_ms": _median(interpret),
            "median_check_ms": _median(checks),
            "median_validate_ms": _median(validate),
            "meets_targets": _median(totals) <= TARGET_TOTAL_MS and _median(planner_ms) <= TARGET_PLANNER_MS,
        }
        if args.compare_tools and res is not None and res.ok:
            entry["compare"] = _compare(load_domain(domain_path), res.problem, res.plan, args.repeats)
        result["scenarios"][name] = entry
    return result

"""Interpret, check and plan from the command line.

    python -m vlinbt.plan --scenario find_mouse [--instruction TEXT] [--llm rule|openai] [--json]
    python -m vlinbt.plan --domain PATH --problem PATH [--json]

Prints the problem, the plan and every feedback round (``--json``: ``{ok, category, message, plan,
rounds, problem}``). Exit 0 when a plan was found, 1 when the problem was rejected, 2 on bad usage or
configuration (the error in one line, no traceback), 130/143 when interrupted. Everything printed is
redacted and has its control characters escaped (``vlinbt.outputs``).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from vlinbt.cli import add_llm_arguments, bounded_int, emit_json, llm_options
from vlinbt.config_files import read_text_file
from vlinbt.errors import ConfigError, VlinbtError
from vlinbt.vlin.interpreter import Round, make_interpreter
from vlinbt.vlin.loop import PlanResult, check_and_plan, load_domain, plan_instruction

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vlinbt.plan", description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", help="scenario name (vlinbt/scenarios/NAME.yaml) or path")
    src.add_argument("--problem", type=Path, help="check and plan this PDDL problem file (needs --domain)")
    p.add_argument("--domain", type=Path, help="PDDL domain (default with --scenario: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="scenario seed")
    p.add_argument("--instruction", help="override the scenario's instruction")
    add_llm_arguments(p)
    p.add_argument("--max-rounds", type=bounded_int(1, 20), default=3, help="feedback rounds at most (1-20)")
    p.add_argument(
        "--checked-empty",
        action="append",
        default=[],
        metavar="DRAWER",
        help="a drawer already searched (repeatable)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("-v", "--verbose", action="store_true", help="log each round to stderr")
    return p


def _plan_scenario(args: argparse.Namespace) -> PlanResult:
    from vlinbt.scenario import load_scenario, restrict_reach

    scen = load_scenario(args.scenario, seed=args.seed)
    scene = restrict_reach(scen.initial_scene(), scen)  # the reach model vlinbt.run plans with
    for d in args.checked_empty:
        if scene.get(d) is None or scene.get(d).kind != "drawer":
            drawers = ", ".join(o.name for o in scene.of_kind("drawer"))
            raise ConfigError(f"--checked-empty: '{d}' is not a drawer of this scene (drawers: {drawers})")
        scene.checked_empty.add(d)
        scene.notes.append(f"{d} checked, empty")
    interp = make_interpreter(args.llm, **llm_options(args))
    instruction = args.instruction if args.instruction is not None else scen.instruction
    return plan_instruction(
        instruction, scene, args.domain or scen.domain_path, interp, max_rounds=args.max_rounds
    )


def _plan_file(args: argparse.Namespace) -> PlanResult:
    if args.domain is None:
        raise ConfigError("--problem needs --domain PATH")
    domain_text = load_domain(args.domain)
    problem = read_text_file(args.problem, "vlinbt.plan", "--problem")
    res = check_and_plan(domain_text, problem)
    total = sum(v for k, v in res.timings_ms.items() if k in ("check", "planner", "validate"))
    rnd = Round(1, problem, res.ok, res.category, res.message, total, res.timings_ms)
    return PlanResult(res.ok, res.category, res.message, res.plan, [rnd], problem)


def _print_human(res: PlanResult) -> None:
    print(res.problem.rstrip())
    print()
    for r in res.rounds:
        verdict = "ok" if r.ok else f"{r.category}: {r.message}"
        print(f"round {r.index}: {verdict}  ({r.latency_ms:.0f} ms)")
    if res.ok:
        print(f"plan ({len(res.plan)} steps):")
        for name, args in res.plan:
            print(f"  ({name} {' '.join(args)})")
    else:
        print(f"rejected [{res.category}]: {res.message}")


def main(argv: list[str] | None = None) -> int:
    from vlinbt import interrupts
    from vlinbt.outputs import install_safe_streams

    install_safe_streams()  # what the model wrote is printed redacted and with control characters escaped
    interrupts.install()
    try:
        return _main(argv)
    except KeyboardInterrupt as exc:
        print("\nvlinbt.plan: interrupted", file=sys.stderr)
        return interrupts.exit_code(exc)


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    try:
        res = _plan_scenario(args) if args.scenario else _plan_file(args)
    except VlinbtError as exc:
        print(f"vlinbt.plan: {exc}", file=sys.stderr)
        return 2
    if args.json:
        emit_json(res.to_dict(), None)
    else:
        _print_human(res)
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Partial-order execution against doing the goals one after the other, on two_goals.

The same method (``vlinbt``: VLIN + RL leaves, the tables' modelled language-model wait) runs each seed
twice: with the plan compiled into per-arm chains that wait only on their dependencies
(``RunOptions(order="partial")``, the default) and with one arm's chain waiting for the whole of the
other's (``order="sequential"``). Reported per order: success rate and the mean sim time of the successful
runs, in total and after the language-model waits (``llm_wait_s``, the same in both); and the ratios
partial / sequential (target: at most 0.75), over the seeds both orders succeeded on.
"""

from __future__ import annotations

import argparse
import statistics
from typing import Any

__all__ = ["add_arguments", "run"]

TARGET_RATIO = 0.75


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=3, help="seeds 0..N-1, each run in both orders")
    parser.add_argument("--scenario", default="two_goals")
    parser.add_argument(
        "--motion-override",
        default=None,
        help="use this planner instead of the default reach planner (e.g. rl, ik)",
    )


def _one(scenario: str, seed: int, order: str, motion: str | None) -> dict[str, Any]:
    from vlinbt.bench.methods import MethodSettings, make_options
    from vlinbt.executor import Executor
    from vlinbt.scenario import load_scenario

    opt = make_options("vlinbt", scenario, seed, MethodSettings(motion_override=motion))
    opt.order = order
    rep = Executor(load_scenario(scenario, seed=seed), opt).run()
    return {
        "seed": seed,
        "order": order,
        "success": bool(rep.success),
        "sim_time_s": float(rep.sim_time_s),
        "llm_wait_s": float(rep.llm_wait_s),
        "collisions": int(rep.collisions),
        "replans": len(rep.replans),
        "failure": rep.failure,
    }


def _mean(xs: list[float]) -> float | None:
    return statistics.fmean(xs) if xs else None


def run(args: argparse.Namespace) -> dict:
    if args.runs < 1:
        from vlinbt.errors import ConfigError

        raise ConfigError(f"--runs: expected at least 1, got {args.runs}")
    records = [
        _one(args.scenario, seed, order, args.motion_override)
        for seed in range(args.runs)
        for order in ("partial", "sequential")
    ]
    both = [s for s in range(args.runs) if all(r["success"] for r in records if r["seed"] == s)]
    out: dict[str, Any] = {"scenario": args.scenario, "runs": args.runs, "seeds_both_succeeded": both}
    for order in ("partial", "sequential"):
        mine = [r for r in records if r["order"] == order]
        ok = [r for r in mine if r["seed"] in both]
        out[order] = {
            "success_rate": sum(r["success"] for r in mine) / len(mine),
            "sim_time_mean_s": _mean([r["sim_time_s"] for r in ok]),
            "sim_time_after_llm_mean_s": _mean([r["sim_time_s"] - r["llm_wait_s"] for r in ok]),
            "collisions": sum(r["collisions"] for r in mine),
        }
    p, q = out["partial"], out["sequential"]
    if both:
        out["ratio_total"] = p["sim_time_mean_s"] / q["sim_time_mean_s"]
        out["ratio_after_llm"] = p["sim_time_after_llm_mean_s"] / q["sim_time_after_llm_mean_s"]
        out["target_ratio"] = TARGET_RATIO
        out["target_met"] = out["ratio_total"] <= TARGET_RATIO
    out["records"] = records
    return out

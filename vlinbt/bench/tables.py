"""The paper's Tables I (find_mouse, multi-step) and II (dynamic_pick_place) in simulation.

``python -m vlinbt.bench tables --runs N --json PATH --markdown PATH [--methods ...] [--scenarios ...]
[--motion-override ik] [--llm-latency-s S | --llm-latency-model NAME] [--llm rule|openai]``

Every method (``vlinbt.bench.methods``) runs every scenario with the same seeds 0..N-1, spread over a
process pool (one torch thread per worker). A run that raises is recorded as a failure with its error.
Per scenario and method the JSON holds: success_rate; time_mean_s / time_std_s (sim time of the successful
runs); wall_time_mean_s / wall_time_std_s (all runs); collision_rate (runs with at least one collision) and
arm_press_rate (runs where two arms were pressed together, counted among the collisions);
pos_error_mean_m / pos_error_std_m (final item-to-place distance of the successful runs); replans_mean;
retargets_mean; runs; errors; and per_run, the records the figures are computed from. The markdown puts
the table beside the paper's simulation figures, with a PNG bar chart next to it.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import statistics
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from vlinbt.bench.methods import (
    LLM_LATENCY_MODELS,
    METHODS,
    VLIN_METHODS,
    MethodSettings,
    make_options,
    method_llm_latency_s,
)
from vlinbt.bench.table_report import PAPER, TABLE_OF, llm_wait_s, plot_bars, render_markdown, seed_text
from vlinbt.cluster.session import add_ray_argument, import_ray
from vlinbt.errors import ConfigError

__all__ = [
    "add_arguments",
    "run",
    "run_one",
    "lost_record",
    "aggregate",
    "complete_seeds",
    "render_markdown",
    "plot_bars",
    "PAPER",
    "TABLE_OF",
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=10, help="runs per method and scenario (seeds 0..N-1)")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--scenarios", nargs="+", default=list(TABLE_OF))
    parser.add_argument(
        "--markdown", type=Path, default=None, help="write the tables here (and a PNG beside)"
    )
    parser.add_argument(
        "--motion-override",
        default=None,
        help="use this planner wherever a method uses the reach planner (vlinbt, rl_only; e.g. rl or ik)",
    )
    parser.add_argument("--checkpoint", default=None, help="RL checkpoint (default: the shipped one)")
    parser.add_argument(
        "--llm-latency-model",
        default="gpt-4o",
        choices=list(LLM_LATENCY_MODELS),
        help="modelled language-model wait per VLIN call: the first plan and each replan (vlinbt/bench/methods.py)",
    )
    parser.add_argument(
        "--llm-latency-s", type=float, default=None, help="override the modelled wait (sim s per replan)"
    )
    parser.add_argument(
        "--llm-latency-for",
        nargs="+",
        default=sorted(VLIN_METHODS),
        choices=list(METHODS),
        help="methods that wait for the language model (default: every method that calls VLIN)",
    )
    parser.add_argument("--llm", default="rule", choices=["rule", "openai"], help="VLIN interpreter")
    parser.add_argument("--llm-base-url", default=None, help="OpenAI-compatible endpoint (with --llm openai)")
    parser.add_argument("--llm-model", default=None, help="model name (with --llm openai)")
    parser.add_argument("--workers", type=int, default=2, help="processes (the machine has 2 cores)")
    parser.add_argument("--max-wall-s", type=float, default=None, help="wall-time cap per run (a failure)")
    parser.add_argument(
        "--max-sim-s",
        type=float,
        default=None,
        help="lower the scenarios' sim-time limit (max_sim_time_s) for every run (a run past it fails)",
    )
    parser.add_argument(
        "--time-budget-s",
        type=float,
        default=None,
        help="stop after this much wall time; only seeds that every method finished are reported",
    )
    parser.add_argument("--records", type=Path, default=None, help="append each run's record here (JSONL)")
    parser.add_argument(
        "--reuse",
        type=Path,
        default=None,
        help="records (JSONL, from --records) of an earlier run of the same code: tasks they hold are not run "
        "again (a run whose motion, modelled LLM wait or sim-time limit differ is run again)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    add_ray_argument(parser)


def _settings(args: argparse.Namespace) -> MethodSettings:
    if args.llm_latency_s is not None:
        latency = float(args.llm_latency_s)
    elif args.llm == "openai":
        latency = 0.0  # the real endpoint's time is measured (planning_ms), not modelled
    else:
        latency = LLM_LATENCY_MODELS[args.llm_latency_model].seconds
    if latency < 0:
        raise ConfigError(f"--llm-latency-s: {latency} is negative; give sim seconds per replan (>= 0)")
    opts = {k: v for k, v in (("base_url", args.llm_base_url), ("model", args.llm_model)) if v}
    return MethodSettings(
        motion_override=args.motion_override,
        llm_latency_s=latency,
        llm_latency_for=frozenset(args.llm_latency_for),
        llm=args.llm,
        llm_options=opts,
        checkpoint=args.checkpoint,
        max_wall_s=args.max_wall_s,
    )


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)  # two workers share two cores


def run_one(task: tuple) -> dict[str, Any]:
    """One method's run of one scenario and seed, as a flat record; never raises (except interrupts).

    ``task`` is ``(scenario, method, seed, settings[, max_sim_s])``."""
    scenario, method, seed, settings = task[:4]
    max_sim_s = task[4] if len(task) > 4 else None
    rec: dict[str, Any] = {"scenario": scenario, "method": method, "seed": seed, "success": False}
    t0 = time.perf_counter()
    try:
        from vlinbt.executor import Executor
        from vlinbt.scenario import load_scenario

        opt = make_options(method, scenario, seed, settings)
        rec["motion"] = opt.motion
        rec["llm_latency_s"] = method_llm_latency_s(method, settings)
        sc = load_scenario(scenario, seed=seed)
        if max_sim_s is not None:
            sc.limits["max_sim_time_s"] = min(float(sc.limits["max_sim_time_s"]), max_sim_s)
        rec["max_sim_time_s"] = float(sc.limits["max_sim_time_s"])
        rep = Executor(sc, opt).run()
        rec.update(
            success=bool(rep.success),
            sim_time_s=float(rep.sim_time_s),
            wall_time_s=float(rep.wall_time_s),
            collisions=int(rep.collisions),
            arm_presses=int(rep.arm_presses),
            final_pos_error_m=None if rep.final_pos_error_m is None else float(rep.final_pos_error_m),
            replans=len(rep.replans),
            replan_reasons=[r["reason"] for r in rep.replans],
            retargets=int(rep.retargets),
            planning_ms=[float(x) for x in rep.planning_ms],
            llm_wait_s=float(rep.llm_wait_s),
            failure=rep.failure,
            error=None,
        )
    except Exception as exc:  # a crashing run is a failed run with its error, never the end of the bench
        rec.update(
            wall_time_s=time.perf_counter() - t0,
            error=f"{type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(limit=6),
        )
    return rec


def _mean_std(xs: list[float]) -> tuple[float | None, float | None]:
    if not xs:
        return None, None
    return statistics.fmean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


def aggregate(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Figures of one method on one scenario from its run records (the JSON's METHOD entry)."""
    records = sorted(records, key=lambda r: r["seed"])
    n = len(records)
    reported = [r for r in records if r.get("error") is None]
    ok = [r for r in reported if r["success"]]
    t_mean, t_std = _mean_std([r["sim_time_s"] for r in ok])
    wait_mean, _ = _mean_std([llm_wait_s(r) for r in ok])
    w_mean, w_std = _mean_std([r["wall_time_s"] for r in records])
    e_mean, e_std = _mean_std([r["final_pos_error_m"] for r in ok if r["final_pos_error_m"] is not None])
    m = max(len(reported), 1)
    return {
        "runs": n,
        "errors": n - len(reported),
        "success_rate": len(ok) / n if n else 0.0,
        "time_mean_s": t_mean,
        "time_std_s": t_std,
        "llm_wait_mean_s": wait_mean,  # the part of time_mean_s spent waiting for the language model
        "wall_time_mean_s": w_mean,
        "wall_time_std_s": w_std,
        "collision_rate": sum(1 for r in reported if r["collisions"] >= 1) / m,
        # of those, runs where two arms were pressed together (RunReport.arm_presses)
        "arm_press_rate": sum(1 for r in reported if r.get("arm_presses", 0) >= 1) / m,
        "pos_error_mean_m": e_mean,
        "pos_error_std_m": e_std,
        "replans_mean": sum(r["replans"] for r in reported) / m,
        "retargets_mean": sum(r["retargets"] for r in reported) / m,
        "seeds": [r["seed"] for r in records],
        "per_run": records,
    }


def lost_record(task: tuple, reason: str) -> dict[str, Any]:
    """The record of a run whose worker died twice (or that raised past ``run_one``): a failed run with
    its error, counted in ``errors`` like any crashed run."""
    scenario, method, seed = task[:3]
    return {"scenario": scenario, "method": method, "seed": seed, "success": False, "wall_time_s": 0.0,
            "error": reason}  # fmt: skip


def _run_all(
    tasks: list,
    workers: int,
    progress: bool,
    budget_s: float | None = None,
    records_path: Path | None = None,
    ray: str | None = None,
) -> tuple[list[dict[str, Any]], str | None]:
    """Run the tasks (``vlinbt.cluster.runs.map_runs``: local processes, or Ray tasks with ``ray``);
    returns the records and why the bench stopped early ("budget" or "interrupted"), None when it did not."""
    from tqdm import tqdm

    from vlinbt.cluster.runs import map_runs

    # quiet when stderr is not a terminal (tqdm's disable=None)
    bar = tqdm(
        total=len(tasks), disable=None if progress else True, file=sys.stderr, unit="run", desc="tables"
    )
    out: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    sink = records_path.open("a") if records_path is not None else None

    def keep(rec: dict[str, Any]) -> bool:
        out.append(rec)
        if sink is not None:
            sink.write(json.dumps(rec, default=str) + "\n")
            sink.flush()
        bar.set_postfix_str(f"{rec['method']} {rec['scenario']} seed {rec['seed']}")
        bar.update()
        return budget_s is not None and time.perf_counter() - t0 > budget_s

    stopped = None
    records = map_runs(run_one, tasks, workers=workers, ray=ray, initializer=_init_worker, lost=lost_record)
    try:
        for rec in records:
            if keep(rec):
                stopped = "budget"
                break  # closing the stream stops the runs still going
    except KeyboardInterrupt:
        stopped = "interrupted"
    finally:
        records.close()
        bar.close()
        if sink is not None:
            sink.close()
    return out, stopped if len(out) < len(tasks) else None


def _reusable(path: Path, tasks: list) -> list[dict[str, Any]]:
    """Records in ``path`` that answer one of ``tasks`` under the same settings (motion, modelled LLM wait,
    sim-time limit); the last record of a task wins. A missing or unreadable file is a ConfigError."""
    from vlinbt.scenario import load_scenario

    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"--reuse {path}: cannot read it ({exc.strerror or exc})") from None
    wanted = {}
    for sc, m, seed, settings, max_sim_s in tasks:
        opt = make_options(m, sc, seed, settings)
        limit = float(load_scenario(sc, seed=seed).limits["max_sim_time_s"])
        if max_sim_s is not None:
            limit = min(limit, max_sim_s)
        wanted[(sc, m, seed)] = (opt.motion, method_llm_latency_s(m, settings), limit)
    found: dict[tuple, dict[str, Any]] = {}
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = (rec["scenario"], rec["method"], rec["seed"])
        except (ValueError, KeyError, TypeError):
            raise ConfigError(f"--reuse {path}: line {n} is not a tables record") from None
        want = wanted.get(key)
        if want is None or rec.get("error") is not None:
            continue
        have = (rec.get("motion"), float(rec.get("llm_latency_s", -1)), float(rec.get("max_sim_time_s", -1)))
        if have == want:
            found[key] = rec
    return list(found.values())


def complete_seeds(records: list[dict[str, Any]], scenarios: list[str], methods: list[str]) -> list[int]:
    """Seeds for which every scenario and method has a record (so every method is judged on the same)."""
    have = {(r["scenario"], r["method"], r["seed"]) for r in records}
    seeds = sorted({r["seed"] for r in records})
    return [s for s in seeds if all((sc, m, s) in have for sc in scenarios for m in methods)]


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the bench; write --markdown (and its PNG) when asked; return the JSON dict."""
    if args.runs < 1:
        raise ConfigError(f"--runs: {args.runs}; give at least 1")
    if getattr(args, "ray", None) is not None:
        import_ray()  # without the cluster extra: one clear error with the install line, before any run
    from vlinbt.bench.methods import FIXED_PLANS
    from vlinbt.scenario import load_scenario

    for sc in args.scenarios:
        load_scenario(sc, seed=0)  # a bad name fails here, before any worker starts
        if "rl_only" in args.methods and sc not in FIXED_PLANS:
            raise ConfigError(f"--scenarios: rl_only has no fixed action sequence for {sc!r}")
    settings = _settings(args)
    # Seed by seed, so that a bench cut short by its time budget still has whole seeds for every method.
    tasks = [
        (sc, m, seed, settings, args.max_sim_s)
        for seed in range(args.runs)
        for sc in args.scenarios
        for m in args.methods
    ]
    reused = _reusable(args.reuse, tasks) if args.reuse is not None else []
    done = {(r["scenario"], r["method"], r["seed"]) for r in reused}
    tasks = [t for t in tasks if (t[0], t[1], t[2]) not in done]
    t0 = time.perf_counter()
    records, stopped = _run_all(
        tasks,
        args.workers,
        not args.no_progress,
        args.time_budget_s,
        args.records,
        getattr(args, "ray", None),
    )
    cut = stopped is not None
    elapsed = time.perf_counter() - t0
    records = reused + records
    seeds = complete_seeds(records, args.scenarios, args.methods)
    records = [r for r in records if r["seed"] in seeds]
    if cut:
        why = "time budget reached" if stopped == "budget" else "interrupted"
        print(f"tables: {why}; reporting seeds {seed_text(seeds)} of 0..{args.runs - 1}", file=sys.stderr)
    result: dict[str, Any] = {}
    for sc in args.scenarios:
        result[sc] = {}
        for m in args.methods:
            entry = aggregate([r for r in records if r["scenario"] == sc and r["method"] == m])
            entry["motion"] = make_options(m, sc, 0, settings).motion
            entry["llm_latency_s"] = method_llm_latency_s(m, settings)
            result[sc][m] = entry
    if args.markdown is not None:
        meta = {
            "command": "python -m vlinbt.bench " + " ".join(sys.argv[1:])
            if sys.argv and sys.argv[0].endswith("__main__.py")
            else None,
            "elapsed_s": elapsed,
            "reused": len([r for r in reused if r["seed"] in seeds]),
            "reused_from": str(args.reuse) if args.reuse else None,
            "reused_wall_s": sum(r.get("wall_time_s") or 0.0 for r in reused if r["seed"] in seeds),
            "workers": args.workers,
            "runs": len(seeds),
            "seeds": seeds,
            "cut": None
            if not cut
            else f"stopped by --time-budget-s {args.time_budget_s:.0f} after {len(seeds)} of {args.runs} seeds"
            if stopped == "budget"
            else f"interrupted (Ctrl-C) after {len(seeds)} of {args.runs} seeds",
            "ray": getattr(args, "ray", None),
            "settings": settings,
            "max_sim_s": args.max_sim_s,
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        }
        png = args.markdown.with_suffix(".png")
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        plot_bars(result, png)
        args.markdown.write_text(render_markdown(result, meta, png.name))
    return result

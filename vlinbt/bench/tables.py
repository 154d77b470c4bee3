"""The paper's Tables I (find_mouse, multi-step) and II (dynamic_pick_place) in simulation.

``python -m vlinbt.bench tables --runs N --json PATH --markdown PATH [--methods ...] [--scenarios ...]
[--motion-override ik] [--llm-latency-s S | --llm-latency-model NAME] [--llm rule|openai]``

Every method (``vlinbt.bench.methods``) runs every scenario with the same seeds 0..N-1, spread over a
process pool (one torch thread per worker). A run that raises is recorded as a failure with its error.
Per scenario and method the JSON holds: success_rate; time_mean_s / time_std_s (sim time of the successful
runs); wall_time_mean_s / wall_time_std_s (all runs); collision_rate (runs with at least one collision);
pos_error_mean_m / pos_error_std_m (final item-to-place distance of the successful runs); replans_mean;
retargets_mean; runs; errors; and per_run, the records the figures are computed from. The markdown puts
the table beside the paper's simulation figures, with a PNG bar chart next to it.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import multiprocessing
import re
import statistics
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from vlinbt.bench.methods import (
    LLM_LATENCY_MODELS,
    METHOD_MOTION,
    METHODS,
    VLIN_METHODS,
    MethodSettings,
    make_options,
)
from vlinbt.errors import ConfigError

__all__ = [
    "add_arguments",
    "run",
    "run_one",
    "aggregate",
    "complete_seeds",
    "render_markdown",
    "plot_bars",
    "PAPER",
    "TABLE_OF",
]

TABLE_OF = {
    "find_mouse": "Table I (multi-step: find the hidden mouse)",
    "dynamic_pick_place": "Table II (dynamic)",
}

# Transcribed from the paper's text (seed/VLIN-RL.txt, section VI, Tables I and II; "over 10 runs").
# Only VLA-Only's time/success cells survive in the text; the other methods' sim and real time/success
# cells are missing there (None). The collision and position-error row is not labelled sim or real.
PAPER: dict[str, dict[str, dict[str, str | None]]] = {
    "find_mouse": {
        "vlin_rrt": {"sim": None, "real": None, "collision": "10.8%", "pos_error": "0.04±0.01"},
        "rl_only": {"sim": None, "real": None, "collision": "7.6%", "pos_error": "0.02±0.01"},
        "vla_only": {
            "sim": "13.8±0.3 s / 85.3%",
            "real": "16.7±0.3 s / 74.8%",
            "collision": "18.3%",
            "pos_error": "0.06±0.01",
        },
        "vlinbt": {"sim": None, "real": None, "collision": "2.3%", "pos_error": "0.01±0.01"},
    },
    "dynamic_pick_place": {
        "vlin_rrt": {"sim": None, "real": None, "collision": "3.6%", "pos_error": "0.04±0.01"},
        "rl_only": {"sim": None, "real": None, "collision": "2.1%", "pos_error": "0.02±0.01"},
        "vla_only": {
            "sim": "12.7±1.5 s / 82.5%",
            "real": "14.9±1.8 s / 68.8%",
            "collision": "8.3%",
            "pos_error": "0.06±0.01",
        },
        "vlinbt": {"sim": None, "real": None, "collision": "1.1%", "pos_error": "0.01±0.01"},
    },
}
PAPER_NAMES = {
    "vlin_rrt": "VLIN-RRT",
    "rl_only": "RL-Only",
    "vla_only": "VLA-Only",
    "vlinbt": "Ours (vlinbt)",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=10, help="runs per method and scenario (seeds 0..N-1)")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--scenarios", nargs="+", default=list(TABLE_OF))
    parser.add_argument(
        "--markdown", type=Path, default=None, help="write the tables here (and a PNG beside)"
    )
    parser.add_argument(
        "--motion-override", default=None, help="use this planner wherever a method uses rl (e.g. ik)"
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
        rec["llm_latency_s"] = opt.llm_latency_s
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


def llm_wait_s(rec: dict[str, Any]) -> float:
    """Sim time a run spent waiting for the modelled language model. Records written before the executor
    reported it (``llm_wait_s``) give the modelled wait times their VLIN calls (within a control tick)."""
    if "llm_wait_s" in rec:
        return float(rec["llm_wait_s"])
    return float(rec.get("llm_latency_s") or 0.0) * len(rec.get("planning_ms") or [])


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
        "pos_error_mean_m": e_mean,
        "pos_error_std_m": e_std,
        "replans_mean": sum(r["replans"] for r in reported) / m,
        "retargets_mean": sum(r["retargets"] for r in reported) / m,
        "seeds": [r["seed"] for r in records],
        "per_run": records,
    }


def _run_all(
    tasks: list,
    workers: int,
    progress: bool,
    budget_s: float | None = None,
    records_path: Path | None = None,
) -> tuple[list[dict[str, Any]], bool]:
    """Run the tasks; returns the records and whether the time budget cut the bench short."""
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), disable=not progress, file=sys.stderr, unit="run", desc="tables")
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

    cut = False
    try:
        if workers <= 1:
            _init_worker()
            for t in tasks:
                if keep(run_one(t)):
                    cut = True
                    break
        else:
            # spawn: a fresh interpreter per worker, nothing inherited from PyBullet or torch threads here
            ctx = multiprocessing.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_worker) as pool:
                for rec in pool.imap_unordered(run_one, tasks, chunksize=1):
                    if keep(rec):
                        cut = True
                        break  # leaving the block terminates the runs still going
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return out, cut and len(out) < len(tasks)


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
        wanted[(sc, m, seed)] = (opt.motion, float(opt.llm_latency_s), limit)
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
    records, cut = _run_all(tasks, args.workers, not args.no_progress, args.time_budget_s, args.records)
    elapsed = time.perf_counter() - t0
    records = reused + records
    seeds = complete_seeds(records, args.scenarios, args.methods)
    records = [r for r in records if r["seed"] in seeds]
    if cut:
        print(
            f"tables: time budget reached; reporting seeds {_seed_text(seeds)} of 0..{args.runs - 1}",
            file=sys.stderr,
        )
    result: dict[str, Any] = {}
    for sc in args.scenarios:
        result[sc] = {}
        for m in args.methods:
            entry = aggregate([r for r in records if r["scenario"] == sc and r["method"] == m])
            entry["motion"] = make_options(m, sc, 0, settings).motion
            entry["llm_latency_s"] = make_options(m, sc, 0, settings).llm_latency_s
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
            "cut": f"stopped by --time-budget-s {args.time_budget_s:.0f} after {len(seeds)} of {args.runs} seeds"
            if cut
            else None,
            "settings": settings,
            "max_sim_s": args.max_sim_s,
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        }
        png = args.markdown.with_suffix(".png")
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        plot_bars(result, png)
        args.markdown.write_text(render_markdown(result, meta, png.name))
    return result


# ---------------------------------------------------------------------------------------------- output
def _pm(mean: float | None, std: float | None, digits: int) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "–"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}..{seeds[-1]}"
    return ", ".join(map(str, seeds)) or "none"


def render_markdown(result: dict[str, Any], meta: dict[str, Any], png_name: str | None = None) -> str:
    """Our tables beside the paper's simulation figures, as markdown."""
    s: MethodSettings = meta["settings"]
    lines = [
        "# Tables I and II in simulation",
        "",
        f"Generated {meta['date']} by `vlinbt.bench tables`: {meta['runs']} runs per method and scenario "
        f"(seeds {_seed_text(meta['seeds'])}, the same for every method), {meta['workers']} worker processes, "
        f"{meta['elapsed_s'] / 60:.1f} min wall in all" + (f"; {meta['cut']}." if meta.get("cut") else "."),
    ]
    if meta.get("reused"):
        lines[-1] += (
            f" {meta['reused']} of the runs were reused from earlier runs "
            f"(`--reuse {meta['reused_from']}`; their wall times add up to {meta['reused_wall_s'] / 60:.1f} min, "
            f"about {meta['reused_wall_s'] / 60 / max(meta['workers'], 1):.1f} min on {meta['workers']} workers)."
        )
    if meta.get("command"):
        lines += ["", "```", meta["command"], "```"]
    latency_for = ", ".join(sorted(s.llm_latency_for)) or "none"
    lines += [
        "",
        f"Interpreter: `{s.llm}`. Modelled language-model wait: {s.llm_latency_s:.1f} s of sim time per VLIN "
        f"call (the first plan and each replan), for {latency_for} (a model, not a measurement: see `vlinbt/bench/methods.py`).",
        "Each run stops at its scenario's sim-time limit"
        + (f", lowered to {meta['max_sim_s']:.0f} s here" if meta.get("max_sim_s") else "")
        + (f", or after {s.max_wall_s:.0f} s of wall time" if s.max_wall_s else "")
        + " (a failure). "
        "Time is sim time of the successful runs (mean ± sample std); wall is the run's wall time "
        "(all runs, on this machine). Collision: runs with at least one arm contact outside grasping. "
        "Position error: final distance, in the desk plane, from the item to its place (successful runs).",
    ]
    for sc, methods in result.items():
        lines += ["", f"## {TABLE_OF.get(sc, sc)}: `{sc}`", ""]
        lines += [
            "| method | motion | success | time (s) | of which LM wait (s) | wall (s) | collision | pos. error (m) | replans | "
            "retargets | errors | paper sim time / success | paper collision | paper pos. error (m) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for m, e in methods.items():
            paper = PAPER.get(sc, {}).get(m, {})
            wait = "–" if e.get("llm_wait_mean_s") is None else f"{e['llm_wait_mean_s']:.1f}"
            lines.append(
                f"| {PAPER_NAMES.get(m, m)} | {e['motion']} | {e['success_rate'] * 100:.0f}% | "
                f"{_pm(e['time_mean_s'], e['time_std_s'], 1)} | {wait} | "
                f"{_pm(e['wall_time_mean_s'], e['wall_time_std_s'], 1)} | {e['collision_rate'] * 100:.0f}% | "
                f"{_pm(e['pos_error_mean_m'], e['pos_error_std_m'], 3)} | {e['replans_mean']:.1f} | "
                f"{e['retargets_mean']:.1f} | {e['errors']} | {paper.get('sim') or 'missing'} | "
                f"{paper.get('collision') or 'missing'} | {paper.get('pos_error') or 'missing'} |"
            )
        fails: dict[str, int] = {}
        for m, e in methods.items():
            for r in e["per_run"]:
                if not r["success"]:
                    why = re.split(r"[:(]", r.get("error") or r.get("failure") or "unknown")[0].strip()
                    fails[f"{m}: {why}"] = fails.get(f"{m}: {why}", 0) + 1
        if fails:
            lines += ["", "Failures: " + "; ".join(f"{k} ×{v}" for k, v in sorted(fails.items())) + "."]
    lines += [
        "",
        "## The paper's cells",
        "",
        "Transcribed from the paper's text (section VI; its tables say \"over 10 runs\"). Only VLA-Only's "
        "time/success cells survive there (sim 13.8±0.3 s / 85.3% multi-step, 12.7±1.5 s / 82.5% dynamic; "
        "real 16.7±0.3 s / 74.8% and 14.9±1.8 s / 68.8%). The sim and real time/success cells of VLIN-RRT, "
        "RL-Only and Ours are missing in both tables. The collision and position-error row (Ours 2.3% and "
        "1.1%) is not labelled sim or real. The paper used two AUBO i5 arms and DeepSeek-R1; this bench uses "
        "two Pandas, the rule-based interpreter and a modelled LLM wait, so the figures compare in kind, not "
        "in value.",
        "",
        "Methods (`vlinbt/bench/methods.py`): "
        + "; ".join(f"{PAPER_NAMES[m]} = `{m}` (motion {METHOD_MOTION[m]})" for m in METHODS)
        + ".",
        "",
        "Regenerate with the command above (the defaults run both scenarios and all four methods).",
        "",
        "## Known limits of the baselines here",
        "",
        "- VLIN-RRT's collision world (`vlinbt/policy/collision_checks.py`) holds the arms and the desk plane only, not "
        "the cabinet: its joint-space paths into an open drawer clip the cabinet and the open-loop arm "
        "stalls there until the reach times out: a limit of this implementation, not of RRT-Connect.",
        "- VLA-Only escalates every object perception sees move, except the item in a hand or in a drawer "
        "(they move because the robot carries them or pulls the drawer); objects appearing or going out of "
        "view are not escalated. On the dynamic scenario the target moves again while the replan waits for "
        "the language model, so its runs end in repeated target-moved replans or in motion timeouts of its "
        "open-loop waypoints.",
        "- RL-Only runs the same RL leaves and guards as vlinbt on a hand-written plan (on the dynamic "
        "scenario the plan vlinbt finds: pick with the right arm, put in the box). What separates the two "
        "where both succeed is vlinbt's VLIN calls, the modelled language-model wait: RL-Only is the lower "
        "bound of any method that interprets the instruction." + _twin_note(result),
    ]
    if png_name:
        lines += ["", f"![success, collisions and time per method]({png_name})"]
    return "\n".join(lines) + "\n"


def _twin_note(result: dict[str, Any]) -> str:
    """vlinbt's time less its language-model wait against RL-Only's, seed by seed, per scenario."""
    out = []
    for sc, methods in result.items():
        if "vlinbt" not in methods or "rl_only" not in methods:
            continue
        ok = [
            {r["seed"]: r for r in methods[m]["per_run"] if r["success"] and r.get("error") is None}
            for m in ("vlinbt", "rl_only")
        ]
        seeds = sorted(set(ok[0]) & set(ok[1]))
        if not seeds:
            continue
        d = [ok[0][k]["sim_time_s"] - llm_wait_s(ok[0][k]) - ok[1][k]["sim_time_s"] for k in seeds]
        out.append(
            f"`{sc}`, the {len(seeds)} seeds both solve: vlinbt's time less its wait is RL-Only's "
            f"{statistics.fmean(d):+.2f} s on average ({min(d):+.2f} to {max(d):+.2f} s)"
        )
    return (" Measured here: " + "; ".join(out) + ".") if out else ""


def plot_bars(result: dict[str, Any], path: Path) -> None:
    """Success and collision rates, and sim time (mean ± std), per method and scenario, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    scenarios = list(result)
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(10, 3.2 * len(scenarios)), squeeze=False)
    for row, sc in enumerate(scenarios):
        methods = list(result[sc])
        x = np.arange(len(methods))
        labels = [PAPER_NAMES.get(m, m) for m in methods]
        e = [result[sc][m] for m in methods]
        ax = axes[row][0]
        ax.bar(x - 0.2, [v["success_rate"] * 100 for v in e], 0.4, label="success")
        ax.bar(x + 0.2, [v["collision_rate"] * 100 for v in e], 0.4, label="collision")
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_ylabel("% of runs")
        ax.set_title(f"{sc}: rates")
        ax.legend(fontsize=8)
        ax = axes[row][1]
        means = [v["time_mean_s"] or 0.0 for v in e]
        stds = [v["time_std_s"] or 0.0 for v in e]
        ax.bar(x, means, 0.5, yerr=stds, capsize=4, color="tab:green")
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylabel("sim time of successful runs (s)")
        ax.set_title(f"{sc}: time")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)

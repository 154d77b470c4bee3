"""Faults in the world: each fault case run end to end, with the report and the recording written.

``python -m vlinbt.bench faults [--runs N] [--faults a,b] [--motion line|rl|ik] [--workers 2] [--ray [ADDRESS]]
[--json PATH]``:
per fault case, success rate, replans, retargets and sim time, and whether every run ended well: it
succeeded, or failed with a reason within its time limit, without a traceback, with both files written.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from vlinbt.cluster.runs import map_runs
from vlinbt.cluster.session import add_ray_argument, import_ray
from vlinbt.errors import ConfigError, VlinbtError
from vlinbt.faults import FAULTS, fault_seeds
from vlinbt.motion import DEFAULT_MOTION

__all__ = ["add_arguments", "run", "run_one", "lost_row", "summarise", "format_table"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m vlinbt.bench faults``."""
    parser.add_argument("--runs", type=int, default=3, help="runs (seeds) per fault case")
    parser.add_argument("--faults", default="", help="comma list of fault cases (default: all)")
    parser.add_argument(
        "--motion",
        default=DEFAULT_MOTION,
        help=f"motion planner: {DEFAULT_MOTION} (default), rl, ik, waypoints, rrt",
    )
    parser.add_argument("--checkpoint", default=None, help="policy checkpoint for --motion rl")
    parser.add_argument("--seed-start", type=int, default=0, help="first seed tried for each case")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (one per core)")
    parser.add_argument(
        "--keep", type=Path, default=None, help="keep each run's report and recording in this folder"
    )
    add_ray_argument(parser)


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker


def run_one(job: tuple[str, int, str, str | None, str]) -> dict:
    """One faulted run in this process; never raises. Returns its row of figures."""
    name, seed, motion, checkpoint, out_dir = job
    from vlinbt.executor import Executor, RunOptions
    from vlinbt.faults import load_faulted

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)  # on a Ray cluster the worker's node may not have it yet
    rrd, report = out / f"{name}-{seed}.rrd", out / f"{name}-{seed}.json"
    row: dict = {"fault": name, "seed": seed, "error": None, "traceback": None}
    t0 = time.perf_counter()
    rep = None
    disturbances: list = []
    try:
        sc = load_faulted(name, seed)
        row["limit_s"] = float(sc.limits["max_sim_time_s"])
        disturbances = sc.world.disturbances  # the world marks these as they fire
        ex = Executor(sc, RunOptions(seed=seed, motion=motion, checkpoint=checkpoint, rrd=rrd, report=report))
        rep = ex.run()
    except VlinbtError as exc:  # a clear, user-level failure: counted as failed, not as a crash
        row["error"] = f"{type(exc).__name__}: {exc}"
        rep = getattr(locals().get("ex"), "report", None)
    except Exception as exc:  # anything else is a defect: keep the traceback for the report
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc()
        rep = getattr(locals().get("ex"), "report", None)
    row["wall_s"] = time.perf_counter() - t0
    if disturbances:
        row["disturbances_fired"] = [sum(d.fired_at is not None for d in disturbances), len(disturbances)]
    if rep is not None:
        row.update(
            success=bool(rep.success),
            sim_time_s=float(rep.sim_time_s),
            replans=len(rep.replans),
            replan_reasons=[r["reason"] for r in rep.replans],
            replan_texts=[f"{r['reason']}: {r.get('text', '')}" for r in rep.replans],
            retargets=int(rep.retargets),
            collisions=int(rep.collisions),
            failure=rep.failure,
        )
    else:
        row.update(
            success=False,
            sim_time_s=None,
            replans=0,
            replan_reasons=[],
            replan_texts=[],
            retargets=0,
            collisions=0,
        )
        row["failure"] = row["error"]
    row["report_written"] = _report_ok(report)
    row["rrd_written"] = rrd.is_file() and rrd.stat().st_size > 0
    within = row["sim_time_s"] is not None and row["sim_time_s"] <= row.get("limit_s", 0.0) + 1.0
    row["ended_well"] = bool(
        row["traceback"] is None
        and row["report_written"]
        and row["rrd_written"]
        and (row["success"] or (bool(row["failure"]) and within))
    )
    return row


def lost_row(job: tuple, reason: str) -> dict:
    """The row of a run whose worker died twice: failed, with the reason as its error and its failure."""
    name, seed = job[:2]
    return {"fault": name, "seed": seed, "error": reason, "traceback": reason, "wall_s": 0.0,
            "success": False, "sim_time_s": None, "replans": 0, "replan_reasons": [], "replan_texts": [],
            "retargets": 0, "collisions": 0, "failure": reason, "report_written": False,
            "rrd_written": False, "ended_well": False}  # fmt: skip


def _report_ok(path: Path) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "success" in data


def _progress(row: dict, total: int, done: int) -> dict:
    verdict = "ok" if row["success"] else "FAILED"
    print(
        f"[{done}/{total}] {row['fault']} seed {row['seed']}: {verdict}, {row['replans']} replans, "
        f"{row['retargets']} retargets, wall {row['wall_s']:.0f} s"
        + ("" if row["success"] else f" ({row['failure']})"),
        file=sys.stderr,
        flush=True,
    )
    return row


def summarise(rows: list[dict]) -> dict:
    """Per fault case: runs, success_rate, replans_mean, retargets_mean, time_mean_s (sim), tracebacks,
    and how many ended well; plus each failed run's reason."""
    out: dict = {}
    for name in dict.fromkeys(r["fault"] for r in rows):
        rs = [r for r in rows if r["fault"] == name]
        times = [r["sim_time_s"] for r in rs if r["sim_time_s"] is not None]
        out[name] = {
            "runs": len(rs),
            "expect": FAULTS[name].expect,
            "success_rate": float(np.mean([r["success"] for r in rs])),
            "replans_mean": float(np.mean([r["replans"] for r in rs])),
            "retargets_mean": float(np.mean([r["retargets"] for r in rs])),
            "time_mean_s": float(np.mean(times)) if times else None,
            "wall_mean_s": float(np.mean([r["wall_s"] for r in rs])),
            "tracebacks": sum(r["traceback"] is not None for r in rs),
            "ended_well": sum(r["ended_well"] for r in rs),
            "files_written": sum(r["report_written"] and r["rrd_written"] for r in rs),
            # runs in which every scripted disturbance really fired (None: the case scripts none)
            "disturbances_fired": (
                sum(r["disturbances_fired"][0] == r["disturbances_fired"][1] for r in rs)
                if all("disturbances_fired" in r for r in rs)
                else None
            ),
            "replan_reasons": sorted({x for r in rs for x in r["replan_reasons"]}),
            "failures": {str(r["seed"]): r["failure"] for r in rs if not r["success"]},
        }
    return out


def format_table(summary: dict) -> str:
    """The summary as a plain-text table (fault x runs x success x replans x retargets x time)."""
    head = f"{'fault':<26} {'runs':>4} {'success':>7} {'replans':>7} {'retargets':>9} {'sim s':>6} {'ok end':>6} {'tb':>3}"
    lines = [head, "-" * len(head)]
    for name, s in summary.items():
        t = "-" if s["time_mean_s"] is None else f"{s['time_mean_s']:.1f}"
        lines.append(
            f"{name:<26} {s['runs']:>4} {s['success_rate']:>7.2f} {s['replans_mean']:>7.2f} "
            f"{s['retargets_mean']:>9.2f} {t:>6} {s['ended_well']:>6} {s['tracebacks']:>3}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> dict:
    """Run every chosen fault case ``--runs`` times over ``--workers`` processes (or as Ray tasks)."""
    names = [n for n in args.faults.split(",") if n] or list(FAULTS)
    unknown = [n for n in names if n not in FAULTS]
    if unknown:
        raise ConfigError(f"--faults: unknown case(s) {', '.join(unknown)} (known: {', '.join(FAULTS)})")
    if args.runs < 1 or args.workers < 1:
        raise ConfigError("--runs and --workers must be at least 1")
    if getattr(args, "ray", None) is not None:
        import_ray()  # without the cluster extra: one clear error with the install line, before any run
    if args.motion == "rl":
        from vlinbt.policy.inference import ReachPolicy

        ReachPolicy.load(args.checkpoint)  # a bad checkpoint is one clear error, not one per run
    with tempfile.TemporaryDirectory(prefix="vlinbt-faults-") as tmp:
        out_dir = args.keep or Path(tmp)
        out_dir.mkdir(parents=True, exist_ok=True)
        jobs = [
            (n, s, args.motion, args.checkpoint, str(out_dir))
            for n in names
            for s in fault_seeds(n, args.runs, args.seed_start)
        ]
        t0 = time.perf_counter()
        rows = []
        results = map_runs(
            run_one, jobs, workers=args.workers, ray=args.ray, initializer=_init_worker, lost=lost_row
        )
        try:
            rows = [_progress(r, len(jobs), i) for i, r in enumerate(results, 1)]
        finally:
            results.close()
        order = {(n, s): i for i, (n, s, *_) in enumerate(jobs)}
        rows.sort(key=lambda r: order[(r["fault"], r["seed"])])
        wall = time.perf_counter() - t0
    summary = summarise(rows)
    print(format_table(summary), file=sys.stderr)  # stdout is the JSON
    return {
        "motion": args.motion,
        "runs_per_fault": args.runs,
        "workers": args.workers,
        "ray": args.ray,
        "wall_s": wall,
        "faults": summary,
        "rows": rows,
    }

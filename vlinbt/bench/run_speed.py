"""Wall time of whole scenario runs: sim time, wall time, real-time factor and camera renders.

Each ``SCENARIO:SEED`` is run end to end by the executor as ``python -m vlinbt.run`` runs it (rule
interpreter, the ``--motion`` planner: ``line`` by default), with telemetry on by default (a Rerun recording
into a temporary folder, deleted afterwards). With ``--motion rl`` the policy's modules (torch) are imported
before the first run, so no run pays that one-off start-up. ``real_time_factor`` is sim time over wall time (above 1: faster than real time); ``cpu_s`` is
the process's CPU time over the run, the figure to compare on a machine other processes load. Per camera the
JSON gives the frames the renderer drew and those handed out again because nothing in the camera's view had
moved (``vlinbt.sim.camera``), the due wrist-camera frames perception did not ask for (``skipped``, with ``--wrist-on-demand``:
``PerceptionConfig.wrist_on_demand``), and the wall
milliseconds perception spent rendering and processing frames. ``--renderers tiny,egl`` runs each run with
each renderer in turn in the same process (``by_renderer`` sums them), so the two are timed under the same
load.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from vlinbt.errors import ConfigError
from vlinbt.sim.renderer import RENDERERS

__all__ = ["add_arguments", "run", "parse_runs", "parse_renderers", "parse_size"]

DEFAULT_RUNS = "find_mouse:1,dynamic_pick_place:0"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--runs", default=DEFAULT_RUNS, help=f"comma-separated SCENARIO:SEED (default {DEFAULT_RUNS})"
    )
    parser.add_argument("--no-telemetry", action="store_true", help="record nothing")
    parser.add_argument(
        "--wrist-on-demand",
        action="store_true",
        help="wrist cameras render only what perception lacks or sees close up (PerceptionConfig.wrist_on_demand)",
    )
    parser.add_argument(
        "--no-wrist-overlap-contact",
        action="store_true",
        help="physics leaves the wrist's structural mesh overlap out (WorldConfig.wrist_overlap_contact False)",
    )
    parser.add_argument(
        "--wrist-size",
        default=None,
        help="WIDTHxHEIGHT of the wrist cameras' frames (WorldConfig.wrist_camera_size; default the scenario's)",
    )
    parser.add_argument(
        "--motion", default="line", help="motion planner of every run (default line; rl imports torch)"
    )
    parser.add_argument(
        "--renderers",
        default=None,
        help="comma-separated camera renderers (vlinbt.sim.renderer: tiny, egl, auto), each run once with each "
        "in turn, in this one process (default: the worlds' default)",
    )


def parse_renderers(text: str | None) -> list[str | None]:
    """``"tiny,egl"`` -> ["tiny", "egl"]; None -> [None] (the worlds' default)."""
    if not text:
        return [None]
    out = [t.strip() for t in text.split(",") if t.strip()]
    for r in out:
        if r not in RENDERERS:
            raise ConfigError(f"--renderers: unknown renderer {r!r} (expected {', '.join(RENDERERS)})")
    return out


def parse_size(text: str | None) -> tuple[int, int] | None:
    """``"160x120"`` -> (160, 120); None -> None."""
    if not text:
        return None
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit() or int(w) < 8 or int(h) < 8:
        raise ConfigError(f"--wrist-size: {text!r} is not WIDTHxHEIGHT (for example 160x120)")
    return int(w), int(h)


def parse_runs(text: str) -> list[tuple[str, int]]:
    """``"find_mouse:1,dynamic_pick_place:0"`` -> [("find_mouse", 1), ("dynamic_pick_place", 0)]."""
    out = []
    for item in (t.strip() for t in text.split(",")):
        name, sep, seed = item.partition(":")
        if not name or not sep or not seed.lstrip("-").isdigit():
            raise ConfigError(f"--runs: {item!r} is not SCENARIO:SEED (for example find_mouse:1)")
        out.append((name, int(seed)))
    return out


def _one(
    name: str,
    seed: int,
    rrd: Path | None,
    motion: str = "line",
    wrist_on_demand: bool = False,
    renderer: str | None = None,
    wrist_size: tuple[int, int] | None = None,
    wrist_overlap_contact: bool = True,
) -> dict[str, Any]:
    from vlinbt.executor import Executor, RunOptions
    from vlinbt.perception import Perception, PerceptionConfig
    from vlinbt.scenario import load_scenario

    seen: dict[str, Any] = {}

    def perception(cameras, sc):
        seen["cameras"] = cameras
        config = PerceptionConfig.from_scenario(sc, wrist_on_demand=wrist_on_demand)
        seen["perception"] = Perception(cameras, config)
        return seen["perception"]

    sc = load_scenario(name, seed=seed)
    sc.world.renderer = renderer
    sc.world.wrist_camera_size = wrist_size
    sc.world.wrist_overlap_contact = wrist_overlap_contact
    opt = RunOptions(seed=seed, rrd=rrd, telemetry=rrd is not None, perception=perception, motion=motion)
    t0, c0 = time.perf_counter(), time.process_time()
    rep = Executor(sc, opt).run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    cameras: dict[str, dict[str, float]] = {}
    for n, counts in seen["cameras"].render_counts().items():
        timings = [t for t in seen["perception"].timings if t.camera == n]
        cameras[n] = {
            **counts,
            "skipped": seen["perception"].skipped.get(n, 0),
            "render_ms_total": round(sum(t.render_ms for t in timings), 1),
            "process_ms_total": round(sum(t.process_ms for t in timings), 1),
        }
    return {
        "scenario": name,
        "seed": seed,
        "renderer": seen["cameras"].renderer,
        "success": bool(rep.success),
        "final_pos_error_mm": None
        if rep.final_pos_error_m is None
        else round(1e3 * rep.final_pos_error_m, 2),
        "ticks": rep.ticks,
        "sim_s": round(float(rep.sim_time_s), 2),
        "wall_s": round(wall, 2),
        "real_time_factor": round(float(rep.sim_time_s) / wall, 3) if wall > 0 else None,
        "cpu_s": round(cpu, 2),
        "recording_mb": round(rrd.stat().st_size / 2**20, 2) if rrd is not None and rrd.exists() else None,
        "cameras": cameras,
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    runs = parse_runs(args.runs)
    if args.motion == "rl":
        import vlinbt.policy.inference  # noqa: F401  (torch: a one-off start-up no run is charged for)

    renderers = parse_renderers(getattr(args, "renderers", None))
    wrist_size = parse_size(getattr(args, "wrist_size", None))
    rows = []
    with tempfile.TemporaryDirectory(prefix="vlinbt_run_speed_") as tmp:
        for name, seed in runs:
            for renderer in renderers:
                rrd = None if args.no_telemetry else Path(tmp) / f"{name}_{seed}_{renderer}.rrd"
                rows.append(
                    _one(
                        name,
                        seed,
                        rrd,
                        args.motion,
                        getattr(args, "wrist_on_demand", False),
                        renderer,
                        wrist_size,
                        not getattr(args, "no_wrist_overlap_contact", False),
                    )
                )
    by_renderer = {
        r: {
            "wall_s": round(sum(x["wall_s"] for x in rows if x["renderer"] == r), 2),
            "cpu_s": round(sum(x["cpu_s"] for x in rows if x["renderer"] == r), 2),
        }
        for r in dict.fromkeys(x["renderer"] for x in rows)
    }
    return {
        "by_renderer": by_renderer,
        "telemetry": not args.no_telemetry,
        "motion": args.motion,
        "wrist_on_demand": getattr(args, "wrist_on_demand", False),
        "wrist_overlap_contact": not getattr(args, "no_wrist_overlap_contact", False),
        "wrist_size": None if wrist_size is None else list(wrist_size),
        "runs": rows,
        "wall_s_total": round(sum(r["wall_s"] for r in rows), 2),
        "sim_s_total": round(sum(r["sim_s"] for r in rows), 2),
        "cpu_s_total": round(sum(r["cpu_s"] for r in rows), 2),
    }

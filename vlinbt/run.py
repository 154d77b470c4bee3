"""``python -m vlinbt.run --scenario find_mouse``: run a scenario end to end and report.

Exit codes: 0 the task succeeded (the scenario's goal holds on ground truth), 1 it failed, 2 bad usage or
configuration (the message names the file, key or symbol).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vlinbt.errors import VlinbtError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m vlinbt.run", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True, help="scenario name (trees/NAME.yaml) or path to a .yaml")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--instruction", help="replace the scenario's instruction")
    ap.add_argument("--llm", default="rule", help="interpreter: rule (default, offline) or openai")
    ap.add_argument("--llm-base-url", help="OpenAI-compatible endpoint (else VLINBT_LLM_BASE_URL)")
    ap.add_argument("--llm-model", help="model name (else VLINBT_LLM_MODEL)")
    ap.add_argument("--motion", default="rl", help="motion planner: rl (default), ik, waypoints, rrt")
    ap.add_argument("--checkpoint", help="policy checkpoint (default: the shipped one)")
    ap.add_argument("--gui", action="store_true", help="open the PyBullet GUI")
    ap.add_argument("--realtime", action="store_true", help="pace to the wall clock and report overruns")
    ap.add_argument("--rrd", type=Path, help="save the Rerun recording here")
    ap.add_argument("--spawn", action="store_true", help="stream to a live Rerun viewer")
    ap.add_argument("--no-telemetry", action="store_true", help="record nothing")
    ap.add_argument(
        "--full-rate-frames",
        action="store_true",
        help="record every camera frame (default: a frame only when the camera's view changed, or 2 s on)",
    )
    ap.add_argument("--report", type=Path, help="write the JSON report here")
    ap.add_argument(
        "--print-tree", action="store_true", help="print the compiled tree of the first plan and exit"
    )
    ap.add_argument(
        "--dot", type=Path, help="with --print-tree: also write the tree as DOT (and PNG if possible)"
    )
    return ap


def _print_tree(executor, dot: Path | None) -> None:
    import py_trees

    root = executor.compile_first_plan()
    print(py_trees.display.unicode_tree(root, show_status=False))
    if dot is not None:
        graph = py_trees.display.dot_tree(root, with_blackboard_variables=False)
        dot.parent.mkdir(parents=True, exist_ok=True)
        dot.write_text(graph.to_string())
        print(f"wrote {dot}")
        try:
            graph.write_png(str(dot.with_suffix(".png")))
            print(f"wrote {dot.with_suffix('.png')}")
        except Exception as exc:  # graphviz's dot binary is optional
            print(f"(no PNG: {exc.__class__.__name__}: graphviz 'dot' not available)")


def _writable(flag: str, path: Path | None) -> None:
    """Fail before the run, not after it, when an output file cannot be written."""
    if path is None:
        return
    import os

    from vlinbt.errors import ConfigError

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag}: cannot create the folder of {path} ({exc.strerror or exc})") from None
    if path.is_dir() or not os.access(path.parent, os.W_OK):
        raise ConfigError(f"{flag}: cannot write {path} ({'a folder' if path.is_dir() else 'no permission'})")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.full_rate_frames:
        import os

        from vlinbt.telemetry.recorder import CAMERA_FRAMES_ENV

        os.environ[CAMERA_FRAMES_ENV] = "all"  # read by the run's Telemetry
    from vlinbt.executor import Executor, RunOptions
    from vlinbt.scenario import load_scenario

    try:
        sc = load_scenario(args.scenario, seed=args.seed)
        llm_options = {k: v for k, v in (("base_url", args.llm_base_url), ("model", args.llm_model)) if v}
        rrd = args.rrd
        telemetry = not args.no_telemetry
        if telemetry and rrd is None and not args.spawn and not args.print_tree:
            from vlinbt.telemetry import default_rrd_path

            rrd = default_rrd_path(sc.name, args.seed)
        _writable("--rrd", rrd)
        _writable("--report", args.report)
        opts = RunOptions(
            seed=args.seed,
            instruction=args.instruction,
            llm=args.llm,
            llm_options=llm_options,
            motion=args.motion,
            checkpoint=args.checkpoint,
            rrd=rrd,
            spawn=args.spawn,
            telemetry=telemetry,
            gui=args.gui,
            realtime=args.realtime,
            report=args.report,
            log=lambda text: print(f"  {text}"),
        )
        ex = Executor(sc, opts)
        if args.print_tree:
            _print_tree(ex, args.dot)
            return 0
        print(f"vlinbt: {sc.name} (seed {args.seed}): {ex.instruction!r}")
        try:
            rep = ex.run()
        except KeyboardInterrupt:
            print("\ninterrupted; the report and recording were written.", file=sys.stderr)
            return 1
    except VlinbtError as exc:
        print(f"vlinbt: {exc}", file=sys.stderr)
        return 2
    verdict = "SUCCESS" if rep.success else "FAILED"
    err = "n/a" if rep.final_pos_error_m is None else f"{rep.final_pos_error_m * 100:.1f} cm"
    print(
        f"{verdict}: sim {rep.sim_time_s:.1f} s, wall {rep.wall_time_s:.1f} s, {rep.ticks} ticks, "
        f"{len(rep.replans)} replans, {rep.retargets} retargets, {rep.collisions} collisions, position error {err}"
    )
    for r in rep.replans:
        print(f"  replan at tick {r['tick']}: {r['reason']}: {r['text']}")
    if rep.failure and not rep.success:
        print(f"  why: {rep.failure}")
    if rrd is not None:
        print(f"recording: {rrd}\n  open it with: rerun {rrd}")
    if args.report:
        print(f"report: {args.report}")
    return 0 if rep.success else 1


if __name__ == "__main__":
    sys.exit(main())

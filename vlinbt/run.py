"""``python -m vlinbt.run --scenario find_mouse``: run a scenario end to end and report.

Exit codes: 0 the task succeeded (the scenario's goal holds on ground truth), 1 it failed (or its report
or recording could not be written), 2 bad usage or configuration (the message names the file, key or
symbol), 130 interrupted by Ctrl-C (SIGINT), 143 stopped by SIGTERM; an interrupted run still writes its
report (``interrupted``) and a closed, readable recording.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vlinbt.cli import add_llm_arguments, llm_options
from vlinbt.errors import ResourceError, VlinbtError
from vlinbt.outputs import printable, redact

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    # imported here, not at the top: the motion package pulls in the simulator and OpenCV, and a Ctrl-C
    # while they load must reach main()'s handler (exit 130, no traceback)
    from vlinbt.motion import DEFAULT_MOTION

    ap = argparse.ArgumentParser(prog="python -m vlinbt.run", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario", required=True, help="scenario name (vlinbt/scenarios/NAME.yaml) or path to a .yaml"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--instruction", help="replace the scenario's instruction")
    add_llm_arguments(ap)
    ap.add_argument(
        "--motion",
        default=None,
        help=f"motion planner (vlinbt.motion): {DEFAULT_MOTION} (default: the analytic prior; rl when --checkpoint "
        "is given), coordinated, rl (the prior plus the learned residual), ik, waypoints, rrt, or one a scenario "
        "plugin registers",
    )
    ap.add_argument(
        "--checkpoint",
        help="policy checkpoint of --motion rl (default: the shipped one); implies --motion rl",
    )
    ap.add_argument(
        "--renderer",
        choices=["auto", "egl", "tiny"],
        default=None,
        help="the simulated cameras' renderer: tiny (PyBullet's CPU TinyRenderer, the default), egl (its EGL "
        "plugin) or auto (egl where it works, else tiny); see vlinbt.sim.renderer",
    )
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

    from vlinbt.errors import ConfigError

    root = executor.compile_first_plan()
    print(py_trees.display.unicode_tree(root, show_status=False))
    if dot is not None:
        graph = py_trees.display.dot_tree(root, with_blackboard_variables=False)
        try:
            dot.parent.mkdir(parents=True, exist_ok=True)
            dot.write_text(graph.to_string())
        except OSError as exc:
            raise ConfigError(f"--dot: cannot write {dot} ({exc.strerror or exc})") from None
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
    if path.exists() and not path.is_file():
        raise ConfigError(f"{flag}: {path} is not a regular file")


class _Progress:
    """One line on a terminal that says where the run is (sim time, the running leaf, replans), rewritten
    in place; silent when stdout is not a terminal (a pipe, a file, CI)."""

    def __init__(self, stream) -> None:
        self.raw = getattr(stream, "raw", stream)  # under the SafeStream: \r and the erase code are ours
        self.on = bool(getattr(stream, "isatty", lambda: False)())
        self.shown = False

    def update(self, sim_s: float, leaf: str, replans: int) -> None:
        if not self.on:
            return
        text = f"  sim {sim_s:5.1f} s | {printable(redact(leaf))[:60]} | replans {replans}"
        self.raw.write("\r\x1b[K" + text)
        self.raw.flush()
        self.shown = True

    def clear(self) -> None:
        if self.shown:
            self.raw.write("\r\x1b[K")
            self.raw.flush()
            self.shown = False


class _Run:
    """One CLI run's state that the interrupt path needs: the executor, the recording path, the locks."""

    def __init__(self) -> None:
        self.ex = None
        self.rrd: Path | None = None
        self.report: Path | None = None
        self.locks: list = []

    def artefacts(self) -> str:
        """What this run really left behind, for the last line after an interrupt."""
        done = []
        ex = self.ex
        tel = getattr(ex, "telemetry", None)
        closed = tel is not None and tel.enabled and tel.closed and not ex.report.recording_error
        if closed and self.rrd is not None and self.rrd.exists():
            done.append(f"the recording {self.rrd}")
        if ex is not None and self.report is not None and ex.report_written:
            done.append(f"the report {self.report}")
        return ("wrote " + " and ".join(done)) if done else "no report or recording was written"


# the built-in planners that read no checkpoint: a --checkpoint beside one of them would be ignored
_NO_CHECKPOINT = frozenset({"line", "coordinated", "ik", "waypoints", "rrt"})


def _motion(motion: str | None, checkpoint: str | None) -> str:
    """The run's motion planner: --motion, else rl when a checkpoint is given, else the default."""
    from vlinbt.motion import DEFAULT_MOTION

    if motion is None:
        return "rl" if checkpoint else DEFAULT_MOTION
    if checkpoint and motion in _NO_CHECKPOINT:
        from vlinbt.errors import ConfigError

        raise ConfigError(
            f"--checkpoint {checkpoint}: --motion {motion} reads no checkpoint (it is for --motion rl)"
        )
    return motion


def main(argv: list[str] | None = None) -> int:
    import signal

    from vlinbt import interrupts
    from vlinbt.outputs import install_safe_streams

    # First: everything printed from here on is redacted and escaped, and SIGTERM ends a run like Ctrl-C.
    install_safe_streams()
    interrupts.install()
    run = _Run()
    try:
        return _main(argv, run)
    except KeyboardInterrupt as exc:
        code = interrupts.exit_code(exc)
        print(
            f"\nvlinbt: interrupted by {signal.Signals(code - 128).name}; {run.artefacts()}", file=sys.stderr
        )
        return code
    finally:
        for lock in run.locks:
            lock.release()


def _main(argv: list[str] | None, run: _Run) -> int:
    args = build_parser().parse_args(argv)
    if args.full_rate_frames:
        import os

        from vlinbt.telemetry.recorder import CAMERA_FRAMES_ENV

        os.environ[CAMERA_FRAMES_ENV] = "all"  # read by the run's Telemetry
    from vlinbt.executor import Executor, RunOptions
    from vlinbt.outputs import OutputLock
    from vlinbt.scenario import load_scenario

    progress = _Progress(sys.stdout)
    try:
        sc = load_scenario(args.scenario, seed=args.seed)
        if args.renderer is not None:
            sc.world.renderer = args.renderer
        rrd = args.rrd
        telemetry = not args.no_telemetry
        if telemetry and rrd is None and not args.spawn and not args.print_tree:
            from vlinbt.telemetry import default_rrd_path

            rrd = default_rrd_path(sc.name, args.seed)  # unique per run: pid and random bits
        elif rrd is not None and not args.print_tree:
            _writable("--rrd", rrd)
            run.locks.append(OutputLock("--rrd", rrd).acquire())
        if args.report is not None:
            _writable("--report", args.report)
            if args.rrd is not None and args.report.resolve() == args.rrd.resolve():
                from vlinbt.errors import ConfigError

                raise ConfigError(f"--report and --rrd name the same file {args.report}")
            run.locks.append(OutputLock("--report", args.report).acquire())
        run.rrd, run.report = (rrd if telemetry else None), args.report
        motion = _motion(args.motion, args.checkpoint)
        opts = RunOptions(
            seed=args.seed,
            instruction=args.instruction,
            llm=args.llm,
            llm_options=llm_options(args),
            motion=motion,
            checkpoint=args.checkpoint,
            rrd=rrd,
            spawn=args.spawn,
            telemetry=telemetry,
            gui=args.gui,
            realtime=args.realtime,
            report=args.report,
            log=lambda text: (progress.clear(), print(f"  {text}")),
            progress=progress.update,
        )
        ex = Executor(sc, opts)
        run.ex = ex
        if args.print_tree:
            _print_tree(ex, args.dot)
            return 0
        print(f"vlinbt: {sc.name} (seed {args.seed}): {ex.instruction!r}")
        try:
            rep = ex.run()
        finally:
            progress.clear()
    except VlinbtError as exc:
        print(f"vlinbt: {exc}", file=sys.stderr)
        ex = run.ex
        for problem in (ex.report.recording_error, ex.report_error) if ex is not None else ():
            if problem:
                print(f"vlinbt: {problem}", file=sys.stderr)
        return 1 if isinstance(exc, ResourceError) else 2
    verdict = "SUCCESS" if rep.success else "FAILED"
    err = "n/a" if rep.final_pos_error_m is None else f"{rep.final_pos_error_m * 1000:.1f} mm"
    pressed = f" ({rep.arm_presses} of two arms pressed together)" if rep.arm_presses else ""
    print(
        f"{verdict}: sim {rep.sim_time_s:.1f} s, wall {rep.wall_time_s:.1f} s, {rep.ticks} ticks, "
        f"{len(rep.replans)} replans, {rep.retargets} retargets, {rep.collisions} collisions{pressed}, "
        f"position error {err}"
    )
    for r in rep.replans:
        print(f"  replan at tick {r['tick']}: {r['reason']}: {r['text']}")
    if rep.failure and not rep.success:
        print(f"  why: {rep.failure}")
    code = 0 if rep.success else 1
    if rep.recording_error:
        print(f"vlinbt: {rep.recording_error}", file=sys.stderr)
        code = 1
    elif rrd is not None and telemetry:
        print(f"recording: {rrd}\n  open it with: rerun {rrd}")
        print(f"  or in a browser: rerun --serve-web --bind 127.0.0.1 {rrd}")
    if ex.report_error:
        print(f"vlinbt: {ex.report_error}", file=sys.stderr)
        code = 1
    elif args.report:
        print(f"report: {args.report}")
    return code


if __name__ == "__main__":
    sys.exit(main())

"""What telemetry adds to a tick: a 60-node py_trees tree ticked with telemetry off, then on.

``python -m vlinbt.telemetry.cost [--ticks N] [--json PATH]`` prints JSON. The tree is a mission of
ten reactive subtasks (guard, selector of "done?" check and a motion leaf that runs for a few ticks,
then a "settle" leaf), 61 nodes, so statuses change every few ticks as in a real run. Reported:

- ``tree_only``: post-tick handler + ``set_time`` (the logging every tick pays),
  with motion leaves of 4-6 ticks (a stress case) and of 30-32 ticks (``tree_only_30_tick_leaves``);
- ``tree_and_scalars``: plus four scalars per tick (batched);
- ``robots``: two Pandas' link transforms per tick (batched), measured on their own;
- ``camera``: one 160x120 RGB + depth frame (JPEG + depth), measured per frame, not per tick.

The headline figure is ``added_main_thread_cpu_us``: extra CPU time of the ticking thread per tick,
telemetry on minus off (descheduling by other processes does not count). Rerun's own threads'
CPU is reported beside it; wall-clock medians are reported too but are noisy on a shared machine.

Also usable from ``vlinbt.bench`` (``add_arguments`` / ``run``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from vlinbt.telemetry.recorder import Telemetry

__all__ = ["build_mission_tree", "add_arguments", "run", "main"]

Status = py_trees.common.Status


class _Countdown(py_trees.behaviour.Behaviour):
    """RUNNING for ``ticks - 1`` ticks, then ``result``; feedback says how far it is."""

    def __init__(self, name: str, ticks: int, result: Status = Status.SUCCESS) -> None:
        super().__init__(name)
        self.ticks = ticks
        self.result = result
        self.k = 0

    def initialise(self) -> None:
        self.k = 0

    def update(self) -> Status:
        self.k += 1
        self.feedback_message = f"{self.k}/{self.ticks}"
        return self.result if self.k >= self.ticks else Status.RUNNING


class _Fixed(py_trees.behaviour.Behaviour):
    """Always returns the same status (a guard condition or a "not done yet" check)."""

    def __init__(self, name: str, status: Status) -> None:
        super().__init__(name)
        self.fixed = status

    def update(self) -> Status:
        return self.fixed


def build_mission_tree(subtasks: int = 10, move_ticks: int = 4) -> py_trees.trees.BehaviourTree:
    """A mission of ``subtasks`` reactive subtasks: 6 nodes each plus the root (61 for 10).

    Each motion leaf runs ``move_ticks`` to ``move_ticks + 2`` ticks: 4 is a stress case (a status
    change almost every tick), 30 is closer to a real reach (one second at 30 Hz).
    """
    children = []
    for i in range(subtasks):
        act = py_trees.composites.Selector(
            f"do {i}",
            memory=False,
            children=[_Fixed(f"done {i}?", Status.FAILURE), _Countdown(f"move {i}", move_ticks + i % 3)],
        )
        children.append(
            py_trees.composites.Sequence(
                f"subtask {i}",
                memory=False,
                children=[_Fixed(f"guard {i}", Status.SUCCESS), act, _Countdown(f"settle {i}", 2)],
            )
        )
    root = py_trees.composites.Sequence("mission", memory=True, children=children)
    return py_trees.trees.BehaviourTree(root)


class _TimedHandler:
    """A post-tick handler with the wall time it took counted."""

    def __init__(self, handler) -> None:
        self.handler = handler
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, tree) -> None:
        t = time.perf_counter()
        self.handler(tree)
        self.seconds += time.perf_counter() - t
        self.calls += 1


def _per_tick(samples: list[float]) -> dict[str, float]:
    return {
        "mean_us": round(1e6 * statistics.fmean(samples), 2),
        "median_us": round(1e6 * statistics.median(samples), 2),
        "p90_us": round(1e6 * float(np.percentile(samples, 90)), 2),
    }


def _ticks(
    tree: py_trees.trees.BehaviourTree, tele: Telemetry, n: int, scalars: bool
) -> tuple[list[float], list[float], float]:
    """Tick ``n`` times; per-tick main-thread CPU and wall time, and the process CPU of the whole run.

    Main-thread CPU (``thread_time``) leaves out time the thread was descheduled, which on a shared
    machine is most of the noise in wall time. Process CPU minus main-thread CPU is what Rerun's
    background threads (batcher, encoder, file writer) spent.
    """
    cpu, wall = [], []
    thread_clock, wall_clock = time.thread_time, time.perf_counter
    p0 = time.process_time()
    for i in range(n):
        c0, w0 = thread_clock(), wall_clock()
        tele.set_time(i, i / 30.0)
        tree.tick()
        if scalars:
            tele.scalars(
                {"tick_ms": 0.3, "distance_to_goal/left": 0.1, "distance_to_goal/right": 0.2, "replans": 0}
            )
        cpu.append(thread_clock() - c0)
        wall.append(wall_clock() - w0)
    return cpu, wall, time.process_time() - p0


def _case(tmpdir: Path, label: str, n: int, move_ticks: int, scalars: bool, repeats: int) -> dict[str, Any]:
    """Telemetry off and on, interleaved ``repeats`` times; the figures are medians over the repeats."""
    added_cpu, added_wall, background, handler, bare_cpu, changes = [], [], [], [], [], 0.0
    off = Telemetry(enabled=False)
    for r in range(repeats):
        cpu0, wall0, _ = _ticks(build_mission_tree(move_ticks=move_ticks), off, n, scalars)
        tree = build_mission_tree(move_ticks=move_ticks)
        tele = Telemetry(rrd_path=tmpdir / f"{label}-{r}.rrd")
        tele.attach(tree)
        timed = _TimedHandler(tree.post_tick_handlers.pop())
        tree.add_post_tick_handler(timed)
        cpu1, wall1, proc1 = _ticks(tree, tele, n, scalars)
        tele.close()
        bare_cpu.append(statistics.fmean(cpu0))
        added_cpu.append(statistics.fmean(cpu1) - statistics.fmean(cpu0))
        added_wall.append(statistics.median(wall1) - statistics.median(wall0))
        background.append((proc1 - sum(cpu1)) / n)
        handler.append(timed.seconds / max(1, timed.calls))
        changes = tele.status_changes / n
    added = statistics.median(added_cpu)
    return {
        "status_changes_per_tick": round(changes, 2),
        "bare_tick_cpu_us": round(1e6 * statistics.median(bare_cpu), 2),
        "added_main_thread_cpu_us": round(1e6 * added, 2),
        "added_pct_of_0.3ms_tick": round(100 * added / 3e-4, 1),
        "handler_wall_us": round(1e6 * statistics.median(handler), 2),
        "added_median_wall_us": round(1e6 * statistics.median(added_wall), 2),
        "background_threads_cpu_us_per_tick": round(1e6 * statistics.median(background), 2),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Measure and return the cost figures (see the module docstring)."""
    n = args.ticks
    result: dict[str, Any] = {"ticks": n, "repeats": args.repeats}
    result["nodes"] = sum(1 for _ in build_mission_tree().root.iterate())
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        cases = (
            ("tree_only", 4, False),
            ("tree_and_scalars", 4, True),
            ("tree_only_30_tick_leaves", 30, False),
        )
        for label, move_ticks, scalars in cases:
            result[label] = _case(tmpdir, label, n, move_ticks, scalars, args.repeats)
        result["robots"] = _robot_cost(tmpdir, n)
        result["camera"] = _camera_cost(tmpdir)
    return result


def _import_pybullet_quietly():
    """Import pybullet with its C-level banner sent to stderr, so stdout stays pure JSON."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        import pybullet
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    return pybullet


def _robot_cost(tmpdir: Path, n: int) -> dict[str, float]:
    p = _import_pybullet_quietly()

    from vlinbt.sim.panda import HOME_Q, load_panda, reset_arm

    cid = p.connect(p.DIRECT)
    try:
        arms = {
            "left": load_panda(cid, [0, 0.4, 0], [0, 0, 0, 1]),
            "right": load_panda(cid, [0, -0.4, 0], [0, 0, 0, 1]),
        }
        tele = Telemetry(rrd_path=tmpdir / "robots.rrd")
        samples = []
        for i in range(n):
            q = HOME_Q + 0.3 * np.sin(i / 20.0)
            for body in arms.values():
                reset_arm(cid, body, q)
            tele.set_time(i, i / 30.0)
            t0 = time.thread_time()
            for arm, body in arms.items():
                tele.robot(arm, cid, body)
            samples.append(time.thread_time() - t0)
        tele.close()
        return {"two_arms_main_thread_cpu_" + k: v for k, v in _per_tick(samples[1:]).items()}  # 1st: meshes
    finally:
        p.disconnect(cid)


def _camera_cost(tmpdir: Path, frames: int = 50) -> dict[str, float]:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 2.0, (120, 160)).astype(np.float32)
    k = np.array([[140.0, 0, 80], [0, 140.0, 60], [0, 0, 1]])
    tele = Telemetry(rrd_path=tmpdir / "camera.rrd")
    samples = []
    for i in range(frames):
        tele.set_time(i, i / 10.0)
        t0 = time.thread_time()
        tele.camera("front", rgb, depth, k, [1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0])
        samples.append(time.thread_time() - t0)
    tele.close()
    return {"per_frame_main_thread_cpu_" + k2: v for k2, v in _per_tick(samples[1:]).items()}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The benchmark's options."""
    parser.add_argument("--ticks", type=int, default=3000, help="ticks per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="off/on measurement pairs (medians reported)")


def main(argv: list[str] | None = None) -> int:
    """``python -m vlinbt.telemetry.cost``: print (and optionally write) the JSON figures."""
    parser = argparse.ArgumentParser(prog="python -m vlinbt.telemetry.cost", description=__doc__)
    add_arguments(parser)
    parser.add_argument("--json", type=Path, default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    from vlinbt.cli import emit_json

    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
    emit_json(run(args), args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())

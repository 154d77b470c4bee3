"""Per-tick overhead of vlinbt against bare py_trees ticking the same compiled tree.

The find_mouse tree of the first plan is ticked in place, with physics, rendering and the policy excluded
(the motion planner returns zero actions, the world is not stepped): what remains is vlinbt's own cost —
guards reading perception, leaves reading proprioception and checking tolerances, the executor's per-tick
bookkeeping — with telemetry off and on. It is measured at two cursors: the tree's first leaf (a gripper
opening) and the first guarded Reach (driven there with real physics and an IK servo, then frozen), the
commonest tick of a run; the headline figures are the costlier cursor's. The baseline is the same tree
structure with every leaf a bare ``py_trees.behaviours.Running`` and every guard a ``PassThrough``, ticked
by ``py_trees.trees.BehaviourTree.tick`` in the same process.

With telemetry on, each timed window is one flush period of a file recording (``FILE_FLUSH_EVERY`` ticks,
or ``--ticks`` when that is longer) and ends with the batched send: every tick pays its share of the
sends as in a recorded run, the fixed cost of a send (about a millisecond, cold) spread over the ticks
between two of them. The per-tick figures of both variants are comparable; ``ticks_with_telemetry``
in the JSON says how long a window with telemetry was. The ``*_cpu`` figures are the same windows timed by
the thread's CPU clock: on a machine other processes load, they leave out the time the bench waited for a
core (not what Rerun's own threads do with a send).

vlinbt ticks its tree with ``ControlTree`` (``vlinbt.tree_builder.tree``), py_trees' ``BehaviourTree``
without the walk over every node for visitors that are not there. On the find_mouse tree that walk is most
of what the baseline costs, so the JSON also gives ``bare_root_tick_us``, py_trees' tick generator alone
(no ``BehaviourTree`` around it), and ``ratio_to_root_tick``: vlinbt's logic against the least py_trees
itself can cost.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import py_trees

__all__ = ["add_arguments", "run", "bare_copy"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ticks", type=int, default=1000, help="ticks per measurement")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved measurements of each variant")
    parser.add_argument("--scenario", default="find_mouse")


class _Still:
    """A motion planner that commands nothing: the policy's cost is excluded from this benchmark."""

    def reset(self, arm=None) -> None:
        pass

    def act(self, arms, targets):
        return [np.zeros(7) for _ in arms]


class _RobotIO:
    """The robots face with its PyBullet I/O replaced by the last reading and by dropped commands.

    What a leaf does with the arm (read joints and pose, command joint changes, sense contacts) is the
    robot driver's time, like physics; timing a tick with this face isolates vlinbt's own logic. The bench
    also times every tick with the live face, and reports both.
    """

    def __init__(self, robots) -> None:
        self.names = list(robots.names)
        self._states = {a: robots.state(a) for a in self.names}

    def state(self, arm: str):
        return self._states[arm]

    def states(self):
        return [self._states[a] for a in self.names]

    def move_by(self, arm: str, dq) -> None:
        pass

    def set_joint_targets(self, arm: str, q) -> None:
        pass

    def hold(self, arm: str) -> None:
        pass

    def set_gripper(self, arm: str, width: float) -> None:
        pass

    def finger_width(self, arm: str) -> float:
        return self._states[arm].finger_width

    def finger_force(self, arm: str) -> float:
        return 0.0

    def collisions(self) -> list:
        return []

    def contacts(self, arm: str) -> list[str]:
        return []


def bare_copy(node: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour:
    """The same structure with trivial leaves: what py_trees itself costs to tick this tree."""
    if isinstance(node, py_trees.decorators.Decorator):
        return py_trees.decorators.PassThrough(name=node.name, child=bare_copy(node.decorated))
    if isinstance(node, py_trees.composites.Parallel):
        return py_trees.composites.Parallel(
            node.name, policy=node.policy, children=[bare_copy(c) for c in node.children]
        )
    if isinstance(node, py_trees.composites.Sequence):
        return py_trees.composites.Sequence(
            node.name, memory=node.memory, children=[bare_copy(c) for c in node.children]
        )
    if isinstance(node, py_trees.composites.Selector):
        return py_trees.composites.Selector(
            node.name, memory=node.memory, children=[bare_copy(c) for c in node.children]
        )
    return py_trees.behaviours.Running(name=node.name)


def _time_ticks(tick, n: int, then=None, cpu: list[float] | None = None) -> float:
    """Microseconds per call of ``tick`` over ``n`` calls, ``then()`` (once, after them) included; the
    thread's CPU microseconds per call are appended to ``cpu`` (what a busy machine's preemption leaves
    out)."""
    c = time.thread_time()
    t = time.perf_counter()
    for _ in range(n):
        tick()
    if then is not None:
        then()
    wall = (time.perf_counter() - t) / n * 1e6
    if cpu is not None:
        cpu.append((time.thread_time() - c) / n * 1e6)
    return wall


def _guarded_reach_running(root: py_trees.behaviour.Behaviour) -> str | None:
    from vlinbt.behaviours.guards import TargetGuard

    for node in root.iterate():
        if isinstance(node, TargetGuard) and node.status == py_trees.common.Status.RUNNING:
            return node.decorated.name
    return None


def _measure(args, ex, world, perception, ctx, real, bare, clock: dict) -> dict[str, list[float]]:
    """Interleaved timings of bare py_trees and vlinbt (telemetry off, on) ticking at the tree's cursor.

    Each vlinbt tick pays what a real control tick pays apart from physics, rendering and the policy:
    proprioception is read afresh (the cached arm state is dropped, as a physics step would), the executor
    polls perception (no camera is due: sim time is frozen), and every ``frame_every``-th tick perception's
    revision moves as a processed camera frame would move it, so the guards re-read their targets at the
    camera rate they do in a run.
    """
    from vlinbt.executor.recording import RunRecording
    from vlinbt.telemetry import Telemetry
    from vlinbt.telemetry.recorder import FILE_FLUSH_EVERY

    frame_every = clock["frame_every"]
    window = max(args.ticks, FILE_FLUSH_EVERY)  # ticks with telemetry on: one flush period each
    seen: set = set()
    observers: list = []  # the executor's tick observers: none with telemetry off, the recording with it on

    def vlinbt_tick() -> None:
        t = time.perf_counter()
        clock["tick"] += 1
        tick_no = clock["tick"]
        world.invalidate_state()
        if tick_no % frame_every == 0:
            perception.revision += 1
        frames = perception.update(world.sim_time)
        for obs in observers:
            obs.on_step(tick_no, world.sim_time, frames)
        real.tick()
        ex._count_collisions(ctx, seen)
        for obs in observers:
            obs.on_tick(tick_no, t)

    def bare_root_tick() -> None:  # py_trees' tick generator alone, without BehaviourTree's visitor pass
        for _ in bare.root.tick():
            pass

    variants = ("bare", "bare_root", "off", "on", "off_live", "on_live")
    results: dict[str, list[float]] = {k: [] for k in variants + ("bare_cpu", "off_cpu", "on_cpu")}
    live, frozen = ctx.robots, _RobotIO(ctx.robots)
    with tempfile.TemporaryDirectory() as tmp:
        # the bench sends the batch at the end of each window itself: the off windows between them
        # advance the clock too, which would move the telemetry's own send into the next window
        telemetry_on = Telemetry(
            "vlinbt-bench", rrd_path=Path(tmp) / "ticks.rrd", cameras=(), flush_every=10**9
        )
        telemetry_off = Telemetry(enabled=False)
        ex.telemetry = telemetry_on
        # first contact loads the robot meshes: not a per-tick cost
        recording = RunRecording(
            telemetry_on, world, perception, ctx, perception.names, lambda: (ctx.stats.retargets, 0)
        )
        recording.on_tree(real)
        observers[:] = [recording]
        for _ in range(2 * frame_every):
            vlinbt_tick()
        real.post_tick_handlers.clear()
        for _ in range(args.repeats):
            results["bare"].append(_time_ticks(bare.tick, args.ticks, cpu=results["bare_cpu"]))
            results["bare_root"].append(_time_ticks(bare_root_tick, args.ticks))
            for io, suffix in ((frozen, ""), (live, "_live")):
                ctx.robots = io
                ex.telemetry, observers[:] = telemetry_off, []
                cpu = results["off_cpu"] if not suffix else None
                results["off" + suffix].append(_time_ticks(vlinbt_tick, args.ticks, cpu=cpu))
                ex.telemetry, observers[:] = telemetry_on, [recording]
                telemetry_on.attach(real)
                # the window's batched rows are sent inside the timed region: every tick pays its share
                # of the sends, at a file recording's flush period
                send = functools.partial(telemetry_on.flush, wait=False)
                cpu = results["on_cpu"] if not suffix else None
                results["on" + suffix].append(_time_ticks(vlinbt_tick, window, send, cpu))
                real.post_tick_handlers.clear()
        ctx.robots = live
        telemetry_on.close()
    return results


def run(args: argparse.Namespace) -> dict:
    from vlinbt.behaviours.context import RunContext
    from vlinbt.executor import Executor, RunOptions
    from vlinbt.motion import IkServo
    from vlinbt.perception import Perception, PerceptionConfig
    from vlinbt.scenario import load_scenario
    from vlinbt.sim import World
    from vlinbt.telemetry.recorder import FILE_FLUSH_EVERY
    from vlinbt.tree_builder import ControlTree

    sc = load_scenario(args.scenario, seed=0)
    control_hz = sc.rates["control_hz"]
    substeps = int(round(sc.world.physics_hz / control_hz))
    camera_hz = max(_camera_rates(sc))
    clock = {"tick": 0, "frame_every": max(1, int(round(control_hz / camera_hz)))}
    cursors = {}
    for cursor in ("first leaf", "guarded reach"):
        ex = Executor(sc, RunOptions(telemetry=False))
        plan_tree = ex.compile_first_plan()
        world = World(sc.world)
        perception = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
        while world.sim_time < 0.4:  # let perception see the scene once
            world.step(substeps)
            perception.update(world.sim_time)
        ctx = RunContext(
            robots=world.robots,
            perception=perception,
            motion=_Still(),
            clock=lambda w=world: w.sim_time,
            tick=lambda: clock["tick"],
            control_dt=1 / control_hz,
            limits=dict(sc.limits),
            park_poses={
                a: (world.robots.state(a).ee_pos, world.robots.state(a).ee_quat) for a in world.arm_names
            },
        )
        ex.report.plans.append([])
        real = ControlTree(plan_tree)  # the executor's tree class
        real.setup(context=ctx)
        leaf = None
        if cursor == "guarded reach":
            # real physics, perception and a closed-loop IK servo until a guarded Reach runs; then freeze
            ctx.motion = IkServo(world.robots)
            for _ in range(20 * control_hz):
                world.step(substeps)
                perception.update(world.sim_time)
                clock["tick"] += 1
                real.tick()
                leaf = _guarded_reach_running(plan_tree)
                if leaf is not None:
                    break
            if leaf is None:
                raise RuntimeError(f"bench ticks: no guarded Reach started in {args.scenario}'s first plan")
            ctx.motion = _Still()
        real.tick()  # the leaf has started: what is timed is its steady state
        leaf = leaf or plan_tree.tip().name
        bare = py_trees.trees.BehaviourTree(bare_copy(plan_tree))
        bare.setup()
        bare.tick()
        results = _measure(args, ex, world, perception, ctx, real, bare, clock)
        world.close()
        med = {k: statistics.median(v) for k, v in results.items()}
        bare_us = med["bare"]
        cursors[cursor] = {
            "leaf": leaf,
            "bare_py_trees_us": round(bare_us, 2),
            "vlinbt_us": round(med["off"], 2),
            "vlinbt_telemetry_us": round(med["on"], 2),
            "ratio": round(med["off"] / bare_us, 3),
            "bare_root_tick_us": round(med["bare_root"], 2),
            "ratio_to_root_tick": round(med["off"] / med["bare_root"], 3),
            "ratio_telemetry": round(med["on"] / bare_us, 3),
            "telemetry_overhead": round(med["on"] / med["off"] - 1.0, 3),
            "with_robot_io_us": round(med["off_live"], 2),
            "with_robot_io_telemetry_us": round(med["on_live"], 2),
            "ratio_with_robot_io": round(med["off_live"] / bare_us, 3),
            "telemetry_overhead_with_robot_io": round(med["on_live"] / med["off_live"] - 1.0, 3),
            # the same from the thread's CPU time (preemption by other processes left out)
            "vlinbt_cpu_us": round(med["off_cpu"], 2),
            "vlinbt_telemetry_cpu_us": round(med["on_cpu"], 2),
            "ratio_cpu": round(med["off_cpu"] / med["bare_cpu"], 3),
            "telemetry_overhead_cpu": round(med["on_cpu"] / med["off_cpu"] - 1.0, 3),
        }
    # the headline is the costlier of the two places a tick can be
    worst = max(cursors.values(), key=lambda c: c["vlinbt_telemetry_us"])
    return {
        "scenario": args.scenario,
        "tree_nodes": sum(1 for _ in plan_tree.iterate()),
        "ticks": args.ticks,
        "ticks_with_telemetry": max(args.ticks, FILE_FLUSH_EVERY),
        "repeats": args.repeats,
        **{k: v for k, v in worst.items() if k != "leaf"},
        "headline_cursor": worst["leaf"],
        "cursors": cursors,
        "camera_frame_every_ticks": clock["frame_every"],
        "targets": {"ratio_max": 1.5, "vlinbt_us_max": 500.0, "telemetry_overhead_max": 0.2},
    }


def _camera_rates(sc) -> list[float]:
    return [c.rate_hz for c in sc.world.cameras] or [10.0]

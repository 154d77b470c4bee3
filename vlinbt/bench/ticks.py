"""Per-tick overhead of vlinbt against bare py_trees ticking the same compiled tree.

The find_mouse tree of the first plan is ticked in place, with physics, rendering and the policy excluded
(the motion planner returns zero actions, the world is not stepped): what remains is vlinbt's own cost —
guards reading perception, leaves reading proprioception and checking tolerances, the executor's per-tick
bookkeeping — with telemetry off and on. It is measured at two cursors: the tree's first leaf (a gripper
opening) and the first guarded Reach (driven there with real physics and an IK servo, then frozen), the
commonest tick of a run; the headline figures are the costlier cursor's. The baseline is the same tree
structure with every leaf a bare ``py_trees.behaviours.Running`` and every guard a ``PassThrough``, ticked
by ``py_trees.trees.BehaviourTree.tick`` in the same process.

The variants are timed in short windows (``--ticks``, 300) taken in turn, ``--repeats`` (30) times, and
each figure is the median of its windows; the figures are the bench thread's CPU time (``clock`` in the
JSON), the wall-clock ones under ``wall``. On this 2-core machine, loaded by other processes, a window's
wall time and even its CPU time vary by half from one window to the next (caches shared with the other
processes), so short windows taken in turn keep both variants under the same conditions; repeated runs
of the same code still differ by several points.

With telemetry on, the batched rows are sent every ``FILE_FLUSH_EVERY`` ticks with telemetry (or
``--ticks`` when that is longer: ``ticks_with_telemetry``), as a file recording sends them; each send is
timed and its cost spread over the ticks it sent (``send_us_per_tick``), so every tick pays its share of
the sends as in a recorded run.

The robot I/O is stubbed in the headline (``_RobotIO``, with the report's read of arms pressed together,
``_NoPresses``: the same contact query); the recording's ground-truth reads (a drawer
joint read and the objects' poses at a 5 Hz sample) are live in it, being the telemetry's own cost.
``telemetry_overhead_truth_stubbed`` is the overhead with those reads served from memory (``_Truth``): one
PyBullet call, alone in a stubbed tick, is ~25 of a sample's ~45 µs, where in a run it sits among the
tick's other PyBullet calls; the ``with_robot_io`` figures time the robot I/O and those reads live.

vlinbt ticks its tree with ``ControlTree`` (``vlinbt.tree_builder.tree``), py_trees' ``BehaviourTree``
without the walk over every node for visitors that are not there. On the find_mouse tree that walk is most
of what the baseline costs, so the JSON also gives ``bare_root_tick_us``, py_trees' tick generator alone
(no ``BehaviourTree`` around it), and ``ratio_to_root_tick``: vlinbt's logic against the least py_trees
itself can cost.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import py_trees

__all__ = ["add_arguments", "run", "bare_copy"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ticks", type=int, default=300, help="ticks per measurement window")
    parser.add_argument("--repeats", type=int, default=30, help="interleaved windows of each variant")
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


class _NoPresses:
    """The report's ground-truth read of arms pressed together, stubbed beside ``_RobotIO``: in a run it is
    the same PyBullet contact query as the robots' contact sensing (``World.arm_presses``), the simulator's
    time; the live variants read it live."""

    def arm_presses(self) -> list:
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


def _time_ticks(tick, n: int, cpu: list[float] | None = None) -> float:
    """Microseconds per call of ``tick`` over ``n`` calls; the thread's CPU microseconds per call are
    appended to ``cpu`` (what a busy machine's preemption leaves out)."""
    c = time.thread_time()
    t = time.perf_counter()
    for _ in range(n):
        tick()
    wall = (time.perf_counter() - t) / n * 1e6
    if cpu is not None:
        cpu.append((time.thread_time() - c) / n * 1e6)
    return wall


class _Truth:
    """The recording's ground-truth reads (each drawer's joint, each object's pose) served from their last
    reading, as ``_RobotIO`` serves the arms': they are simulator reads, like the robot driver's, and in a
    run they sit among the tick's other PyBullet calls. Alone in a tick whose robot I/O is stubbed, the one
    call into PyBullet pays that library's cold start (measured: ~25 us of a sample's ~45 us); the live
    variants make them as a run does."""

    def __init__(self, recording) -> None:
        self._recording = recording
        self._drawers = recording._drawer_openings()
        self._poses = {n: recording._truth(n) for n in recording.object_names}
        self._live = (recording._truth, recording._drawer_openings)

    def freeze(self) -> None:
        rec = self._recording
        rec._truth = self._poses.__getitem__
        rec._drawer_openings = lambda: self._drawers

    def thaw(self) -> None:
        rec = self._recording
        rec._truth = self._live[0]
        del rec._drawer_openings  # the method again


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

    Every repeat times each variant for one window of ``args.ticks`` ticks, the variants in turn (forwards,
    then backwards in the next repeat, so that a drift of the machine's load charges every variant alike).
    With telemetry on, the batched rows are sent every ``FILE_FLUSH_EVERY`` ticks (or ``args.ticks`` when
    that is longer), as a file recording sends them; each send is timed and its cost spread over the ticks
    it sent (``send`` and ``send_cpu``: microseconds per tick).
    """
    from vlinbt.executor.collisions import count_collisions
    from vlinbt.executor.recording import RunRecording
    from vlinbt.telemetry import Telemetry
    from vlinbt.telemetry.recorder import FILE_FLUSH_EVERY

    frame_every = clock["frame_every"]
    period = max(args.ticks, FILE_FLUSH_EVERY)  # ticks with telemetry on between two sends
    seen: set = set()
    # the report's count of arms pressed together, as the executor's: live with the live robot I/O
    ground = [world.ground_truth()]
    ground_live, ground_frozen = ground[0], _NoPresses()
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
        count_collisions(ex.report, ex.telemetry, ctx.robots, ground[0], seen)
        for obs in observers:
            obs.on_tick(tick_no, t)

    def bare_root_tick() -> None:  # py_trees' tick generator alone, without BehaviourTree's visitor pass
        for _ in bare.root.tick():
            pass

    variants = ("bare", "bare_root", "off", "on", "on_truth", "off_live", "on_live")
    results: dict[str, list[float]] = {k: [] for k in variants + tuple(v + "_cpu" for v in variants)}
    sends = {"ticks": 0, "wall": 0.0, "cpu": 0.0, "due": 0}  # sends made: their ticks and seconds
    live, frozen = ctx.robots, _RobotIO(ctx.robots)
    with tempfile.TemporaryDirectory() as tmp:
        # the bench sends the batches itself (see the docstring): the off windows between on windows
        # advance the clock too, which would move the telemetry's own sends
        telemetry_on = Telemetry(
            "vlinbt-bench", rrd_path=Path(tmp) / "ticks.rrd", cameras=(), flush_every=10**9
        )
        telemetry_off = Telemetry(enabled=False)
        ex.telemetry = telemetry_on
        # first contact loads the robot meshes: not a per-tick cost
        recording = RunRecording(
            telemetry_on, world, perception, ctx, perception.names, lambda: (ctx.stats.retargets, 0)
        )
        truth = _Truth(recording)
        recording.on_tree(real)
        observers[:] = [recording]
        for _ in range(2 * frame_every):
            vlinbt_tick()
        telemetry_on.flush(wait=False)
        real.post_tick_handlers.clear()

        def timed(name: str) -> None:
            if name == "bare":
                results["bare"].append(_time_ticks(bare.tick, args.ticks, results["bare_cpu"]))
                return
            if name == "bare_root":
                results["bare_root"].append(_time_ticks(bare_root_tick, args.ticks, results["bare_root_cpu"]))
                return
            ctx.robots = live if name.endswith("_live") else frozen
            ground[0] = ground_live if name.endswith("_live") else ground_frozen
            if name.startswith("off"):
                ex.telemetry, observers[:] = telemetry_off, []
                results[name].append(_time_ticks(vlinbt_tick, args.ticks, results[name + "_cpu"]))
                return
            ex.telemetry, observers[:] = telemetry_on, [recording]
            telemetry_on.attach(real)
            if name == "on":
                truth.freeze()
            results[name].append(_time_ticks(vlinbt_tick, args.ticks, results[name + "_cpu"]))
            if name == "on":
                truth.thaw()
            real.post_tick_handlers.clear()
            sends["due"] += args.ticks
            if sends["due"] >= period:  # a file recording's send, after a flush period of ticks
                c, t = time.thread_time(), time.perf_counter()
                telemetry_on.flush(wait=False)
                sends["wall"] += time.perf_counter() - t
                sends["cpu"] += time.thread_time() - c
                sends["ticks"] += sends["due"]
                sends["due"] = 0

        for r in range(args.repeats):
            for name in variants if r % 2 == 0 else variants[::-1]:
                timed(name)
        ctx.robots = live
        if sends["ticks"] == 0:  # fewer ticks with telemetry than a flush period: one send for them all
            c, t = time.thread_time(), time.perf_counter()
            telemetry_on.flush(wait=False)
            sends.update(wall=time.perf_counter() - t, cpu=time.thread_time() - c, ticks=sends["due"])
        telemetry_on.close()
    results["send"] = [sends["wall"] / sends["ticks"] * 1e6]
    results["send_cpu"] = [sends["cpu"] / sends["ticks"] * 1e6]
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
        for clock_kind in ("", "_cpu"):  # each send's share, on the ticks with telemetry
            for k in ("on", "on_truth", "on_live"):
                med[k + clock_kind] += med["send" + clock_kind]
        cpu = {
            k: med[k + "_cpu"] for k in ("bare", "bare_root", "off", "on", "on_truth", "off_live", "on_live")
        }
        cursors[cursor] = {
            "leaf": leaf,
            # thread CPU time: what the bench's own thread spent (a busy machine's preemption left out)
            **_figures(cpu),
            "send_us_per_tick": round(med["send_cpu"], 2),
            # the same windows by the wall clock
            "wall": _figures({k: med[k] for k in cpu}),
        }
    # the headline is the costlier of the two places a tick can be
    worst = max(cursors.values(), key=lambda c: c["vlinbt_telemetry_us"])
    return {
        "scenario": args.scenario,
        "tree_nodes": sum(1 for _ in plan_tree.iterate()),
        "ticks": args.ticks,
        "ticks_with_telemetry": max(args.ticks, FILE_FLUSH_EVERY),  # between two sends
        "clock": "thread CPU time (wall-clock figures under 'wall')",
        "repeats": args.repeats,
        **{k: v for k, v in worst.items() if k != "leaf"},
        "headline_cursor": worst["leaf"],
        "cursors": cursors,
        "camera_frame_every_ticks": clock["frame_every"],
        "targets": {"ratio_max": 1.5, "vlinbt_us_max": 500.0, "telemetry_overhead_max": 0.2},
    }


def _figures(m: dict[str, float]) -> dict[str, float]:
    """The reported figures from per-tick medians (microseconds) of the variants."""
    bare = m["bare"]
    return {
        "bare_py_trees_us": round(bare, 2),
        "vlinbt_us": round(m["off"], 2),
        # with telemetry: the recording's own ground-truth reads live (its cost), the robot I/O stubbed
        "vlinbt_telemetry_us": round(m["on_truth"], 2),
        "ratio": round(m["off"] / bare, 3),
        "bare_root_tick_us": round(m["bare_root"], 2),
        "ratio_to_root_tick": round(m["off"] / m["bare_root"], 3),
        "ratio_telemetry": round(m["on_truth"] / bare, 3),
        "telemetry_overhead": round(m["on_truth"] / m["off"] - 1.0, 3),
        # the same with the recording's ground-truth reads served from memory: what the rest costs
        "telemetry_overhead_truth_stubbed": round(m["on"] / m["off"] - 1.0, 3),
        "with_robot_io_us": round(m["off_live"], 2),
        "with_robot_io_telemetry_us": round(m["on_live"], 2),
        "ratio_with_robot_io": round(m["off_live"] / bare, 3),
        "telemetry_overhead_with_robot_io": round(m["on_live"] / m["off_live"] - 1.0, 3),
    }


def _camera_rates(sc) -> list[float]:
    return [c.rate_hz for c in sc.world.cameras] or [10.0]

"""The run's recording as a tick observer (``vlinbt.ports.TickObserver``): what the executor hands the
Rerun layer (``vlinbt.telemetry``) after each step and tick.

After every control step: the sim clock and the camera frames perception processed. After every tick: the
tick's wall time. Once: the desk and the cabinets (one box each, ``world/furniture/cabinet``) as boxes.
Every ``TickTrace.sample_every`` ticks (5 Hz): arm states, each running goal leaf's goal, estimated object
poses beside ground truth, and the drawers where they are when one moved ``DRAWER_STEP_M`` since (its
joint read, then its boxes compared to a millimetre). The recording may show ground truth; the leaves
never read it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from time import perf_counter

import pybullet as p
from py_trees.common import Status

from vlinbt.behaviours.base import GoalLeaf
from vlinbt.behaviours.context import RunContext
from vlinbt.geometry import matrix_to_quat
from vlinbt.ports import PerceptionView
from vlinbt.sim.camera import CameraFrame
from vlinbt.sim.world import World
from vlinbt.telemetry import Telemetry
from vlinbt.tree_builder import ControlTree

__all__ = ["RunRecording"]

DESK_COLOR, CABINET_COLOR, DRAWER_COLOR = 0xD8D2C4FF, 0x8A8F98FF, 0x4F6D8FFF  # RGBA
DRAWER_STEP_M = 0.001  # a drawer's boxes are read again at a sample when it moved this far since
_RUNNING = Status.RUNNING  # a module constant: Status.RUNNING is an attribute lookup on the Enum class


class RunRecording:
    """Records one run. Creating it draws the robots; ``counts()`` gives (retargets, replans) so far."""

    def __init__(
        self,
        telemetry: Telemetry,
        world: World,
        perception: PerceptionView,
        ctx: RunContext,
        object_names: list[str],
        counts: Callable[[], tuple[int, int]],
    ):
        self.telemetry = telemetry
        self.world = world
        self.perception = perception
        self.ctx = ctx
        self.object_names = object_names
        self.counts = counts
        self.trace = telemetry.tick_trace(world.arm_names, world.client, world.bodies, ctx.stats.policy_ms)
        self._truth = world.ground_truth().pose_tuple
        self._tree: ControlTree | None = None
        self._reaches: list[GoalLeaf] = []  # the tree's goal leaves (they change only with the tree)
        self._running_revision: int | None = None
        self._running: list[GoalLeaf] = []
        self._goals_logged: dict[str, object] = {}  # arm -> the goal tuple last logged
        bounds = world.furniture_bounds()
        telemetry.boxes("desk", [bounds.pop("desk")], DESK_COLOR, static=True)
        carcasses = [bounds.pop(c.name) for c in world.furniture.cabinets]
        if carcasses:
            telemetry.boxes("cabinet", carcasses, CABINET_COLOR, wireframe=True, static=True)
        self._drawer_names = world.furniture.drawers
        self._drawers_logged: tuple | None = None
        # each cabinet's drawer joints, read at a sample to tell whether a drawer moved (one call a
        # cabinet) before its boxes are read and compared
        joints: dict[int, list[int]] = {}
        for d in self._drawer_names:
            joints.setdefault(world.drawer_body(d), []).append(world.drawer_links[d])
        self._drawer_joints = list(joints.items())
        self._drawer_q: list[float] = self._drawer_openings()
        self._log_drawers(bounds)
        self._arms = tuple(world.arm_names)
        # what on_tick reads, every tick: the clock on_step set (its tick and sim time) and the trace's rows
        self._clock = self.trace.clock
        self._rows = self.trace.rows  # emptied in place when the trace flushes

    def on_tree(self, tree: ControlTree) -> None:
        if self._tree is None:
            self.telemetry.attach(tree)
        else:
            self.telemetry.tree_changed(tree)
        self._tree = tree
        self._reaches = [n for n in tree.root.iterate() if isinstance(n, GoalLeaf)]
        self._running_revision = None

    def on_step(self, tick: int, sim_time: float, frames: Sequence[CameraFrame]) -> None:
        # Telemetry.set_time in line (this runs every tick): the clock's time, and set_time itself only
        # when the batches are due (it sends them)
        clock = self._clock
        clock.tick = tick
        clock.sim = sim_time
        if abs(tick - clock.flushed) >= clock.flush_every:
            self.telemetry.set_time(tick, sim_time)
        if frames:
            tel = self.telemetry
            for f in frames:
                tel.camera(f.camera, f.rgb, f.depth, f.K, f.cam_pos, matrix_to_quat(f.cam_rot))

    def on_tick(self, tick: int, tick_start: float) -> None:
        clock = self._clock
        # the step's sim time, which on_step set (no physics step comes between a tick's on_step and its
        # on_tick)
        sim_time = clock.sim if tick == clock.tick else self.world.sim_time
        if tick % self.trace.sample_every == 0:
            self._sample(self.trace, tick, sim_time)
        # last, in line (not a call: this runs every tick): the tick's row, for tick_ms
        self._rows.extend((tick, sim_time, perf_counter() - tick_start))

    def _sample(self, trace, tick: int, sim_time: float) -> None:
        """The 5 Hz sample: arm states, goals and counters to the trace, estimated object poses beside
        ground truth, each running goal leaf's goal, the drawers if moved. One method, with as few calls
        as it can: it runs cold (the ticks between pushed its code and data out of the CPU caches)."""
        # which goal leaves run changes only when the telemetry sees the tree's statuses change
        revision = self.telemetry.tree_revision
        if revision != self._running_revision:
            self._running_revision = revision
            self._running = [n for n in self._reaches if n.status is _RUNNING]
        reaches = self._running
        robots = self.ctx.robots
        retargets, replans = self.counts()
        trace.sample(
            tick,
            sim_time,
            [robots.state(a) for a in self._arms],
            [(node.arm, node.goal) for node in reaches],
            retargets,
            replans,
            True,  # robots drawn at every sample (5 Hz)
        )
        # the drawers, then the objects: the objects' ground truth, when read, follows the drawers' read
        # into PyBullet (the first call of a sample pays for bringing the library back into the caches)
        if self._drawer_joints:
            q = self._drawer_openings()
            for a, b in zip(q, self._drawer_q):
                if a - b >= DRAWER_STEP_M or b - a >= DRAWER_STEP_M:
                    self._drawer_q = q
                    self._log_drawers(self.world.furniture_bounds())
                    break
        pose = self.perception.pose  # (position, yaw), or None for an object not seen yet
        names = self.object_names
        est = {}
        for name in names:
            e = pose(name)
            if e is not None:
                est[name] = e
        trace.objects(est, self._truth, names)
        # A goal leaf replaces its goal tuple when it retargets: an unchanged one needs no new look.
        logged = self._goals_logged
        for node in reaches:
            goal = node.goal
            if goal is not None and logged.get(node.arm) is not goal:
                logged[node.arm] = goal
                self.telemetry.target(node.arm, goal[0], goal[1])

    def _drawer_openings(self) -> list[float]:
        """Every drawer's joint position now (the recording may read ground truth; the leaves never do)."""
        c = self.world.client
        return [
            s[0]
            for body, joints in self._drawer_joints
            for s in p.getJointStates(body, joints, physicsClientId=c)
        ]

    def _log_drawers(self, bounds: dict[str, tuple]) -> None:
        """The drawers as boxes, logged when one moved by a millimetre or more."""
        boxes = [bounds[d] for d in self._drawer_names]
        if not boxes:
            return
        key = tuple(round(v, 3) for b in boxes for corner in b for v in corner)
        if key != self._drawers_logged:
            self._drawers_logged = key
            self.telemetry.boxes("drawers", boxes, DRAWER_COLOR, wireframe=True)  # what lies inside shows

"""``Telemetry``: what a run logs to Rerun, attached from outside the tree.

The executor owns the clock: it calls ``set_time(tick, sim_time_s)`` before each ``tree.tick()``; the
post-tick handler added by ``attach`` logs what changed in the tree at that time. Everything else
(events, documents, scalars, robots, objects, cameras) is called by the executor when it has data.

Cost is kept to what changed, and a tick does as little as it can: one ``rr.log`` costs tens of
microseconds, a 40-node tree ticks in some tens, and every telemetry call in a tick is paid cold (the
tick before pushed telemetry's code and data out of the CPU caches), so:

- the post-tick handler (``_TickWatch``, a small object of its own) looks at the nodes the tick visited
  (``ControlTree.ticked``): when they are the ones of the last tick and ended as they did, nothing in
  the tree changed and the handler is done; otherwise (and for a plain ``BehaviourTree``) every node's
  status is compared, and a lane is logged only when its status changed, with prebuilt ``StateChange``
  objects; the graph re-logs only its colours (and labels) when anything changed, at most every
  ``graph_every`` ticks;
- feedback messages that change without a status change are looked at every ``feedback_every`` ticks,
  on the ticked nodes only between changes (a node's message changes when it ticks);
- scalars, feedback lines, robot joint values, object poses and end-effector points are queued as they
  come (a sample equal to the one before is dropped at once: an arm or an object at rest costs a
  compare) and converted and sent every ``flush_every`` ticks (``FILE_FLUSH_EVERY``, a minute, for a
  file): scalar series in Arrow record batches (C arrays until then), one ``send_columns`` per arm and
  per object entity, trajectories as strips;
- targets and camera poses are logged only when they move; a camera frame is kept (JPEG colour, depth
  as uint16 millimetres) only when it shows a change from the camera's last kept frame, or 2 s of sim
  time after it (``camera_frames="changed"``, the default), or every frame (``"all"``);
- a control loop hands its per-tick signals over through a ``TickTrace`` (``tick_trace``): one append a
  tick, a tuple a sample (5 Hz), object ground truth every 2 s and when perception sees an object move;
  the series (``tick_ms``, progress, distances, paths, robot poses) are derived with numpy when the
  batch is sent, the tick rows and the sample series in one record batch, and all record batches of a
  flush go out in one ``send_chunks``.

``Telemetry(enabled=False)`` creates no recording stream and every method returns at once.
``close()`` flushes and finishes the file; it is idempotent and also runs at interpreter exit, so a run
that raises or is interrupted still leaves a complete, readable ``.rrd``.
"""

from __future__ import annotations

import atexit
import math
import operator
import os
import resource
import warnings
import weakref
from array import array
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import py_trees
import pyarrow as pa
import rerun as rr

from vlinbt.errors import ConfigError, ResourceError
from vlinbt.geometry import floats
from vlinbt.outputs import redact, unique_suffix
from vlinbt.telemetry.arrow_rows import component_field, flat_array, row_chunks
from vlinbt.telemetry.blueprint import (
    DOCUMENTS,
    EVENTS,
    METRICS,
    TREE_FEEDBACK,
    TREE_GRAPH,
    TREE_STATUS,
    WORLD,
    default_blueprint,
)
from vlinbt.telemetry.camera import FrameChange, depth_millimetres
from vlinbt.telemetry.tick_trace import TickTrace
from vlinbt.telemetry.tree_view import STATUS_NAMES, TreeView, sanitise

if TYPE_CHECKING:
    from vlinbt.telemetry.robot_model import RobotModel

# Room a file recording keeps free on its disk: below it the recording is finished early (see _out_of_room).
# VLINBT_RECORDING_RESERVE_MB overrides it (a small disk, a test).
RECORDING_RESERVE_BYTES = 32 * 1024 * 1024


def _reserve_bytes() -> int:
    try:
        return int(float(os.environ.get("VLINBT_RECORDING_RESERVE_MB", "")) * 1e6)
    except ValueError:
        return RECORDING_RESERVE_BYTES


__all__ = [
    "Telemetry",
    "default_rrd_path",
    "RECORDING_RESERVE_BYTES",
    "STATUS_COLORS",
    "LEVELS",
    "FILE_FLUSH_EVERY",
    "CAMERA_FRAMES_ENV",
]

Status = py_trees.common.Status

# RGBA as 0xRRGGBBAA: SUCCESS green, FAILURE red, RUNNING blue, INVALID grey.
STATUS_COLORS: dict[str, int] = {
    "SUCCESS": 0x43A047FF,
    "FAILURE": 0xE53935FF,
    "RUNNING": 0x1E88E5FF,
    "INVALID": 0x9E9E9EFF,
}
LEVELS = ("CRITICAL", "ERROR", "WARN", "INFO", "DEBUG", "TRACE")
_LEVEL_ALIASES = {"WARNING": "WARN", "FATAL": "CRITICAL"}
_ARM_COLORS = (0xFB8C00FF, 0x8E24AAFF, 0x00897BFF, 0x6D4C41FF)
_ESTIMATE_COLOR = 0xFFB300FF
_TRUTH_COLOR = 0x43A047FF
_FEEDBACK_MAX = 32  # characters of a running node's feedback shown under its label
FILE_FLUSH_EVERY = 1800  # ticks between two batched sends to a file (no live viewer)
CAMERA_FRAMES_ENV = "VLINBT_CAMERA_FRAMES"  # "all" or "changed": the default of ``camera_frames``
_TRAJECTORY_MAX_POINTS = 5000
_MIN_STEP_M = 1e-3  # trajectory points closer than this to the previous one are dropped
_TRAJECTORY_ROW_TICKS = 30  # least ticks between two rows of a path (1 s at 30 Hz), and one a flush
_STATUS_WORD = STATUS_NAMES
_STATUS_OF = operator.attrgetter("status")
_GRAPH_COLORS = rr.GraphNodes.descriptor_colors()
_GRAPH_LABELS = rr.GraphNodes.descriptor_labels()
_SCALARS = rr.Scalars.descriptor_scalars()
_FEEDBACK_TEXT = component_field(TREE_FEEDBACK, rr.TextLog.descriptor_text(), pa.string())
_FEEDBACK_LEVEL = component_field(TREE_FEEDBACK, rr.TextLog.descriptor_level(), pa.string())


def default_rrd_path(scenario: str, seed: int, root: Path | str = "runs") -> Path:
    """Where a run's recording goes by default: ``runs/<scenario>-<seed>-<YYYYmmdd-HHMMSS>-<pid>-<hex>.rrd``
    (the process id and random bits keep two runs started in the same second apart)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{sanitise(Path(scenario).stem)}-{seed}-{stamp}-{unique_suffix()}.rrd"


def _room_for(path: Path) -> int | None:
    """Bytes ``path`` may still grow by: the free space of its disk, and the process's file-size limit
    (``ulimit -f``) less its current size; None when that cannot be told."""
    try:
        st = os.statvfs(path.parent)
        room = st.f_bavail * st.f_frsize
        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        if soft != resource.RLIM_INFINITY:
            room = min(room, soft - (os.path.getsize(path) if path.exists() else 0))
    except OSError:
        return None
    return room


def _entity(root: str, name: str) -> str:
    """``root/<name>`` with each ``/``-separated part of ``name`` sanitised."""
    return root + "/" + "/".join(sanitise(part) for part in name.split("/") if part)


def _level(level: str) -> str:
    up = level.upper()
    up = _LEVEL_ALIASES.get(up, up)
    if up not in LEVELS:
        raise ConfigError(f"telemetry.event: level {level!r} is not one of {', '.join(LEVELS)}")
    return up


class _Series:
    """One scalar series' queued rows, in flat C arrays (no Python object kept a row; numpy reads them
    without a copy). A row without sim time has NaN there."""

    __slots__ = ("ticks", "sims", "values")

    def __init__(self) -> None:
        self.ticks = array("q")
        self.sims = array("d")
        self.values = array("d")


class _Path:
    """An end-effector path: points as Python tuples; samples (each with its tick and sim time) are
    queued as they come and thinned when the batch is sent, as rows of the path so far."""

    __slots__ = ("pts", "last", "samples", "times", "last_sample", "row_tick")

    def __init__(self) -> None:
        self.pts: list[tuple[float, float, float]] = []
        self.last: tuple[float, float, float] | None = None
        self.samples: list[list[float]] = []
        self.times: list[tuple[int, float | None]] = []  # (tick, sim time) of each queued sample
        self.last_sample: list[float] | None = None
        self.row_tick: int | None = None  # the tick of the last row sent

    def take_samples(self) -> list[tuple[int, float | None, np.ndarray]]:
        """Append the queued samples, each unless within ``_MIN_STEP_M`` of the last point, and return
        the rows to send: ``(tick, sim time, the path up to then)`` at the first point added at least
        ``_TRAJECTORY_ROW_TICKS`` after the row before, and at the last point added; [] when none was."""
        samples, self.samples = self.samples, []
        times, self.times = self.times, []
        rows: list[tuple[int, float | None, int]] = []  # (tick, sim, points so far)
        last, pts, min_sq, row_tick = self.last, self.pts, _MIN_STEP_M**2, self.row_tick
        pending = None
        for (x, y, z), (tick, sim) in zip(samples, times):
            if last is not None and (x - last[0]) ** 2 + (y - last[1]) ** 2 + (z - last[2]) ** 2 < min_sq:
                continue
            last = (x, y, z)
            pts.append(last)
            pending = (tick, sim, len(pts))
            if row_tick is None or abs(tick - row_tick) >= _TRAJECTORY_ROW_TICKS:
                rows.append(pending)
                row_tick, pending = tick, None
        if pending is not None:
            rows.append(pending)
            row_tick = pending[0]
        self.last, self.row_tick = last, row_tick
        if not rows:
            return []
        arr = np.asarray(pts, dtype=np.float32).reshape(-1, 3)
        out = [(tick, sim, arr[max(0, n - _TRAJECTORY_MAX_POINTS) : n]) for tick, sim, n in rows]
        if len(pts) > _TRAJECTORY_MAX_POINTS:  # keep the newest half
            del pts[: len(pts) - _TRAJECTORY_MAX_POINTS // 2]
        return out


def _equal(a: Mapping[str, tuple] | None, b: Mapping[str, tuple] | None) -> bool:
    """``a == b`` for two pose samples, as one C-level compare; False (only "maybe not") where that
    would compare two different arrays."""
    try:
        return a is b or bool(a == b)
    except ValueError:  # array == array: the batch compares the values when it is sent
        return False


def _pose_row(pose: tuple) -> list[float]:
    """``(pos, quat xyzw)`` or ``(pos, yaw)`` as seven floats."""
    pos, orientation = pose
    if isinstance(orientation, (int, float, np.floating)):
        half = 0.5 * float(orientation)
        return [*floats(pos), 0.0, 0.0, math.sin(half), math.cos(half)]
    return [*floats(pos), *floats(orientation)]


class _TickWatch:
    """The post-tick handler (``after_control_tick``, or ``after_tick`` for a plain ``BehaviourTree``):
    logs the status lanes and graph colours of the nodes whose status changed, through
    ``Telemetry._look_at_tree``.

    A node's feedback message at a status change goes to ``tree/feedback`` (batched, one line
    ``<path> [STATUS]: <feedback>``); feedback that changes while the status stays is shown in the graph
    labels, refreshed every ``feedback_every`` ticks. What most ticks need is in this small object:
    it is read cold every tick (the tick before it pushed it out of the CPU caches).
    """

    __slots__ = ("ticked", "statuses", "countdown", "slow")

    def __init__(self, slow: Any) -> None:
        self.ticked: list[py_trees.behaviour.Behaviour] | None = None  # the last tick's visited nodes,
        self.statuses: list[Status] = []  # how they ended
        self.countdown = 0  # ticks with nothing changed until the handler looks at more than that
        self.slow = slow

    def after_tick(self, tree: py_trees.trees.BehaviourTree) -> None:
        """A plain ``BehaviourTree``'s handler: every node's status is compared."""
        self.slow(tree, None, True)

    def after_control_tick(self, tree: Any) -> None:
        """A ``ControlTree``'s handler (it keeps ``ticked``, the nodes this tick visited)."""
        # The same nodes ticked as last time, ending as they did: no node changed (a node that is not
        # ticked changes only when a ticked one stops it, which changes what ticked or how it ended; see
        # ControlTree). Two C-level list compares, not every node's status: most ticks end here. (ticked
        # is None before the first tick of a structure; the countdown is 0 while the telemetry keeps the
        # time itself, and then every tick goes on.)
        ticked = tree.ticked
        if ticked is None:  # a tick the base class made (the tree had visitors)
            self.slow(tree, None, True)
            return
        now = list(map(_STATUS_OF, ticked))
        if ticked == self.ticked and now == self.statuses:
            self.countdown -= 1
            if self.countdown <= 0:
                self.slow(tree, None, False)
            return
        self.ticked, self.statuses = ticked, now
        self.slow(tree, ticked, True)

    def handler(self, tree: py_trees.trees.BehaviourTree) -> Any:
        """The post-tick handler for ``tree``: the short way for a tree that keeps ``ticked``, bound
        once (a ``getattr`` with a default every tick costs a call)."""
        return self.after_control_tick if hasattr(tree, "ticked") else self.after_tick


class Telemetry:
    """Logs a vlinbt run to a Rerun recording (file and/or live viewer) without touching the tree's leaves.

    Args:
        app_id: the Rerun application id (viewer groups recordings by it).
        rrd_path: write the recording here (parent folders are created).
        spawn: also stream to a live viewer spawned on this machine.
        enabled: False makes every method a no-op and opens nothing.
        cameras: camera names to give their own panel in the default blueprint.
        flush_every: ticks between batched sends of scalars, robot transforms and trajectories; by default
            15 (half a second at 30 Hz) with a live viewer, ``FILE_FLUSH_EVERY`` (1800: a minute) for a
            file, where latency does not matter and each send has a fixed cost of about a millisecond
            (numpy, Arrow and Rerun's code all cold after the ticks before it; a tick costs tens of µs:
            at 600 the sends were a third of telemetry's cost per tick). ``close`` sends what is queued,
            also after an exception or Ctrl-C (a killed process loses up to a period of batched rows;
            status lanes, events and camera frames are logged as they come).
        feedback_every: ticks between checks for feedback messages that changed without a status change.
        graph_every: least ticks between two graph re-logs (colours, labels); the status lanes are exact
            per tick whatever this is, and a change is never dropped, only shown up to this late.
        camera_frames: ``"changed"`` keeps a camera frame when it differs from that camera's last kept
            one (``vlinbt.telemetry.camera.FrameChange``) or 2 s of sim time after it; ``"all"`` keeps
            every frame given (full rate). None: the environment's ``VLINBT_CAMERA_FRAMES``, else
            ``"changed"`` (``python -m vlinbt.run --full-rate-frames`` sets it to ``"all"``).
    """

    def __init__(
        self,
        app_id: str = "vlinbt",
        *,
        rrd_path: Path | None = None,
        spawn: bool = False,
        enabled: bool = True,
        cameras: Sequence[str] = (),
        flush_every: int | None = None,
        feedback_every: int = 10,
        graph_every: int = 3,
        camera_frames: str | None = None,
    ) -> None:
        self.enabled = enabled
        if camera_frames is None:
            camera_frames = os.environ.get(CAMERA_FRAMES_ENV) or "changed"
        if camera_frames not in ("changed", "all"):
            raise ConfigError(f"Telemetry: camera_frames must be 'changed' or 'all', not {camera_frames!r}")
        self.camera_frames = camera_frames
        self.camera_frames_skipped = 0  # frames given to ``camera`` and not kept (nothing had changed)
        self._frame_change = FrameChange() if camera_frames == "changed" else None
        self.rrd_path = Path(rrd_path) if rrd_path is not None else None
        self.status_changes = 0  # lane rows logged by the handler
        # ticks after which the handler found the tree perhaps changed (visited other nodes, or they
        # ended otherwise): between two such ticks every node has the status it had, so a caller may
        # keep what it derived from the statuses (the executor its running Reaches) until this moves
        self.tree_revision = 0
        self.close_error: str | None = None  # why the recording could not be finished (set by close)
        self._closed = not enabled
        if not enabled:
            return
        if rrd_path is None and not spawn:
            raise ConfigError("Telemetry: give rrd_path=PATH or spawn=True (or enabled=False to log nothing)")
        if flush_every is None:
            flush_every = 15 if spawn else FILE_FLUSH_EVERY
        if min(flush_every, feedback_every, graph_every) < 1:
            raise ConfigError("Telemetry: flush_every, feedback_every and graph_every must be >= 1 ticks")
        # what set_time reads and writes every tick, first: neighbours in the instance's values
        self._auto_time = True  # until the executor calls set_time, the handler uses tree.count
        self._tick = 0
        self._sim: float | None = None
        self._last_flush_tick = 0
        self._flush_every = flush_every
        # and what the post-tick handler reads every tick, in an object of its own
        self._watch = _TickWatch(self._look_at_tree)
        self._structure_every = min(flush_every, 600)  # ticks between safety-net structure checks
        self._feedback_every = feedback_every
        self._graph_every = graph_every
        self._graph_colors_stale = self._graph_labels_stale = False
        self._last_graph_tick = -(10**9)
        # A stream object of our own, not the global one: several Telemetry objects can coexist.
        self._rec = rr.RecordingStream(app_id)
        blueprint = default_blueprint(cameras)
        if self.rrd_path is not None:
            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
            self._reserve = _reserve_bytes()
            room = _room_for(self.rrd_path)
            if room is not None and room < self._reserve:
                raise ResourceError(
                    f"cannot start the recording {self.rrd_path}: only {max(room, 0) / 1e6:.1f} MB of room "
                    f"(a recording keeps {self._reserve / 1e6:.0f} MB free)"
                )
        try:
            if spawn:
                rr.spawn(connect=False)
                sinks: list[Any] = [rr.GrpcSink()]
                if self.rrd_path is not None:
                    sinks.append(rr.FileSink(str(self.rrd_path)))
                self._rec.set_sinks(*sinks, default_blueprint=blueprint)
            else:
                self._rec.save(self.rrd_path, default_blueprint=blueprint)
        except (RuntimeError, OSError) as exc:  # a full disk, a file-size limit: the first write fails
            raise ResourceError(f"cannot start the recording {self.rrd_path or '(viewer)'}: {exc}") from None
        self._stream_time: tuple[int, float | None] | None = None
        self._tree: py_trees.trees.BehaviourTree | None = None
        self._view: TreeView | None = None
        self._view_ids: set[int] = set()
        self._view_index: dict[int, int] = {}
        self._feedback_all = True  # the next feedback check reads every node
        self._statuses: list[Status] = []
        self._feedback: list[str] = []
        self._lane_feedback: list[str] = []
        self._feedback_rows: list[tuple[int, float | None, str]] = []
        self._color_arr = np.zeros(0, dtype=np.uint32)
        self._last_feedback_check = 0
        self._last_structure_check = 0  # the tree's ticks (this one included) at the last structure check
        self._lanes: list[str] = []
        self._lane_state: dict[str, Status] = {}  # the status last logged to each lane
        self._configured_lanes: set[str] = set()
        self._state_changes = {s: rr.StateChange(state=name) for s, name in STATUS_NAMES.items()}
        self._state_colors = np.array(list(STATUS_COLORS.values()), dtype=np.uint32)
        self._color_of = {s: STATUS_COLORS[name] for s, name in STATUS_NAMES.items()}
        self._series: dict[str, _Series] = {}
        self._series_fields: dict[str, pa.Field] = {}
        self._robots: dict[str, RobotModel] = {}
        self._trajectories: dict[str, _Path] = {}  # by the arm name as given
        self._last_logged: dict[str, Any] = {}
        self._quiet_labels: set[str] = set()  # entities whose labels the viewer is told not to draw
        # "estimated" / "truth" -> (tick, sim_time, poses) as given to objects(), and the last one queued
        self._pose_samples: dict[str, list[tuple[int, float | None, Mapping]]] = {
            "estimated": [],
            "truth": [],
        }
        self._last_poses: dict[str, Mapping] = {}
        self._scalar_maps: list[tuple[int, float | None, Mapping[str, float]]] = []
        # _add_scalar_columns' blocks (TickTrace's): (ticks, sim times (NaN: none), [(name, values)])
        self._scalar_blocks: list[tuple[np.ndarray, np.ndarray, list[tuple[str, np.ndarray]]]] = []
        self._traces: list[TickTrace] = []
        atexit.register(_close_at_exit, weakref.ref(self))

    # ----------------------------------------------------------------------------------------- time

    def set_time(self, tick: int, sim_time_s: float) -> None:
        """Set the time of everything logged next: timelines ``tick`` (sequence) and ``sim_time`` (duration)."""
        if self._closed:
            return
        self._auto_time = False
        # _set_time's body, inline: this runs every tick
        self._tick = tick
        self._sim = sim_time_s
        if abs(tick - self._last_flush_tick) >= self._flush_every:
            self._flush_batches()

    def _set_time(self, tick: int, sim_time_s: float | None) -> None:
        # The stream's clock is set lazily, by _stream(), when something is logged row by row: most
        # ticks log nothing directly (batched rows carry their own time columns), and two set_time
        # calls per tick cost more than the rest of an idle tick's telemetry.
        self._tick = tick
        self._sim = sim_time_s
        if abs(tick - self._last_flush_tick) >= self._flush_every:  # abs: a restarted clock still flushes
            if self._out_of_room():
                return
            self._flush_batches()

    def _out_of_room(self) -> bool:
        """Stop recording, cleanly, before the file's disk (or the process's file-size limit) runs out.

        Rerun's file writer dies on a failed write and a later ``log`` can then block for ever on its full
        queue, so the recording is finished (footer and all) while there is still room, and the run goes
        on unrecorded; ``close_error`` says where it stopped. Checked before each camera frame and batch."""
        if self.rrd_path is None or self._closed:
            return False
        room = _room_for(self.rrd_path)
        if room is None or room >= self._reserve:
            return False
        why = f"only {max(room, 0) / 1e6:.1f} MB of room left for {self.rrd_path}"
        self.close()
        if self.close_error is None:
            self.close_error = (
                f"the recording was stopped at tick {self._tick}: {why}; it holds the run until then"
            )
        return True

    def _stream(self) -> rr.RecordingStream:
        """The recording stream with its timelines at the current tick / sim time."""
        now = (self._tick, self._sim)
        if now != self._stream_time:
            self._stream_time = now
            self._rec.set_time("tick", sequence=now[0])
            if now[1] is not None:
                self._rec.set_time("sim_time", duration=now[1])
        return self._rec

    # ------------------------------------------------------------------------------------------ tree

    def attach(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Follow ``tree``: log its graph now and, after every tick, what changed in it."""
        if self._closed:
            return
        if self._tree is not None and self._tree is not tree:
            self._detach()
        self._tree = tree
        handler = self._watch.handler(tree)
        if handler not in tree.post_tick_handlers:
            tree.add_post_tick_handler(handler)
        if self._auto_time:
            self._set_time(tree.count, None)
        self._log_structure(tree)

    def tree_changed(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Re-log the graph's nodes, edges and layout after ``replace_subtree`` or a new tree."""
        if self._closed:
            return
        if tree is not self._tree:
            self.attach(tree)
            return
        self._log_structure(tree)

    def _detach(self) -> None:
        if self._tree is not None:
            handler = self._watch.handler(self._tree)
            if handler in self._tree.post_tick_handlers:
                self._tree.post_tick_handlers.remove(handler)
        self._tree = None

    def _log_structure(self, tree: py_trees.trees.BehaviourTree) -> None:
        view = TreeView.of(tree.root)
        old_lanes = set(self._lanes)
        self._watch.ticked = None  # the next tick compares every node
        self._view = view
        self._view_ids = set(view.ids)
        self._view_index = {id(node): i for i, node in enumerate(view.nodes)}
        self._feedback_all = True
        self._lanes = [f"{TREE_STATUS}/{p}" for p in view.paths]
        self._statuses = [n.status for n in view.nodes]
        self._feedback = [n.feedback_message for n in view.nodes]
        self._color_arr = self._colors()
        self._lane_feedback = [""] * len(view.nodes)
        self._graph_colors_stale = self._graph_labels_stale = False
        self._last_graph_tick = self._tick
        rec = self._stream()
        # Edges are logged at the tick the structure appeared (not static), so scrubbing back shows
        # the tree as it was before a replan replaced part of it.
        rec.log(
            TREE_GRAPH,
            rr.GraphNodes(
                list(view.paths),
                positions=view.positions,
                labels=self._labels(),
                colors=self._color_arr,
                show_labels=True,
            ),
            rr.GraphEdges(view.edges, graph_type="directed"),
        )
        for lane, node, label in zip(self._lanes, view.nodes, view.labels):
            if lane not in self._configured_lanes:
                # The viewer writes a state's label in its bar: the node's name with the status, since
                # the lane's own title (its entity path) is cut off at the pane's edge.
                config = rr.StateConfiguration(
                    values=list(STATUS_COLORS),
                    labels=[f"{label} \u00b7 {status}" for status in STATUS_COLORS],
                    colors=self._state_colors,
                )
                rec.log(lane, config, static=True)
                self._configured_lanes.add(lane)
            # New lanes, and kept lanes whose node (possibly a new one at the same path) changed state.
            if self._lane_state.get(lane) is not node.status and not self._lane_holds(lane, node.status):
                rec.log(lane, self._state_changes[node.status])
                self._lane_state[lane] = node.status
        for lane in old_lanes - set(self._lanes):
            # The node is gone: a gap, except after a failure, which stays shown (see _lane_holds).
            if self._lane_state.pop(lane, None) is not Status.FAILURE:
                rec.log(lane, rr.StateChange.from_fields(clear_unset=True))

    def _labels(self) -> list[str]:
        """Each node's short label, and under it the feedback of a node that is running."""
        assert self._view is not None
        running = Status.RUNNING
        return [
            f"{name}\n{fb[:_FEEDBACK_MAX]}" if fb and status is running else name
            for name, fb, status in zip(self._view.labels, self._feedback, self._statuses)
        ]

    def _lane_holds(self, lane: str, status: Status) -> bool:
        """Whether ``lane`` keeps showing what it shows instead of ``status``: a lane that shows FAILURE
        keeps it when its node is reset to INVALID without running (a parent stopping it, a replan
        removing it), so a failure stays red until the node runs again."""
        return status is Status.INVALID and self._lane_state.get(lane) is Status.FAILURE

    def _colors(self) -> np.ndarray:
        return np.fromiter(
            (self._color_of[s] for s in self._statuses), dtype=np.uint32, count=len(self._statuses)
        )

    def _look_at_tree(self, tree: py_trees.trees.BehaviourTree, ticked: list | None, changed: bool) -> None:
        """The post-tick handler's work on a tick where the tree perhaps ``changed`` (or a plain
        ``BehaviourTree``, ``ticked`` None) and every ``feedback_every`` ticks (see ``_TickWatch``)."""
        if self._closed:
            return
        if self._auto_time:
            self._set_time(tree.count, None)
        if changed:
            self.tree_revision += 1
            self._feedback_all = True
        self._periodic(tree, full=changed, ticked=ticked)

    def _periodic(self, tree: py_trees.trees.BehaviourTree, full: bool, ticked: list | None = None) -> None:
        """What the handler does on a tick where something may have changed (``full``: compare every
        node) and every ``feedback_every`` ticks: the structure check when a node ticked that the view
        does not know, and now and then anyway (a safety net for a replace_subtree the executor did not
        announce, and for statuses changed outside a tick), the feedback messages, a graph row when due."""
        view = self._view
        known = self._view_ids
        if (
            tree.root is not view.nodes[0]
            or abs(tree.count + 1 - self._last_structure_check) >= self._structure_every
            or (ticked is not None and not all(id(n) in known for n in ticked))
        ):
            self._last_structure_check = tree.count + 1  # the ticks so far, this one included
            full = self._feedback_all = True
            if tuple(map(id, tree.root.iterate())) != view.ids:
                self._log_structure(tree)
                view = self._view
        if full:
            now = list(map(_STATUS_OF, view.nodes))
            if now != self._statuses:  # one C-level list compare on a tick where nothing changed
                self._log_status_changes(now)
        if abs(self._tick - self._last_feedback_check) >= self._feedback_every:
            self._check_feedback()
        wait = self._feedback_every - abs(self._tick - self._last_feedback_check)
        if self._graph_colors_stale or self._graph_labels_stale:
            due = self._graph_every - abs(self._tick - self._last_graph_tick)
            if due <= 0:
                self._log_graph_update()
            else:
                wait = min(wait, due)
        # handler calls until this runs again, if nothing changes; every call while the handler keeps
        # the time itself (from tree.count)
        self._watch.countdown = 0 if self._auto_time else max(1, wait)

    def _log_status_changes(self, now: list[Status]) -> None:
        view, statuses = self._view, self._statuses
        for i in range(len(now)):
            status = now[i]
            if status is statuses[i]:
                continue
            statuses[i] = status
            self._color_arr[i] = self._color_of[status]
            self.status_changes += 1
            lane = self._lanes[i]
            if not self._lane_holds(lane, status):
                self._stream().log(lane, self._state_changes[status])
                self._lane_state[lane] = status
            fb = view.nodes[i].feedback_message
            if fb or self._feedback[i]:  # a running node's label shows its feedback, others not
                self._feedback[i] = fb
                self._graph_labels_stale = True
            if fb != self._lane_feedback[i]:
                self._lane_feedback[i] = fb
                self._feedback_rows.append(
                    (self._tick, self._sim, f"{view.paths[i]} [{_STATUS_WORD[status]}]: {fb}")
                )
        self._graph_colors_stale = True

    def _check_feedback(self) -> None:
        """Feedback messages that changed without a status change go to the graph labels.

        A node's message changes when it is ticked (or stopped, which changes what ticks): after ticks
        that visited the nodes of the tick before, ending as they did, only those are read (they are in
        the cache; the others, most of a tree, are not); after any other tick, and with the structure
        check, every node is."""
        self._last_feedback_check = self._tick
        ticked = self._watch.ticked
        if self._feedback_all or ticked is None:
            self._feedback_all = False
            fresh = [n.feedback_message for n in self._view.nodes]
            if fresh != self._feedback:
                self._feedback = fresh
                self._graph_labels_stale = True
            return
        index, known = self._view_index, self._feedback
        for node in ticked:
            i = index.get(id(node))
            if i is None:  # not in the view (the structure check will catch up): read every node
                self._feedback_all = True
                self._check_feedback()
                return
            if node.feedback_message != known[i]:
                known[i] = node.feedback_message
                self._graph_labels_stale = True

    def _log_graph_update(self) -> None:
        """Send the graph's colours and/or labels that changed since the last graph row."""
        parts = []
        if self._graph_colors_stale:
            parts.append(rr.components.ColorBatch(self._color_arr).described(_GRAPH_COLORS))
        if self._graph_labels_stale:
            parts.append(rr.components.TextBatch(self._labels()).described(_GRAPH_LABELS))
        self._graph_colors_stale = self._graph_labels_stale = False
        self._last_graph_tick = self._tick
        self._stream().log(TREE_GRAPH, parts)

    # --------------------------------------------------------------------------------- text and data

    def event(self, kind: str, text: str, level: str = "INFO") -> None:
        """A line in the event log under ``events/<kind>``, at the current tick.

        Kinds the executor uses: ``interpreter`` (each VLIN round and its error), ``plan``, ``retarget``,
        ``replan`` (with the reason), ``failure``, ``result``. ``level`` is one of ``LEVELS``
        (``WARNING`` is accepted for ``WARN``). Text is passed through ``redact`` first.
        """
        if self._closed:
            return
        self._stream().log(_entity(EVENTS, kind), rr.TextLog(redact(text), level=_level(level)))

    def document(self, name: str, text: str) -> None:
        """A text document (PDDL problem, plan) under ``documents/<name>``; a later call is a new version.

        ``/`` in ``name`` nests (``pddl/problem``); a name ending in ``.md`` is shown as Markdown.
        """
        if self._closed:
            return
        media = "text/markdown" if name.endswith(".md") else "text/plain"
        self._stream().log(_entity(DOCUMENTS, name), rr.TextDocument(redact(text), media_type=media))

    def scalars(self, values: Mapping[str, float]) -> None:
        """Queue named scalars for this tick (``metrics/<name>``); sent in batches every ``flush_every`` ticks.

        A name may contain ``/`` to group series. Names the executor uses: ``tick_ms``,
        ``distance_to_goal/<arm>``, ``policy_latency_ms``, ``replans``, ``retargets``. The mapping itself
        is kept until it is sent (one append a call): pass a new one each tick, do not change it after.
        """
        if self._closed:
            return
        self._scalar_maps.append((self._tick, self._sim, values))

    def scalar(self, name: str, value: float) -> None:
        """Queue one named scalar for this tick (see ``scalars``)."""
        if self._closed:
            return
        series = self._series.get(name)
        if series is None:
            series = self._new_series(name)
        series.ticks.append(self._tick)
        series.sims.append(math.nan if self._sim is None else self._sim)
        series.values.append(value)

    def _add_scalar_columns(
        self,
        ticks: np.ndarray,
        sim_times: np.ndarray | None,
        columns: Mapping[str, np.ndarray | tuple[np.ndarray, np.ndarray]],
    ) -> None:
        """Queue many rows of named scalars at once (for ``TickTrace``): ``columns`` maps a name to one
        value per tick, or to ``(values, present)`` for a series with values at only the ticks where the
        mask ``present`` is True (``values`` one per such tick); ``sim_times`` in seconds (NaN or None
        where there is none). One block is one record batch."""
        if not len(ticks):
            return
        sims = np.full(len(ticks), math.nan) if sim_times is None else np.asarray(sim_times, dtype=float)
        self._scalar_blocks.append((np.asarray(ticks, dtype=np.int64), sims, list(columns.items())))

    def _new_series(self, name: str) -> _Series:
        series = self._series[name] = _Series()
        path = self._metric_path(name)
        self._series_fields[name] = component_field(path, _SCALARS, pa.float64())
        self._rec.log(path, rr.SeriesLines(names=[name]), static=True)
        return series

    def _scalar_chunks(self) -> list:
        """Queued scalars as record batches, returned as chunks to be sent: the series ``scalar`` queued
        that share their ticks in one, each block of ``_add_scalar_columns`` in one, and each run of
        ``scalars`` mappings with the same names in one (a column a name)."""
        chunks: list = []
        groups: dict[tuple, list[str]] = {}
        for name, series in self._series.items():
            if series.ticks:
                groups.setdefault((series.ticks.tobytes(), series.sims.tobytes()), []).append(name)
        for names in groups.values():
            first = self._series[names[0]]
            ticks, sims = np.frombuffer(first.ticks, dtype=np.int64), np.frombuffer(first.sims)
            columns = []
            for name in names:
                series = self._series[name]
                columns.append((self._series_fields[name], flat_array(np.frombuffer(series.values))))
            chunks += row_chunks(ticks, sims, columns)
            for name in names:
                self._series[name] = _Series()
        blocks, self._scalar_blocks = self._scalar_blocks, []
        for ticks, sims, named in blocks:
            columns = []
            for name, values in named:
                if isinstance(values, tuple):  # (values, present)
                    columns.append((self._field_of(name), flat_array(values[0]), values[1]))
                else:
                    columns.append((self._field_of(name), flat_array(values)))
            chunks += row_chunks(ticks, sims, columns)
        maps, self._scalar_maps = self._scalar_maps, []
        keys = [tuple(m) for _, _, m in maps]  # in order: names pair with values by position
        start, n = 0, len(maps)
        while start < n:
            names = keys[start]
            end = start + 1
            while end < n and keys[end] == names:
                end += 1
            run = maps[start:end]
            columns = [
                (self._field_of(name), flat_array(values))
                for name, values in zip(names, zip(*(r[2].values() for r in run)))
            ]
            chunks += row_chunks([r[0] for r in run], [r[1] for r in run], columns)
            start = end
        return chunks

    def _field_of(self, name: str) -> pa.Field:
        if name not in self._series:
            self._new_series(name)
        return self._series_fields[name]

    @staticmethod
    def _metric_path(name: str) -> str:
        return _entity(METRICS, name)

    # ------------------------------------------------------------------------------------------- 3D

    def robot(
        self,
        arm: str,
        client: int,
        body: int,
        urdf: Path | None = None,
        *,
        joints: Sequence[float] | None = None,
        base: tuple | None = None,
    ) -> None:
        """Draw a PyBullet robot: the first call logs its meshes, every call queues its joint values.

        ``joints`` are the values of the body's moving joints in joint-index order (the Panda: its seven
        arm joints, then the two fingers) and ``base`` PyBullet's (pos, quat) of its base; a caller that
        has them (the executor, from the arm state it read this tick) saves the PyBullet reads. The
        link transforms are computed from the URDF when the batch is sent.
        """
        if self._closed:
            return
        model = self._robots.get(arm)
        first = model is None
        if model is None:
            # Imported here: importing pybullet prints a banner on stdout, which JSON-printing tools
            # that import telemetry but draw no robot should not get.
            from vlinbt.telemetry.robot_model import RobotModel

            model = self._robots[arm] = RobotModel.load(self._rec, sanitise(arm), client, body, WORLD, urdf)
        model.sample(self._tick, self._sim, joints, base)
        if first:
            model.flush(self._rec)  # show the arm at once, not a flush period later

    def objects(
        self,
        estimates: Mapping[str, tuple],
        truth: Mapping[str, tuple] | None = None,
    ) -> None:
        """Estimated object poses beside ground truth: ``name -> (pos, quat xyzw)`` or ``(pos, yaw)``.

        A mapping equal to the last one is dropped at once; a new one is kept as given (pass new mappings
        each time, of arrays that are not changed in place) and sent every ``flush_every`` ticks as one
        ``send_columns`` per entity, each sample only when a pose moved (0.1 mm, about 0.001 in a
        quaternion component) or the set of names changed since the last one sent. A yaw (radians about
        z) becomes a quaternion then.
        """
        if self._closed:
            return
        # A sample exactly like the last one queued adds nothing: most are, between camera frames.
        for kind, poses in (("estimated", estimates), ("truth", truth)):
            if poses is not None and not _equal(poses, self._last_poses.get(kind)):
                self._last_poses[kind] = poses
                self._pose_samples[kind].append((self._tick, self._sim, poses))

    def _flush_poses(self, rec: rr.RecordingStream) -> None:
        for kind, color, half in (("estimated", _ESTIMATE_COLOR, 0.03), ("truth", _TRUTH_COLOR, 0.033)):
            samples = self._pose_samples[kind]
            if not samples:
                continue
            self._pose_samples[kind] = []
            queue = []
            for tick, sim, poses in samples:
                names = tuple(sorted(poses))
                queue.append((tick, sim, names, [_pose_row(poses[n]) for n in names]))
            self._send_poses(rec, f"{WORLD}/objects/{kind}", queue, color, half)

    def _send_poses(
        self,
        rec: rr.RecordingStream,
        entity: str,
        queue: list[tuple[int, float | None, tuple[str, ...], list[list[float]]]],
        color: int,
        half: float,
    ) -> None:
        sent = self._last_logged.get(entity)  # (names, rounded poses) of the last sample sent
        keep: list[tuple[int, float | None, tuple[str, ...], np.ndarray]] = []
        start = 0
        while start < len(queue):  # runs of samples with the same names, compared at once
            names = queue[start][2]
            end = start
            while end < len(queue) and queue[end][2] == names:
                end += 1
            run = queue[start:end]
            arr = np.asarray([r[3] for r in run], dtype=float).reshape(len(run), len(names), 7)
            key = np.concatenate([np.round(arr[..., :3], 4), np.round(arr[..., 3:], 3)], axis=2)
            same = np.zeros(len(run), dtype=bool)
            same[1:] = (key[1:] == key[:-1]).all(axis=(1, 2))
            if sent is not None and sent[0] == names:
                same[0] = bool(np.array_equal(sent[1], key[0]))
            for i in np.flatnonzero(~same):
                keep.append((run[i][0], run[i][1], names, arr[i]))
            sent = (names, key[-1])
            start = end
        self._last_logged[entity] = sent
        lengths = [len(k[2]) for k in keep]
        if sum(lengths) == 0:
            return
        if entity.endswith("/truth") and entity not in self._quiet_labels:
            # the truth box sits on its estimate: one name beside each object is enough
            self._quiet_labels.add(entity)
            rec.log(entity, rr.Boxes3D.from_fields(show_labels=False), static=True)
        arr = np.concatenate([k[3] for k in keep])
        labels = [n for k in keep for n in k[2]]
        columns = rr.Boxes3D.columns(
            centers=arr[:, :3],
            quaternions=arr[:, 3:],
            half_sizes=np.full((len(labels), 3), half),
            labels=labels,
            colors=np.full(len(labels), color, dtype=np.uint32),
        ).partition(lengths)
        indexes = [rr.TimeColumn("tick", sequence=[k[0] for k in keep])]
        if all(k[1] is not None for k in keep):
            indexes.append(rr.TimeColumn("sim_time", duration=[k[1] for k in keep]))
        rec.send_columns(entity, indexes=indexes, columns=columns)

    def trajectory(self, arm: str, ee_pos: Sequence[float]) -> None:
        """Extend an arm's end-effector path (a line strip, sent every ``flush_every`` ticks).

        A point exactly like the last one is dropped at once; the rest are thinned when sent.
        """
        if self._closed:
            return
        path = self._trajectories.get(arm)
        if path is None:
            path = self._trajectories[arm] = _Path()
        point = floats(ee_pos)
        if point != path.last_sample:  # a hand at rest gives the same point again and again
            path.last_sample = point
            path.samples.append(point)
            path.times.append((self._tick, self._sim))

    def _add_trajectory_points(
        self, arm: str, points: np.ndarray, ticks: np.ndarray, sims: np.ndarray | None
    ) -> None:
        """Extend an arm's end-effector path by many points ((S, 3), in order, taken at ``ticks`` and
        ``sims`` (s, NaN or None: none); for ``TickTrace``)."""
        if not len(points):
            return
        path = self._trajectories.get(arm)
        if path is None:
            path = self._trajectories[arm] = _Path()
        new = np.ones(len(points), dtype=bool)  # exact repeats of the point before are dropped at once
        new[1:] = (points[1:] != points[:-1]).any(axis=1)
        pts = points[new].tolist()
        tick_list = np.asarray(ticks, dtype=np.int64)[new].tolist()
        sim_list = [None] * len(pts) if sims is None else np.asarray(sims, dtype=float)[new].tolist()
        times = [(t, None if s != s else s) for t, s in zip(tick_list, sim_list)]  # NaN: no sim time
        if pts and pts[0] == path.last_sample:
            del pts[0], times[0]
        if pts:
            path.last_sample = pts[-1]
            path.samples.extend(pts)
            path.times.extend(times)

    def target(self, arm: str, pos: Sequence[float], quat: Sequence[float] | None = None) -> None:
        """An arm's current goal pose (a point, and axes when the orientation matters); logged on change."""
        if self._closed:
            return
        entity = f"{WORLD}/targets/{arm}"
        # change test on rounded Python floats: cheaper than arrays for a goal that did not move
        pf = floats(pos)
        qf = floats(quat) if quat is not None else [0.0, 0.0, 0.0, 1.0]
        key = (*(round(v, 4) for v in pf), *(round(v, 3) for v in qf), quat is None)
        if self._last_logged.get(entity) == key:
            return
        self._last_logged[entity] = key
        arm = sanitise(arm)
        entity = f"{WORLD}/targets/{arm}"
        p = np.asarray(pf, dtype=float).reshape(3)
        q = np.asarray(qf, dtype=float).reshape(4)
        color = self._arm_color(arm)
        self._stream().log(
            entity,
            rr.Transform3D(translation=p, quaternion=q),
            rr.TransformAxes3D(0.0 if quat is None else 0.08),
            rr.Points3D([[0.0, 0.0, 0.0]], radii=0.012, colors=[color], labels=[f"{arm} target"]),
        )

    def camera(
        self,
        name: str,
        rgb: np.ndarray,
        depth: np.ndarray | None,
        K: np.ndarray,
        cam_pos: Sequence[float],
        cam_quat: Sequence[float],
    ) -> None:
        """One camera frame: JPEG RGB, depth, pinhole K, and the camera pose in the world.

        ``cam_pos``/``cam_quat`` (xyzw) place the optical frame (x right, y down, z forward) in the world;
        ``vlinbt.telemetry.camera.optical_pose_from_view`` computes them from a PyBullet view matrix.
        ``depth`` is in metres (``depth_from_zbuffer`` converts PyBullet's buffer) and is stored as uint16
        millimetres (``meter=1000``). The pose and K are logged when they change; the images only when
        ``camera_frames`` keeps the frame.
        """
        if self._closed or self._out_of_room():
            return
        base = f"{WORLD}/cameras/{sanitise(name)}"
        rgb = np.asarray(rgb)
        if rgb.ndim == 3 and rgb.shape[2] == 4:
            rgb = rgb[:, :, :3]  # PyBullet gives RGBA; JPEG has no alpha
        rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
        h, w = rgb.shape[:2]
        pose = (
            np.round(np.asarray(cam_pos, float), 5).tobytes(),
            np.round(np.asarray(cam_quat, float), 5).tobytes(),
        )
        if self._last_logged.get(base + "#pose") != pose:
            self._last_logged[base + "#pose"] = pose
            self._stream().log(base, rr.Transform3D(translation=cam_pos, quaternion=cam_quat))
        intr = (np.asarray(K, float).tobytes(), w, h)
        if self._last_logged.get(base + "#K") != intr:
            self._last_logged[base + "#K"] = intr
            self._stream().log(
                base,
                rr.Pinhole(
                    image_from_camera=np.asarray(K, float),
                    resolution=[w, h],
                    camera_xyz=rr.ViewCoordinates.RDF,
                    image_plane_distance=0.15,
                ),
            )
        depth_mm = None if depth is None else depth_millimetres(depth)
        if self._frame_change is not None and not self._frame_change.changed(base, rgb, depth_mm, self._sim):
            self.camera_frames_skipped += 1
            return
        self._stream().log(f"{base}/rgb", rr.Image(rgb).compress(jpeg_quality=80))
        if depth_mm is not None:
            self._stream().log(f"{base}/depth", rr.DepthImage(depth_mm, meter=1000.0))

    def _arm_color(self, arm: str) -> int:
        keys = sorted({sanitise(k) for k in (*self._robots, *self._trajectories)} | {arm})
        return _ARM_COLORS[keys.index(arm) % len(_ARM_COLORS)]

    # ------------------------------------------------------------------------------------ batching

    def tick_trace(
        self,
        arms: Sequence[str],
        client: int,
        bodies: Mapping[str, int],
        policy_ms: list[float] | None = None,
    ) -> TickTrace | None:
        """A control loop's per-tick hand-over (see ``vlinbt.telemetry.tick_trace``), flushed with the
        batches; its robots are drawn now. None when this telemetry logs nothing."""
        if self._closed:
            return None
        trace = TickTrace(self, arms, client, bodies, policy_ms)
        self._traces.append(trace)
        return trace

    def _flush_batches(self) -> None:
        """Send every queued row: scalar series sharing their ticks in one record batch, feedback lines
        in another, one ``send_columns`` per robot, trajectories as line strips."""
        self._last_flush_tick = self._tick
        for trace in self._traces:  # first: it queues scalars, robot poses and trajectory points
            trace.flush()
        rec = self._rec  # its clock is set (by _stream) only for what is logged row by row
        if self._graph_colors_stale or self._graph_labels_stale:
            self._log_graph_update()
        chunks = self._scalar_chunks()
        if self._feedback_rows:
            rows = self._feedback_rows
            self._feedback_rows = []
            chunks += row_chunks(
                [t for t, _, _ in rows],
                [s for _, s, _ in rows],
                [
                    (_FEEDBACK_TEXT, pa.array([redact(x) for _, _, x in rows], type=pa.string())),
                    (_FEEDBACK_LEVEL, pa.array(["DEBUG"] * len(rows), type=pa.string())),
                ],
            )
        if chunks:
            rec.send_chunks(chunks)
        for model in self._robots.values():
            model.flush(rec)
        self._flush_poses(rec)
        for arm in sorted(self._trajectories):
            rows = self._trajectories[arm].take_samples()
            if not rows:
                continue
            name = sanitise(arm)
            entity = f"{WORLD}/trajectories/{name}"
            if entity not in self._quiet_labels:  # how the path looks, once
                self._quiet_labels.add(entity)
                style = rr.LineStrips3D.from_fields(
                    radii=[0.003], colors=[self._arm_color(name)], labels=[name], show_labels=False
                )
                rec.log(entity, style, static=True)
            indexes = [rr.TimeColumn("tick", sequence=[r[0] for r in rows])]
            if all(r[1] is not None for r in rows):
                indexes.append(rr.TimeColumn("sim_time", duration=[r[1] for r in rows]))
            columns = rr.LineStrips3D.columns(strips=[r[2] for r in rows]).partition([1] * len(rows))
            rec.send_columns(entity, indexes=indexes, columns=columns)

    def flush(self, wait: bool = True) -> None:
        """Send queued batches now; with ``wait``, also wait until the sinks have the data."""
        if self._closed:
            return
        self._flush_batches()
        if wait:
            self._rec.flush()

    def close(self) -> None:
        """Flush and finish the recording; safe to call twice, from ``finally`` or after Ctrl-C."""
        if self._closed:
            return
        self._closed = True
        # Never raise from here: close() runs in finally blocks, where a second error would hide the first.
        try:
            self._flush_batches()
        except Exception as exc:
            warnings.warn(f"telemetry: could not send the last batched rows: {exc}", stacklevel=2)
        finally:
            self._detach()
            try:
                # raises when the file writer died (a full disk, a file-size limit): the file is truncated
                self._rec.flush(timeout_sec=10.0)
            except Exception as exc:
                self.close_error = f"the recording {self.rrd_path or '(viewer)'} could not be finished: {exc}"
                warnings.warn(f"telemetry: {self.close_error}", stacklevel=2)
            finally:
                self._rec.disconnect()

    @property
    def closed(self) -> bool:
        """True once ``close`` ran (always True when disabled)."""
        return self._closed

    def __enter__(self) -> Telemetry:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _close_at_exit(ref: weakref.ReferenceType[Telemetry]) -> None:
    tele = ref()
    if tele is not None:
        tele.close()

"""``Telemetry``: what a run logs to Rerun, attached from outside the tree.

The executor owns the clock: ``set_time(tick, sim_time_s)`` comes before ``tree.tick()``; the handler added by
``attach`` logs what changed in the tree then. Events, documents, scalars, robots, objects, targets, boxes
and cameras come when the executor has them. ``Telemetry`` is the facade over three parts that share the
recording stream and that clock (``vlinbt.telemetry.stream_clock.StreamClock``):

- ``vlinbt.telemetry.tree_status.TreeStatus``: the tree's graph and per-node status lanes;
- ``vlinbt.telemetry.batches.Batches`` (``Telemetry.batches``): scalars, robot poses, object poses and
  trajectories, queued as they come and sent every ``flush_every`` ticks;
- ``vlinbt.telemetry.camera_frames.CameraFrames``: the camera frames kept.

Cost is kept to what changed, and a tick does as little as it can: one ``rr.log`` costs tens of
microseconds, a 40-node tree ticks in some tens, and every telemetry call in a tick is paid cold (the
tick before pushed telemetry's code and data out of the CPU caches). ``set_time`` stores the time and
sends the batches when a flush period has passed; events, documents, targets (on change) and lanes
are logged as they come. A control loop hands its per-tick signals over through a ``TickTrace``, whose
series are derived when the batches are sent.

``Telemetry(enabled=False)`` creates no stream; every method returns at once. ``close()`` flushes and finishes
the file (idempotent; also at interpreter exit, so a run that raises leaves a readable ``.rrd``).
"""

from __future__ import annotations

import atexit
import os
import resource
import warnings
import weakref
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import rerun as rr

from vlinbt.errors import ConfigError, ResourceError
from vlinbt.geometry import floats
from vlinbt.outputs import redact, unique_suffix
from vlinbt.telemetry.arrow_rows import skip_pyarrow_pandas_probe
from vlinbt.telemetry.batches import Batches
from vlinbt.telemetry.blueprint import DOCUMENTS, EVENTS, WORLD, default_blueprint
from vlinbt.telemetry.camera_frames import FRAME_MODES, CameraFrames
from vlinbt.telemetry.stream_clock import StreamClock, entity_path
from vlinbt.telemetry.tick_trace import TickTrace
from vlinbt.telemetry.tree_status import TreeStatus
from vlinbt.telemetry.tree_view import sanitise

__all__ = [
    "Telemetry",
    "default_rrd_path",
    "RECORDING_RESERVE_BYTES",
    "LEVELS",
    "FILE_FLUSH_EVERY",
    "CAMERA_FRAMES_ENV",
]

# Room a file recording keeps free on its disk: below it the recording is finished early (see _out_of_room).
# VLINBT_RECORDING_RESERVE_MB overrides it (a small disk, a test).
RECORDING_RESERVE_BYTES = 32 * 1024 * 1024
LEVELS = ("CRITICAL", "ERROR", "WARN", "INFO", "DEBUG", "TRACE")
_LEVEL_ALIASES = {"WARNING": "WARN", "FATAL": "CRITICAL"}
FILE_FLUSH_EVERY = 1800  # ticks between two batched sends to a file (no live viewer)
CAMERA_FRAMES_ENV = "VLINBT_CAMERA_FRAMES"  # "all" or "changed": the default of ``camera_frames``


def default_rrd_path(scenario: str, seed: int, root: Path | str = "runs") -> Path:
    """Where a run's recording goes by default: ``runs/<scenario>-<seed>-<YYYYmmdd-HHMMSS>-<pid>-<hex>.rrd``
    (the process id and random bits keep two runs started in the same second apart)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{sanitise(Path(scenario).stem)}-{seed}-{stamp}-{unique_suffix()}.rrd"


def _reserve_bytes() -> int:
    try:
        return int(float(os.environ.get("VLINBT_RECORDING_RESERVE_MB", "")) * 1e6)
    except ValueError:
        return RECORDING_RESERVE_BYTES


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


def _level(level: str) -> str:
    up = _LEVEL_ALIASES.get(level.upper(), level.upper())
    if up not in LEVELS:
        raise ConfigError(f"telemetry.event: level {level!r} is not one of {', '.join(LEVELS)}")
    return up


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
            (numpy, Arrow and Rerun's code all cold after the ticks before it). ``close`` sends what is
            queued, also after an exception or Ctrl-C (a killed process loses up to a period of batched
            rows; status lanes, events and camera frames are logged as they come).
        feedback_every: ticks between checks for feedback messages that changed without a status change.
        graph_every: least ticks between two graph re-logs (colours, labels); the status lanes are exact
            per tick whatever this is, and a change is never dropped, only shown up to this late.
        camera_frames: ``"changed"`` keeps a camera frame when it differs from that camera's last kept
            one (``vlinbt.telemetry.camera_frames.FrameChange``) or 2 s of sim time after it; ``"all"``
            keeps every frame given (full rate). None: the environment's ``VLINBT_CAMERA_FRAMES``, else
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
        if camera_frames not in FRAME_MODES:
            raise ConfigError(f"Telemetry: camera_frames must be 'changed' or 'all', not {camera_frames!r}")
        self.camera_frames = camera_frames
        self.rrd_path = Path(rrd_path) if rrd_path is not None else None
        self.close_error: str | None = None  # why the recording could not be finished (set by close)
        self.batches: Batches | None = None  # the queued rows (None when disabled)
        self._tree_status: TreeStatus | None = None
        self._closed = not enabled
        if not enabled:
            return
        if rrd_path is None and not spawn:
            raise ConfigError("Telemetry: give rrd_path=PATH or spawn=True (or enabled=False to log nothing)")
        flush_every = flush_every if flush_every is not None else (15 if spawn else FILE_FLUSH_EVERY)
        if min(flush_every, feedback_every, graph_every) < 1:
            raise ConfigError("Telemetry: flush_every, feedback_every and graph_every must be >= 1 ticks")
        skip_pyarrow_pandas_probe()
        # A stream object of our own, not the global one: several Telemetry objects can coexist.
        rec = rr.RecordingStream(app_id)
        # what set_time reads and writes every tick, first: neighbours in the instance's values
        self._clock = StreamClock(rec, flush_every)
        structure_every = min(flush_every, 600)
        self._tree_status = TreeStatus(self._clock, feedback_every, graph_every, structure_every, cameras)
        self.batches = Batches(self._clock)
        self._cameras = CameraFrames(self._clock, camera_frames)
        self._targets: dict[str, tuple] = {}  # each target entity's last logged (rounded) pose
        self._traces: list[TickTrace] = []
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
                rec.set_sinks(*sinks, default_blueprint=blueprint)
            else:
                rec.save(self.rrd_path, default_blueprint=blueprint)
        except (RuntimeError, OSError) as exc:  # a full disk, a file-size limit: the first write fails
            raise ResourceError(f"cannot start the recording {self.rrd_path or '(viewer)'}: {exc}") from None
        atexit.register(_close_at_exit, weakref.ref(self))

    # ----------------------------------------------------------------------------------------- time

    def set_time(self, tick: int, sim_time_s: float) -> None:
        """Set the time of everything logged next: timelines ``tick`` (sequence) and ``sim_time``
        (duration); sends the batches when ``flush_every`` ticks passed since they were last sent."""
        if self._closed:
            return
        clock = self._clock
        clock.tick = tick
        clock.sim = sim_time_s
        if abs(tick - clock.flushed) >= clock.flush_every:  # abs: a restarted clock still flushes
            self._send_batches()

    def _out_of_room(self) -> bool:
        """Stop recording, cleanly, before the file's disk (or the process's file-size limit) runs out.

        Rerun's file writer dies on a failed write and a later ``log`` can then block for ever on its full
        queue, so the recording is finished (footer and all) while there is still room, and the run goes
        on unrecorded; ``close_error`` says where it stopped. Checked before each camera frame."""
        if self.rrd_path is None or self._closed:
            return False
        room = _room_for(self.rrd_path)
        if room is None or room >= self._reserve:
            return False
        why = f"only {max(room, 0) / 1e6:.1f} MB of room left for {self.rrd_path}"
        self.close()
        if self.close_error is None:
            self.close_error = (
                f"the recording was stopped at tick {self._clock.tick}: {why}; it holds the run until then"
            )
        return True

    # ------------------------------------------------------------------------------------------ tree

    def attach(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Follow ``tree``: log its graph now and, after every tick, what changed in it."""
        if self._closed:
            return
        self._tree_status.attach(tree)

    def tree_changed(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Re-log the graph's nodes, edges and layout after ``replace_subtree`` or a new tree."""
        if self._closed:
            return
        self._tree_status.tree_changed(tree)

    @property
    def tree_revision(self) -> int:
        """Ticks after which the tree perhaps changed (it visited other nodes, or they ended otherwise):
        between two such ticks every node has the status it had, so a caller may keep what it derived
        from the statuses (the executor its running Reaches) until this moves."""
        return 0 if self._tree_status is None else self._tree_status.revision

    @property
    def status_changes(self) -> int:
        """Lane rows logged by the post-tick handler so far."""
        return 0 if self._tree_status is None else self._tree_status.status_changes

    # --------------------------------------------------------------------------------- text and data

    def event(self, kind: str, text: str, level: str = "INFO") -> None:
        """A line in the event log under ``events/<kind>``, at the current tick.

        Kinds the executor uses: ``interpreter`` (each VLIN round and its error), ``plan``, ``retarget``,
        ``replan`` (with the reason), ``failure``, ``result``. ``level`` is one of ``LEVELS``
        (``WARNING`` is accepted for ``WARN``). Text is passed through ``redact`` first.
        """
        if self._closed:
            return
        self._clock.stream().log(entity_path(EVENTS, kind), rr.TextLog(redact(text), level=_level(level)))

    def document(self, name: str, text: str) -> None:
        """A text document (PDDL problem, plan) under ``documents/<name>``; a later call is a new version.

        ``/`` in ``name`` nests (``pddl/problem``); a name ending in ``.md`` is shown as Markdown.
        """
        if self._closed:
            return
        media = "text/markdown" if name.endswith(".md") else "text/plain"
        self._clock.stream().log(
            entity_path(DOCUMENTS, name), rr.TextDocument(redact(text), media_type=media)
        )

    def scalars(self, values: Mapping[str, float]) -> None:
        """Queue named scalars for this tick (``metrics/<name>``); sent in batches every ``flush_every`` ticks.

        A name may contain ``/`` to group series. The mapping itself is kept until it is sent (one append
        a call): pass a new one each tick, do not change it after.
        """
        if self._closed:
            return
        self.batches.scalars(values)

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
        has them saves the PyBullet reads. The link transforms are computed from the URDF when the batch
        is sent.
        """
        if self._closed:
            return
        self.batches.robot(arm, client, body, urdf, joints, base)

    def objects(self, estimates: Mapping[str, tuple], truth: Mapping[str, tuple] | None = None) -> None:
        """Estimated object poses beside ground truth: ``name -> (pos, quat xyzw)`` or ``(pos, yaw)``.

        A mapping equal to the last one is dropped at once; a new one is kept as given (pass new mappings
        each time, of arrays that are not changed in place) and sent every ``flush_every`` ticks as one
        ``send_columns`` per entity, each sample only when a pose moved (0.1 mm, about 0.001 in a
        quaternion component) or the set of names changed since the last one sent. A yaw (radians about
        z) becomes a quaternion then.
        """
        if self._closed:
            return
        self.batches.objects(estimates, truth)

    def target(self, arm: str, pos: Sequence[float], quat: Sequence[float] | None = None) -> None:
        """An arm's current goal pose (a point, and axes when the orientation matters); logged on change."""
        if self._closed:
            return
        entity = f"{WORLD}/targets/{arm}"
        # change test on rounded Python floats: cheaper than arrays for a goal that did not move
        pf = floats(pos)
        qf = floats(quat) if quat is not None else [0.0, 0.0, 0.0, 1.0]
        key = (*(round(v, 4) for v in pf), *(round(v, 3) for v in qf), quat is None)
        if self._targets.get(entity) == key:
            return
        self._targets[entity] = key
        arm = sanitise(arm)
        entity = f"{WORLD}/targets/{arm}"
        p = np.asarray(pf, dtype=float).reshape(3)
        q = np.asarray(qf, dtype=float).reshape(4)
        color = self.batches.arm_color(arm)
        self._clock.stream().log(
            entity,
            rr.Transform3D(translation=p, quaternion=q),
            rr.TransformAxes3D(0.0 if quat is None else 0.08),
            rr.Points3D([[0.0, 0.0, 0.0]], radii=0.012, colors=[color], labels=[f"{arm} target"]),
        )

    def boxes(
        self, name: str, bounds: Sequence[tuple], color: int, wireframe: bool = False, static: bool = False
    ) -> None:
        """Axis-aligned boxes ``(min, max)`` at ``world/furniture/<name>`` (the desk, the cabinet, its drawers)."""
        if not self._closed:
            lo, hi = np.array([b[0] for b in bounds], float), np.array([b[1] for b in bounds], float)
            fill = rr.components.FillMode.MajorWireframe if wireframe else rr.components.FillMode.Solid
            arch = rr.Boxes3D(centers=(lo + hi) / 2, half_sizes=(hi - lo) / 2, colors=[color], fill_mode=fill)
            self._clock.stream().log(f"{WORLD}/furniture/{sanitise(name)}", arch, static=static)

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

        ``cam_pos``/``cam_quat`` (xyzw) place the optical frame (x right, y down, z forward) in the world.
        ``depth`` is in metres and is stored as uint16 millimetres (``meter=1000``). The pose and K are
        logged when they change; the images only when ``camera_frames`` keeps the frame.
        """
        if self._closed or self._out_of_room():
            return
        self._cameras.log(name, rgb, depth, K, cam_pos, cam_quat)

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

    def _send_batches(self) -> None:
        """Send every queued row: the traces' series first (they queue scalars, robot poses and
        trajectory points), the graph's colours if they changed, then the batches with the feedback
        lines."""
        self._clock.flushed = self._clock.tick
        for trace in self._traces:
            trace.flush()
        status = self._tree_status
        status.flush_graph()
        self.batches.send(status.take_feedback_chunks())

    def flush(self, wait: bool = True) -> None:
        """Send queued batches now; with ``wait``, also wait until the sinks have the data."""
        if self._closed:
            return
        self._send_batches()
        if wait:
            self._clock.rec.flush()

    def close(self) -> None:
        """Flush and finish the recording; safe to call twice, from ``finally`` or after Ctrl-C."""
        if self._closed:
            return
        self._closed = True
        rec = self._clock.rec
        # Never raise from here: close() runs in finally blocks, where a second error would hide the first.
        try:
            self._send_batches()
        except Exception as exc:
            warnings.warn(f"telemetry: could not send the last batched rows: {exc}", stacklevel=2)
        finally:
            self._tree_status.stop()
            try:
                # raises when the file writer died (a full disk, a file-size limit): the file is truncated
                rec.flush(timeout_sec=10.0)
            except Exception as exc:
                self.close_error = f"the recording {self.rrd_path or '(viewer)'} could not be finished: {exc}"
                warnings.warn(f"telemetry: {self.close_error}", stacklevel=2)
            finally:
                rec.disconnect()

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

"""``Batches``: what a recording queues as it comes and sends every ``flush_every`` ticks.

Scalars, robot joint values, object poses and end-effector points are queued (a sample equal to the
one before is dropped at once: an arm or an object at rest costs a compare) and converted and sent
together when the recorder flushes:

- scalar series (``metrics/<name>``) in Arrow record batches, one per block of ``scalar_columns`` and
  one per run of ``scalars`` mappings with the same names;
- one ``send_columns`` per robot (``world/robots/<arm>``, see ``vlinbt.telemetry.robot_model``) and per
  object entity (``world/objects/estimated`` and ``world/objects/truth``), each pose only when it moved;
- each arm's end-effector path (``world/trajectories/<arm>``) as line strips of the path so far.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import rerun as rr

from vlinbt.geometry import floats
from vlinbt.telemetry.arrow_rows import component_field, flat_array, row_chunks
from vlinbt.telemetry.blueprint import METRICS, WORLD
from vlinbt.telemetry.stream_clock import StreamClock, entity_path
from vlinbt.telemetry.tree_view import sanitise

if TYPE_CHECKING:
    from vlinbt.telemetry.robot_model import RobotModel

__all__ = ["Batches", "TRAJECTORY_MAX_POINTS"]

_ARM_COLORS = (0xFB8C00FF, 0x8E24AAFF, 0x00897BFF, 0x6D4C41FF)
_ESTIMATE_COLOR = 0xFFB300FF
_TRUTH_COLOR = 0x43A047FF
TRAJECTORY_MAX_POINTS = 5000  # points of a path sent; past it the oldest half is dropped
_MIN_STEP_M = 1e-3  # trajectory points closer than this to the previous one are dropped
_TRAJECTORY_ROW_TICKS = 30  # least ticks between two rows of a path (1 s at 30 Hz), and one a flush
_SCALARS = rr.Scalars.descriptor_scalars()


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
        out = [(tick, sim, arr[max(0, n - TRAJECTORY_MAX_POINTS) : n]) for tick, sim, n in rows]
        if len(pts) > TRAJECTORY_MAX_POINTS:  # keep the newest half
            del pts[: len(pts) - TRAJECTORY_MAX_POINTS // 2]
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


class Batches:
    """The queues of one recording (``clock``: its stream and the current time); ``send`` sends them."""

    def __init__(self, clock: StreamClock) -> None:
        self._clock = clock
        self._series_fields: dict[str, pa.Field] = {}  # each series' column, once its line is named
        self._robots: dict[str, RobotModel] = {}
        self._trajectories: dict[str, _Path] = {}  # by the arm name as given
        self._last_sent: dict[str, Any] = {}  # each object entity's (names, rounded poses) last sent
        self._quiet_labels: set[str] = set()  # entities whose labels the viewer is told not to draw
        # "estimated" / "truth" -> (tick, sim_time, poses) as given to objects(), and the last one queued
        self._pose_samples: dict[str, list[tuple[int, float | None, Mapping]]] = {
            "estimated": [],
            "truth": [],
        }
        self._last_poses: dict[str, Mapping] = {}
        self._scalar_maps: list[tuple[int, float | None, Mapping[str, float]]] = []
        # scalar_columns' blocks: (ticks, sim times (NaN: none), [(name, values)])
        self._scalar_blocks: list[tuple[np.ndarray, np.ndarray, list[tuple[str, np.ndarray]]]] = []

    @property
    def clock(self) -> StreamClock:
        """The recording's stream and the current time (``Telemetry.set_time`` sets it)."""
        return self._clock

    # ----------------------------------------------------------------------------------- scalars

    def scalars(self, values: Mapping[str, float]) -> None:
        """Queue named scalars at the current time (see ``Telemetry.scalars``)."""
        clock = self._clock
        self._scalar_maps.append((clock.tick, clock.sim, values))

    def scalar_columns(
        self,
        ticks: np.ndarray,
        sim_times: np.ndarray | None,
        columns: Mapping[str, np.ndarray | tuple[np.ndarray, np.ndarray]],
    ) -> None:
        """Queue many rows of named scalars at once: ``columns`` maps a name to one value per tick, or
        to ``(values, present)`` for a series with values at only the ticks where the mask ``present``
        is True (``values`` one per such tick); ``sim_times`` in seconds (NaN or None where there is
        none). One block is one record batch."""
        if not len(ticks):
            return
        sims = np.full(len(ticks), math.nan) if sim_times is None else np.asarray(sim_times, dtype=float)
        self._scalar_blocks.append((np.asarray(ticks, dtype=np.int64), sims, list(columns.items())))

    def _field_of(self, name: str) -> pa.Field:
        field = self._series_fields.get(name)
        if field is None:
            path = entity_path(METRICS, name)
            field = self._series_fields[name] = component_field(path, _SCALARS, pa.float64())
            self._clock.rec.log(path, rr.SeriesLines(names=[name]), static=True)
        return field

    def _scalar_chunks(self) -> list:
        """Queued scalars as chunks to be sent: each block of ``scalar_columns`` in one record batch, and
        each run of ``scalars`` mappings with the same names in one (a column a name)."""
        chunks: list = []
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

    # ------------------------------------------------------------------------------------ robots

    def robot(
        self,
        arm: str,
        client: int,
        body: int,
        urdf: Path | None = None,
        joints: Sequence[float] | None = None,
        base: tuple | None = None,
    ) -> None:
        """Queue a robot's joint values at the current time; the first call logs its meshes and shows
        it at once (see ``Telemetry.robot``)."""
        clock = self._clock
        model = self._robots.get(arm)
        first = model is None
        if model is None:
            # Imported here: importing pybullet prints a banner on stdout, which JSON-printing tools
            # that import telemetry but draw no robot should not get.
            from vlinbt.telemetry.robot_model import RobotModel

            model = self._robots[arm] = RobotModel.load(clock.rec, sanitise(arm), client, body, WORLD, urdf)
        model.sample(clock.tick, clock.sim, joints, base)
        if first:
            model.flush(clock.rec)  # show the arm at once, not a flush period later

    def robot_samples(
        self, arm: str, ticks: np.ndarray, sim_times: np.ndarray | None, joints: np.ndarray, bases: np.ndarray
    ) -> None:
        """Queue S poses of an arm ``robot`` has drawn: ``joints`` (S, moving joints), ``bases`` (S, 7)
        as position and quaternion xyzw, taken at ``ticks`` and ``sim_times``; kept as given."""
        self._robots[arm].sample_block(ticks, sim_times, joints, bases)

    # ----------------------------------------------------------------------------------- objects

    def objects(self, estimates: Mapping[str, tuple], truth: Mapping[str, tuple] | None) -> None:
        """Queue estimated and true object poses at the current time (see ``Telemetry.objects``)."""
        clock = self._clock
        # A sample exactly like the last one queued adds nothing: most are, between camera frames.
        for kind, poses in (("estimated", estimates), ("truth", truth)):
            if poses is not None and not _equal(poses, self._last_poses.get(kind)):
                self._last_poses[kind] = poses
                self._pose_samples[kind].append((clock.tick, clock.sim, poses))

    def _send_objects(self, rec: rr.RecordingStream) -> None:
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
        sent = self._last_sent.get(entity)  # (names, rounded poses) of the last sample sent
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
        self._last_sent[entity] = sent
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

    # ------------------------------------------------------------------------------ trajectories

    def trajectory_points(
        self, arm: str, points: np.ndarray, ticks: np.ndarray, sim_times: np.ndarray | None
    ) -> None:
        """Extend an arm's end-effector path by many points ((S, 3), in order, taken at ``ticks`` and
        ``sim_times``: s, NaN or None for none). Exact repeats of the point before are dropped at once;
        the rest are thinned when sent."""
        if not len(points):
            return
        path = self._trajectories.get(arm)
        if path is None:
            path = self._trajectories[arm] = _Path()
        new = np.ones(len(points), dtype=bool)
        new[1:] = (points[1:] != points[:-1]).any(axis=1)
        pts = points[new].tolist()
        tick_list = np.asarray(ticks, dtype=np.int64)[new].tolist()
        sim_list = (
            [None] * len(pts) if sim_times is None else np.asarray(sim_times, dtype=float)[new].tolist()
        )
        times = [(t, None if s != s else s) for t, s in zip(tick_list, sim_list)]  # NaN: no sim time
        if pts and pts[0] == path.last_sample:
            del pts[0], times[0]
        if pts:
            path.last_sample = pts[-1]
            path.samples.extend(pts)
            path.times.extend(times)

    def _send_trajectories(self, rec: rr.RecordingStream) -> None:
        for arm in sorted(self._trajectories):
            rows = self._trajectories[arm].take_samples()
            if not rows:
                continue
            name = sanitise(arm)
            entity = f"{WORLD}/trajectories/{name}"
            if entity not in self._quiet_labels:  # how the path looks, once
                self._quiet_labels.add(entity)
                style = rr.LineStrips3D.from_fields(
                    radii=[0.003], colors=[self.arm_color(name)], labels=[name], show_labels=False
                )
                rec.log(entity, style, static=True)
            indexes = [rr.TimeColumn("tick", sequence=[r[0] for r in rows])]
            if all(r[1] is not None for r in rows):
                indexes.append(rr.TimeColumn("sim_time", duration=[r[1] for r in rows]))
            columns = rr.LineStrips3D.columns(strips=[r[2] for r in rows]).partition([1] * len(rows))
            rec.send_columns(entity, indexes=indexes, columns=columns)

    def arm_color(self, arm: str) -> int:
        """The colour of ``arm`` (sanitised) among the arms drawn or traced so far."""
        keys = sorted({sanitise(k) for k in (*self._robots, *self._trajectories)} | {arm})
        return _ARM_COLORS[keys.index(arm) % len(_ARM_COLORS)]

    # -------------------------------------------------------------------------------------- send

    def send(self, extra_chunks: list) -> None:
        """Send every queued row: the scalar record batches with ``extra_chunks`` in one ``send_chunks``,
        then the robots, the objects and the trajectories."""
        rec = self._clock.rec  # its clock is set (by StreamClock.stream) only for what is logged row by row
        chunks = self._scalar_chunks() + extra_chunks
        if chunks:
            rec.send_chunks(chunks)
        for model in self._robots.values():
            model.flush(rec)
        self._send_objects(rec)
        self._send_trajectories(rec)

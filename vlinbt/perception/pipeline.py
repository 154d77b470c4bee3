"""The perception pipeline the executor runs: render the cameras that are due -> detect -> localise -> track.

``Perception`` sees the world only through the ``Cameras`` face (frames and calibration) and the static
prior in ``PerceptionConfig``. Its readers (leaves, guards, the scene description the planner gets) use
it through the ``vlinbt.ports.PerceptionView`` port: the current estimates (``estimate``, ``pose``,
``drawer``), containment (``seen_in``), change events (``events_since``), the tracked names (``names``)
and ``revision``.

``revision`` counts changes to what perception knows (a processed frame, a track going stale); consumers
that poll every control tick (the guards) compare it to skip re-reading estimates between camera frames.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from vlinbt.furniture import Furniture
from vlinbt.perception.association import Fragment, assign_fragments
from vlinbt.perception.attention import worth_a_look
from vlinbt.perception.config import PerceptionConfig
from vlinbt.perception.detection import HANDLE_LABEL, Detector, make_detector
from vlinbt.perception.grasp import drawer_poses, top_down_grasp
from vlinbt.perception.localisation import (
    ObjectMeasurement,
    backproject,
    handle_bay,
    measure_handle,
    measure_object,
    valid_depth,
    wrap_yaw,
)
from vlinbt.perception.relations import relations
from vlinbt.perception.tracking import (
    ChangeEvent,
    DrawerEstimate,
    DrawerTrack,
    EventLog,
    ObjectEstimate,
    ObjectTrack,
)
from vlinbt.sim.camera import CameraFrame

__all__ = ["Perception", "FrameTiming"]

# A frame looked at an object's estimate when the estimate projects this share of the image size inside
# the border, at least this far from the lens, with nothing nearer than OBSTRUCTED_M in front of its top.
LOOK_MARGIN = 0.1
MIN_LOOK_DEPTH_M = 0.25
OBSTRUCTED_M = 0.03


@dataclass
class FrameTiming:
    """Wall-clock cost of one frame: rendering (the simulator's) and processing (perception's)."""

    camera: str
    stamp: float
    render_ms: float
    process_ms: float


class Perception:
    """Finds the configured objects and drawers in camera frames and keeps their estimates current."""

    def __init__(
        self,
        cameras,
        config: PerceptionConfig,
        detector: Detector | None = None,
    ):
        self.cameras = cameras
        self.config = config
        self.detector = detector or make_detector(config.detector, config.catalogue)
        self.camera_names = list(config.cameras if config.cameras is not None else cameras.names)
        self._period = {
            n: 1.0 / float(config.camera_rates_hz.get(n, cameras.spec(n).rate_hz)) for n in self.camera_names
        }
        self._next_due = dict.fromkeys(self.camera_names, -np.inf)
        self._first_due = -np.inf  # the earliest of them
        self._expire_at = -np.inf  # no visible track goes stale before this time
        self._wrist = {n for n in self.camera_names if cameras.spec(n).mount is not None}
        self.skipped = dict.fromkeys(self.camera_names, 0)  # due wrist frames not rendered (nothing to show)
        cat = config.catalogue
        self.tracks = {
            name: ObjectTrack(name, cls, cat[cls].symmetry_deg) for name, cls in config.objects.items()
        }
        self.drawer_tracks = {name: DrawerTrack(name) for name in config.furniture.drawers}
        # the furniture map's handles, for a wrist camera to look at a drawer no frame has shown yet
        self._closed_handles = {d: c.handle_position(d) for c in config.furniture.cabinets for d in c.drawers}
        self.events = EventLog(keep=config.max_events)
        self.timings: deque[FrameTiming] = deque(maxlen=2000)
        self.now = 0.0
        self.revision = 0
        self._snapshots: dict[tuple[str, str], tuple[tuple[int, float], object]] = {}
        self._drawer_parts: dict[str, tuple] = {}  # drawer -> (its measurement, cabinet, grasp, floor)
        # what the detector looks for: the classes, and the objects with a look of their own by name
        own = cat.instances
        shared = {c for n, c in config.objects.items() if n not in own}
        self._labels = sorted(shared) + sorted(n for n in config.objects if n in own) + [HANDLE_LABEL]
        # per object: the time of the first frame since its last sighting that should have shown it
        self._missed_since: dict[str, float] = {}

    # ------------------------------------------------------------------ public API
    @property
    def names(self) -> list[str]:
        """The objects perception tracks (the scenario's objects, in its order)."""
        return list(self.tracks)

    @property
    def furniture(self) -> Furniture:
        """The furniture map (each cabinet's geometry, the desk's regions) perception measures drawers
        against."""
        return self.config.furniture

    def update(self, sim_time: float) -> list[CameraFrame]:
        """Render the cameras that are due at ``sim_time`` (a wrist camera only with something known in
        view, see ``PerceptionConfig.wrist_on_demand``), process their frames and age the tracks."""
        self.now = float(sim_time)
        if sim_time + 1e-6 < self._first_due and self.now < self._expire_at - 1e-9:
            return []  # most control ticks: no camera due, no track going stale
        frames = []
        for name in self.camera_names:
            # 1 us slack: sim time is a float sum of physics steps
            if sim_time + 1e-6 < self._next_due[name]:
                continue
            period = self._period[name]
            due = self._next_due[name] + period
            # keep a steady cadence; after a gap (or at the start) restart it from now
            self._next_due[name] = due if due > sim_time + 1e-6 else sim_time + period
            if self.config.wrist_on_demand and name in self._wrist and not worth_a_look(self, name):
                self.skipped[name] += 1
                continue
            t0 = time.perf_counter()
            if self.detector.needs_segmentation:
                frame = self.cameras.render(name, with_segmentation=True)
            else:
                frame = self.cameras.render(name)
            t1 = time.perf_counter()
            self.process(frame)
            t2 = time.perf_counter()
            self.timings.append(FrameTiming(name, frame.time_s, 1e3 * (t1 - t0), 1e3 * (t2 - t1)))
            frames.append(frame)
        self._first_due = min(self._next_due.values(), default=np.inf)
        self._expire(self.now)
        return frames

    def closed_handle(self, drawer: str) -> np.ndarray:
        """Where the furniture map has ``drawer``'s handle with the drawer closed (world frame)."""
        return self._closed_handles[drawer]

    def estimate(self, name: str) -> ObjectEstimate | None:
        """The current estimate of an object, or None if it has never been seen."""
        track = self.tracks.get(name)
        if track is None or track.position is None:
            return None
        return self._cached(("object", name), track, self._snapshot)

    def pose(self, name: str) -> tuple[np.ndarray, float] | None:
        """Just the estimated position and yaw of an object (no relations, no confidence): for displays
        that poll often. None if it has never been seen."""
        track = self.tracks.get(name)
        if track is None or track.position is None:
            return None
        return track.position, track.yaw

    def drawer(self, name: str) -> DrawerEstimate | None:
        """The perceived state of a drawer, or None if its handle has never been seen."""
        track = self.drawer_tracks.get(name)
        if track is None or track.handle_position is None:
            return None
        return self._cached(("drawer", name), track, self._drawer_snapshot)

    def _cached(self, key, track, make):
        # A snapshot depends on the tracks (they change only with ``revision``) and on ``now`` (its
        # confidence ages): within one update the guard, the leaf and the executor share one (frozen) copy.
        stamp = (self.revision, self.now)
        hit = self._snapshots.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
        snap = make(track)
        self._snapshots[key] = (stamp, snap)
        return snap

    def events_since(self, event_id: int) -> list[ChangeEvent]:
        """Change events newer than ``event_id`` (0 gives every one still kept)."""
        return self.events.since(event_id)

    def seen_in(self, item: str, container: str) -> bool | None:
        """Whether ``item`` is seen in ``container`` (a drawer or the box): True, False, or None while it
        cannot be told (the drawer has not been seen open far enough, for long enough)."""
        est = self.estimate(item)
        if container in self.drawer_tracks:
            d = self.drawer(container)
            if est is not None and est.visible:
                if est.inside == container:
                    return True
                if est.inside is not None or est.on is not None:
                    return False  # seen somewhere else
            if d is None or not d.visible:
                return None
            if (
                d.opening >= self.config.inspect_min_opening_m
                and d.open_frames >= self.config.inspect_min_frames
            ):
                return False
            return None
        box = self.estimate(container)
        if box is None or not box.visible:
            return None
        if est is not None and est.visible:
            return est.inside == container
        return None

    def unseen_in_view_s(self, name: str) -> float:
        """Seconds since a camera frame first looked, unobstructed, at where the object is estimated and
        did not see it, when no frame has seen it since; 0.0 otherwise (seen since, never looked at,
        never seen). A hand or a drawer's wall in front of the estimate is no look."""
        t = self._missed_since.get(name)
        track = self.tracks.get(name)
        if t is None or track is None or track.last_seen >= t:
            return 0.0
        return max(0.0, self.now - t)

    # ------------------------------------------------------------------ processing
    def process(self, frame: CameraFrame) -> None:
        """Detect, localise and track in one frame (public so recorded or doctored frames can be fed)."""
        self.revision += 1
        self._expire_at = -np.inf  # a track seen again may go stale sooner than the ones before
        self._process(frame)
        self._note_misses(frame)

    def _note_misses(self, frame: CameraFrame) -> None:
        """Remember, per object this frame did not see, whether it should have: the estimate projects well
        inside the image, far enough from the lens, and the depth there is not nearer than the estimate."""
        h, w = frame.depth.shape
        for name, track in self.tracks.items():
            if track.position is None or track.last_seen >= frame.time_s:
                continue
            pc = frame.cam_rot.T @ (track.position - frame.cam_pos)
            if pc[2] < MIN_LOOK_DEPTH_M:
                continue
            u, v = (frame.K @ pc)[:2] / pc[2]
            if not (
                LOOK_MARGIN * w <= u < (1 - LOOK_MARGIN) * w and LOOK_MARGIN * h <= v < (1 - LOOK_MARGIN) * h
            ):
                continue
            d = float(frame.depth[int(v), int(u)])
            top = self.config.catalogue[track.cls].size[2] / 2  # the estimate is the object's middle
            if d <= 0.0 or d < pc[2] - top - OBSTRUCTED_M:
                continue  # something stands in front of where it was: no look
            since = self._missed_since.get(name)
            if since is None or since <= track.last_seen:
                self._missed_since[name] = frame.time_s

    def _process(self, frame: CameraFrame) -> None:
        dets = self.detector.detect(frame, self._labels)
        valid = valid_depth(frame)
        h, w = frame.depth.shape
        by_label: dict[str, list[Fragment]] = {}
        for det in dets:
            pts = backproject(frame, det.mask, valid, det.box)
            if len(pts) < 3:
                continue
            u0, v0, u1, v1 = det.box
            complete = u0 > 0 and v0 > 0 and u1 < w and v1 < h
            by_label.setdefault(det.label, []).append(Fragment(det, pts, complete))
        self._process_handles(by_label.pop(HANDLE_LABEL, []), frame)
        for cls, frags in by_label.items():
            self._process_class(cls, frags, frame, valid)

    def _process_handles(self, frags: list[Fragment], frame: CameraFrame) -> None:
        """Green fragments grouped by the drawer bay they lie in front of (of whichever cabinet), each
        group measured as that drawer's handle."""
        furniture = self.config.furniture
        per_bay: dict[str, list[np.ndarray]] = {}
        for f in frags:
            centre = np.median(f.points, axis=0)
            bays = [b for b in (handle_bay(c, centre) for c in furniture.cabinets) if b is not None]
            if bays:
                per_bay.setdefault(min(bays, key=lambda b: b[1])[0], []).append(f.points)
        for name, pts in per_bay.items():
            m = measure_handle(np.concatenate(pts), furniture.cabinet_of(name), frame.camera)
            if m is None or m.name != name:
                continue
            track = self.drawer_tracks[name]
            track.update(
                m, frame.time_s, self.config.smoothing, self.config.jump_m, self.config.inspect_min_opening_m
            )
            self._drawer_events(track, frame.time_s)

    def _process_class(self, cls: str, frags: list[Fragment], frame: CameraFrame, valid: np.ndarray) -> None:
        cfg = self.config
        model = cfg.catalogue[cls]
        # points far below the desk or far above the workspace are not an object
        frags = [f for f in frags if cfg.desk_z - 0.03 <= float(np.median(f.points[:, 2])) <= 1.0]
        names = [n for n, c in cfg.objects.items() if c == cls]
        if not frags or not names:
            return
        assigned = assign_fragments(names, frags, model, self.tracks, set(cfg.catalogue.instances))
        for name, cluster in assigned.items():
            track = self.tracks[name]
            fresh = track.position is not None and frame.time_s - track.last_seen <= cfg.stale_after_s
            prior_xy = track.position[:2] if fresh else None
            prior_yaw = track.yaw if fresh else None
            m = measure_object(
                frame,
                cluster.points,
                model,
                cluster.complete,
                prior_xy,
                prior_yaw,
                mask=cluster.mask,
                valid=valid,
            )
            if m is None or not self._plausible(m, fresh):
                continue
            track.update(m, frame.time_s, cfg.smoothing, cfg.jump_m)
            self._object_events(track, frame.time_s)

    def _plausible(self, m: ObjectMeasurement, has_prior: bool) -> bool:
        """A small fragment pins an object down only next to a recent estimate; alone it must show a
        good part of the object (else a sliver's centre would be reported as the object's)."""
        if m.top_z < self.config.desk_z - 0.01:
            return False
        if has_prior:
            return m.quality >= 0.2
        return m.quality >= 0.4 and m.area_share >= 0.3

    # ------------------------------------------------------------------ events and staleness
    def _object_events(self, track: ObjectTrack, stamp: float) -> None:
        cfg = self.config
        if track.reported_position is None:
            self.events.emit(track.name, "appeared", stamp, track.position)
        else:
            dist = float(np.linalg.norm(track.position - track.reported_position))
            dyaw = abs(wrap_yaw(track.yaw - track.reported_yaw, track.symmetry_deg))
            if dist <= cfg.change_threshold_m and np.rad2deg(dyaw) <= cfg.change_threshold_yaw_deg:
                return
            self.events.emit(track.name, "moved", stamp, track.position, track.reported_position, dist, dyaw)
        track.reported_position = track.position.copy()
        track.reported_yaw = track.yaw

    def _drawer_events(self, track: DrawerTrack, stamp: float) -> None:
        cfg = self.config
        prev = track.reported_opening
        if prev is not None and abs(track.opening - prev) <= cfg.drawer_change_m:
            return
        was_open = prev is not None and prev >= cfg.open_threshold_m
        now_open = track.opening >= cfg.open_threshold_m
        kind = "opened" if now_open and not was_open else "closed" if was_open and not now_open else "moved"
        if prev is None and not now_open:
            kind = "appeared"
        self.events.emit(
            track.name, kind, stamp, track.handle_position, None, abs(track.opening - (prev or 0.0))
        )
        track.reported_opening = track.opening

    def _expire(self, now: float) -> None:
        stale = self.config.stale_after_s
        if now < self._expire_at - 1e-9:
            return
        for track in self.tracks.values():
            if track.visible and now - track.last_seen > stale:
                self.revision += 1
                track.visible = False
                self.events.emit(track.name, "lost", now, track.position)
                track.reported_position = None  # seen again -> "appeared"
        for d in self.drawer_tracks.values():
            if d.visible and now - d.last_seen > stale:
                self.revision += 1
                d.visible = False
                d.open_frames = 0
        seen = [t.last_seen for t in (*self.tracks.values(), *self.drawer_tracks.values()) if t.visible]
        self._expire_at = min(seen, default=np.inf) + stale

    # ------------------------------------------------------------------ snapshots and relations
    def _confidence(self, quality: float, last_seen: float) -> float:
        age = max(0.0, self.now - last_seen)
        # plain floats: np.clip on a scalar costs microseconds, and this runs at every snapshot
        return min(max(float(quality), 0.0), 1.0) * max(0.0, 1.0 - age / (2 * self.config.stale_after_s))

    def _snapshot(self, track: ObjectTrack) -> ObjectEstimate:
        model = self.config.catalogue[track.cls]
        size = np.array(model.size, float)
        inside, on = relations(track, self.config, self.drawer_tracks, self.tracks)
        return ObjectEstimate(
            name=track.name,
            cls=track.cls,
            position=track.position.copy(),
            yaw=track.yaw,
            size=size,
            grasp=top_down_grasp(track.position, track.yaw, size),
            stamp=track.last_seen,
            confidence=self._confidence(track.quality, track.last_seen),
            visible=track.visible and self.now - track.last_seen <= self.config.stale_after_s,
            inside=inside,
            on=on,
            camera=track.camera,
        )

    def _drawer_snapshot(self, track: DrawerTrack) -> DrawerEstimate:
        # the grasp and the floor change only with a measurement of this drawer (its stamp, its opening):
        # most snapshots (another camera's frame, the confidence aging) reuse them, read-only
        key = (track.last_seen, float(track.opening))
        hit = self._drawer_parts.get(track.name)
        if hit is None or hit[0] != key:
            cab = self.config.furniture.cabinet_of(track.name)
            poses = drawer_poses(cab, track.opening, track.handle_position, self.config.open_threshold_m)
            hit = self._drawer_parts[track.name] = (key, cab, *poses)
        _, cab, grasp, interior = hit
        return DrawerEstimate(
            name=track.name,
            opening=float(track.opening),
            is_open=bool(track.opening >= self.config.open_threshold_m),
            handle_position=track.handle_position.copy(),
            handle_grasp=grasp,
            interior_center=interior,
            floor_z=cab.floor_z,
            stamp=track.last_seen,
            confidence=self._confidence(1.0, track.last_seen),
            visible=track.visible and self.now - track.last_seen <= self.config.stale_after_s,
            open_frames=track.open_frames,
        )

"""Tracking: per object and drawer a smoothed estimate with time stamp, confidence and visibility, and
change events when something moved more than a threshold from where it was last reported.

Estimates handed out (``ObjectEstimate``, ``DrawerEstimate``) are frozen snapshots; the tracks that
produce them are internal and keep changing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vlinbt.perception.grasp import GraspPose
from vlinbt.perception.localisation import DrawerMeasurement, ObjectMeasurement, wrap_yaw

__all__ = ["ObjectEstimate", "DrawerEstimate", "ChangeEvent", "ObjectTrack", "DrawerTrack", "EventLog"]


@dataclass(frozen=True)
class ObjectEstimate:
    """What perception believes about one object.

    position: centre of its bounding box (world, m); yaw: long-axis direction (rad); size: (long, short,
    height); grasp: a top-down grasp; stamp: sim time it was last seen; confidence 0..1 (falls with age);
    visible: seen within the stale timeout; inside: drawer or box it is seen in; on: surface it rests on
    ("desk", "mouse_pad") or None (held, in a container, unknown); camera: last camera that saw it.
    """

    name: str
    cls: str
    position: np.ndarray
    yaw: float
    size: np.ndarray
    grasp: GraspPose
    stamp: float
    confidence: float
    visible: bool
    inside: str | None = None
    on: str | None = None
    camera: str = ""


@dataclass(frozen=True)
class DrawerEstimate:
    """A drawer's perceived state.

    opening: how far it is out (m, 0 = closed); handle_position: the pull tab's cross-bar centre;
    handle_grasp: a top-down grasp on the tab's stem; interior_center: centre of the part of the drawer's
    floor that is out of the cabinet (where to put things; None when closed); floor_z: its floor's top;
    open_frames: consecutive frames it was seen out at least ``inspect_min_opening_m``.
    """

    name: str
    opening: float
    is_open: bool
    handle_position: np.ndarray
    handle_grasp: GraspPose
    interior_center: np.ndarray | None
    floor_z: float
    stamp: float
    confidence: float
    visible: bool
    open_frames: int = 0


@dataclass(frozen=True)
class ChangeEvent:
    """Something changed: ``kind`` is "appeared", "moved", "lost" (objects) or "opened", "closed",
    "moved" (drawers, opening change). ``id`` increases monotonically."""

    id: int
    name: str
    kind: str
    stamp: float
    position: np.ndarray | None
    previous: np.ndarray | None
    distance: float = 0.0
    yaw_change: float = 0.0


@dataclass
class EventLog:
    """Numbered change events, the most recent ``keep`` kept."""

    keep: int = 64
    next_id: int = 1
    events: list[ChangeEvent] = field(default_factory=list)

    def emit(self, name: str, kind: str, stamp: float, position=None, previous=None, distance=0.0, dyaw=0.0):
        ev = ChangeEvent(
            self.next_id,
            name,
            kind,
            stamp,
            None if position is None else np.array(position, float),
            None if previous is None else np.array(previous, float),
            float(distance),
            float(dyaw),
        )
        self.next_id += 1
        self.events.append(ev)
        del self.events[: -self.keep]
        return ev

    def since(self, event_id: int) -> list[ChangeEvent]:
        return [e for e in self.events if e.id > event_id]

    @property
    def last_id(self) -> int:
        return self.next_id - 1


@dataclass
class ObjectTrack:
    """Running estimate of one object."""

    name: str
    cls: str
    symmetry_deg: float
    position: np.ndarray | None = None
    yaw: float = 0.0
    size: np.ndarray | None = None
    top_z: float = 0.0
    last_seen: float = -np.inf
    quality: float = 0.0
    camera: str = ""
    reported_position: np.ndarray | None = None
    reported_yaw: float = 0.0
    visible: bool = False
    doubts: int = 0  # consecutive partial views that disagreed with the estimate

    def update(self, m: ObjectMeasurement, stamp: float, smoothing: float, jump_m: float) -> None:
        """Fold a measurement in: small differences are smoothed (render noise), big ones replace.

        A partial view (occluded, cut by the border) that disagrees with a recent estimate is believed
        only when the next one disagrees too: one badly fitted fragment must not move the object."""
        partial = m.quality < 0.85 or not m.complete
        far = self.position is not None and np.linalg.norm(m.position - self.position) > jump_m
        recent = stamp - self.last_seen <= 0.5
        if far and partial and recent and self.doubts == 0:
            self.doubts += 1
            self.last_seen = stamp
            self.visible = True
            return
        self.doubts = 0
        if self.position is None or far:
            self.position = m.position.copy()
            self.yaw = m.yaw
        else:
            # a partial view pins the pose less well: trust it less
            a = smoothing * (0.5 if partial else 1.0)
            self.position = (1 - a) * self.position + a * m.position
            dyaw = wrap_yaw(m.yaw - self.yaw, self.symmetry_deg)
            self.yaw = wrap_yaw(self.yaw + a * dyaw, self.symmetry_deg)
        self.size = m.size.copy()
        self.top_z = float(self.position[2] + m.size[2] / 2)
        self.last_seen = stamp
        self.quality = m.quality
        self.camera = m.camera
        self.visible = True


@dataclass
class DrawerTrack:
    """Running estimate of one drawer."""

    name: str
    opening: float = 0.0
    handle_position: np.ndarray | None = None
    last_seen: float = -np.inf
    reported_opening: float | None = None
    open_frames: int = 0
    visible: bool = False

    def update(self, m: DrawerMeasurement, stamp: float, smoothing: float, jump_m: float, inspect_min: float):
        if self.handle_position is None or abs(m.opening - self.opening) > jump_m:
            self.opening = m.opening
            self.handle_position = m.handle_position.copy()
        else:
            self.opening = (1 - smoothing) * self.opening + smoothing * m.opening
            self.handle_position = (1 - smoothing) * self.handle_position + smoothing * m.handle_position
        self.open_frames = self.open_frames + 1 if m.opening >= inspect_min else 0
        self.last_seen = stamp
        self.visible = True

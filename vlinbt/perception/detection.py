"""Detectors: an RGB-D frame and the labels wanted -> 2D detections (label, score, box, mask).

Detectors are registered by name (``DETECTORS``) so another one — an open-vocabulary model such as
GroundingDINO that a user installs — plugs in with ``register_detector("grounding_dino")`` on a factory
``(catalogue, **kwargs) -> Detector`` and ``PerceptionConfig(detector="grounding_dino")``.

- ``colour`` (default): classical OpenCV colour/shape models from the catalogue. Uses RGB and depth only.
  A label is a class, or the name of an object that looks unlike its class (``Catalogue.instances``):
  its detections carry that name as ``instance``, so it keeps its identity.
- ``segmentation_oracle``: reads the simulator's segmentation buffer; it needs body ids, which only the
  bench hands it. For ablations (what would a perfect detector give?), never the default.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from vlinbt.errors import ConfigError
from vlinbt.perception.catalogue import Catalogue
from vlinbt.sim.camera import CameraFrame

__all__ = [
    "HANDLE_LABEL",
    "Detection",
    "Detector",
    "ColourDetector",
    "SegmentationOracleDetector",
    "DETECTORS",
    "register_detector",
    "make_detector",
]

HANDLE_LABEL = "drawer_handle"


@dataclass
class Detection:
    """One image region believed to show (part of) an object of class ``label``.

    score:    how sure the detector is (0..1).
    box:      (u0, v0, u1, v1) pixel bounds, u1/v1 exclusive.
    mask:     (H, W) bool.
    instance: the object's name when the detector knows it (the oracle does), else None.
    """

    label: str
    score: float
    box: tuple[int, int, int, int]
    mask: np.ndarray
    instance: str | None = None

    @property
    def area(self) -> int:
        return int(self.mask.sum())


class Detector(Protocol):
    """What the pipeline calls. ``needs_segmentation``: render frames with the segmentation buffer."""

    needs_segmentation: bool

    def detect(self, frame: CameraFrame, labels: Sequence[str]) -> list[Detection]: ...


DetectorFactory = Callable[..., Detector]
DETECTORS: dict[str, DetectorFactory] = {}


def register_detector(name: str) -> Callable[[DetectorFactory], DetectorFactory]:
    """Register a detector factory ``(catalogue, **kwargs) -> Detector`` under ``name``."""

    def deco(factory: DetectorFactory) -> DetectorFactory:
        DETECTORS[name] = factory
        return factory

    return deco


def make_detector(name: str, catalogue: Catalogue, **kwargs) -> Detector:
    """Build the detector registered as ``name``."""
    if name not in DETECTORS:
        raise ConfigError(
            f"perception.detector: unknown detector {name!r} (registered: {', '.join(sorted(DETECTORS))}; "
            "an installed one registers itself with vlinbt.perception.detection.register_detector)"
        )
    return DETECTORS[name](catalogue, **kwargs)


def _valid_frame(frame: CameraFrame) -> bool:
    """A blank (dropped) frame or one without any depth carries nothing to detect."""
    return frame.rgb.size > 0 and bool(frame.rgb.any()) and bool(np.isfinite(frame.depth).any())


@register_detector("colour")
class ColourDetector:
    """Classical detector: per label (a class, or an object with a look of its own) an HSV window from the
    catalogue, then connected components.

    Each connected blob of a class's colour is one detection; fragments of one object cut apart by an
    occluder come out as several, which the pipeline groups in 3D. Blobs smaller than ``min_area`` pixels
    are dropped (stray edge pixels).
    """

    needs_segmentation = False

    def __init__(self, catalogue: Catalogue, min_area: int = 6):
        self.catalogue = catalogue
        self.min_area = min_area

    def detect(self, frame: CameraFrame, labels: Sequence[str]) -> list[Detection]:
        if not _valid_frame(frame):
            return []
        hsv = cv2.cvtColor(np.ascontiguousarray(frame.rgb), cv2.COLOR_RGB2HSV)
        out: list[Detection] = []
        for label in labels:
            model = self.catalogue.handle if label == HANDLE_LABEL else self.catalogue.colour(label)
            own = self.catalogue.instances.get(label)
            cls, instance = (own.name, label) if own is not None else (label, None)
            mask = model.mask(hsv)
            # label blobs only inside the bounding rectangle of the matches: masks are sparse
            x0, y0, rw, rh = cv2.boundingRect(mask)
            if rw == 0 or rh == 0:
                continue
            n, lab, stats, _ = cv2.connectedComponentsWithStats(
                mask[y0 : y0 + rh, x0 : x0 + rw], connectivity=8
            )
            for i in range(1, n):
                x, y, w, h, area = (int(v) for v in stats[i])
                if area < self.min_area:
                    continue
                # score: how much of its bounding box the blob fills (a box-shaped object fills most of it)
                score = float(min(1.0, 0.5 + area / max(1, w * h) / 2))
                full = np.zeros(mask.shape, dtype=bool)
                full[y0 + y : y0 + y + h, x0 + x : x0 + x + w] = lab[y : y + h, x : x + w] == i
                out.append(Detection(cls, score, (x0 + x, y0 + y, x0 + x + w, y0 + y + h), full, instance))
        return out


@register_detector("segmentation_oracle")
class SegmentationOracleDetector:
    """Ablation only: masks straight from the simulator's segmentation buffer.

    ``body_ids`` maps object names to simulator body ids and ``classes`` names to catalogue classes; the
    bench provides both (the pipeline never sees body ids). Drawer handles are found by colour, as in
    the default detector, since the buffer does not tell a handle link from the drawer it belongs to.
    """

    needs_segmentation = True

    def __init__(
        self, catalogue: Catalogue, body_ids: dict[str, int], classes: dict[str, str], min_area: int = 6
    ):
        self.catalogue = catalogue
        self.body_ids = dict(body_ids)
        self.classes = dict(classes)
        self._colour = ColourDetector(catalogue, min_area)
        self.min_area = min_area

    def detect(self, frame: CameraFrame, labels: Sequence[str]) -> list[Detection]:
        if frame.segmentation is None:
            raise ConfigError("segmentation_oracle: frames must be rendered with the segmentation buffer")
        if not _valid_frame(frame):
            return []
        body = frame.segmentation & ((1 << 24) - 1)
        body[frame.segmentation < 0] = -1
        out = []
        for name, bid in self.body_ids.items():
            cls = self.classes.get(name)
            if cls not in labels and name not in labels:
                continue
            mask = body == bid
            if mask.sum() < self.min_area:
                continue
            vs, us = np.nonzero(mask)
            out.append(
                Detection(
                    cls, 1.0, (int(us.min()), int(vs.min()), int(us.max()) + 1, int(vs.max()) + 1), mask, name
                )
            )
        if HANDLE_LABEL in labels:
            out += self._colour.detect(frame, [HANDLE_LABEL])
        return out

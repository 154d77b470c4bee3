"""Perception (paper IV-A): find the objects in RGB-D frames, locate them in 3D through the calibrated
cameras, estimate grasp poses and report changes as numbered events so the behaviour tree can react.

Only camera frames (``World.cameras``) and static prior knowledge (``PerceptionConfig``: the catalogue and
the furniture map) go in; simulator ground truth never does. The behaviour tree reads ``Perception``
through the ``vlinbt.ports.PerceptionView`` port.
"""

from vlinbt.perception.catalogue import Catalogue, ClassModel, load_catalogue
from vlinbt.perception.config import PerceptionConfig
from vlinbt.perception.detection import (
    DETECTORS,
    ColourDetector,
    Detection,
    Detector,
    SegmentationOracleDetector,
    make_detector,
    register_detector,
)
from vlinbt.perception.grasp import GRIPPER_MAX_OPENING, GraspPose, handle_grasp, top_down_grasp
from vlinbt.perception.pipeline import FrameTiming, Perception
from vlinbt.perception.tracking import ChangeEvent, DrawerEstimate, ObjectEstimate

__all__ = [
    "Perception",
    "PerceptionConfig",
    "Catalogue",
    "ClassModel",
    "load_catalogue",
    "ObjectEstimate",
    "DrawerEstimate",
    "ChangeEvent",
    "GraspPose",
    "GRIPPER_MAX_OPENING",
    "top_down_grasp",
    "handle_grasp",
    "Detection",
    "Detector",
    "ColourDetector",
    "SegmentationOracleDetector",
    "DETECTORS",
    "register_detector",
    "make_detector",
    "FrameTiming",
]

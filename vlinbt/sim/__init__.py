"""The simulated office (PyBullet): robots, desk, cabinets of drawers (built from ``vlinbt.furniture``), objects, cameras, disturbances."""

from vlinbt.sim.camera import CameraFrame, CameraSpec
from vlinbt.sim.world import (
    ArmConfig,
    CameraFaults,
    Disturbance,
    GroundTruth,
    ObjectPlacement,
    World,
    WorldConfig,
)

__all__ = [
    "ArmConfig",
    "CameraFaults",
    "CameraFrame",
    "CameraSpec",
    "Disturbance",
    "GroundTruth",
    "ObjectPlacement",
    "World",
    "WorldConfig",
]

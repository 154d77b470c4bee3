"""py_trees leaves and guards for vlinbt, and the public registry for custom leaves."""

from vlinbt.behaviours import templates  # noqa: F401  (registers Pick, Place, PutIn, OpenDrawer, CloseDrawer)
from vlinbt.behaviours.context import Failure, FailureReason, Grip, RunContext, RunStats
from vlinbt.behaviours.guards import TargetGuard
from vlinbt.behaviours.leaves import (
    CheckDrawer,
    CheckGrasp,
    Gripper,
    Inspect,
    PullDrawer,
    Reach,
    VlinbtBehaviour,
    Wait,
)
from vlinbt.behaviours.registry import available, lookup, register
from vlinbt.behaviours.targets import TargetSpec, parse_target

__all__ = [
    "CheckDrawer",
    "CheckGrasp",
    "Failure",
    "FailureReason",
    "Grip",
    "Gripper",
    "Inspect",
    "PullDrawer",
    "Reach",
    "RunContext",
    "RunStats",
    "TargetGuard",
    "TargetSpec",
    "VlinbtBehaviour",
    "Wait",
    "available",
    "lookup",
    "parse_target",
    "register",
]

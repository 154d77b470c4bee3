"""The leaf classes under one module path, for code that imports them from here (the executor); new code
imports them from ``vlinbt.behaviours``. Delete once nothing imports ``vlinbt.behaviours.leaves``."""

from vlinbt.behaviours.base import VlinbtBehaviour
from vlinbt.behaviours.drawer import CheckDrawer, Inspect, PullDrawer
from vlinbt.behaviours.gripper import CheckGrasp, Gripper
from vlinbt.behaviours.reach import Reach
from vlinbt.behaviours.wait import Wait

__all__ = [
    "VlinbtBehaviour",
    "Reach",
    "Gripper",
    "CheckGrasp",
    "PullDrawer",
    "CheckDrawer",
    "Inspect",
    "Wait",
]

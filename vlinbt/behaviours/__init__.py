"""py_trees leaves and guards for vlinbt, and the public registry for custom leaves.

One module per concept: ``base`` (VlinbtBehaviour, GoalLeaf), ``motion_step`` (one motion-planner action),
``reach`` (Reach), ``room`` (MakeRoom, the fingers' room in a drawer), ``gripper`` (Gripper, CheckGrasp), ``drawer`` (PullDrawer, CheckDrawer, Inspect),
``wait`` (Wait), ``clearance`` (KeepClear, a waiting hand kept out of the other arms' way), ``guards`` (TargetGuard), ``targets`` (TargetSpec), ``templates`` (Pick, Place, PutIn,
OpenDrawer, CloseDrawer and their Step), ``context`` (RunContext), ``registry`` (register, lookup).
"""

from vlinbt.behaviours import templates  # noqa: F401  (registers Pick, Place, PutIn, OpenDrawer, CloseDrawer)
from vlinbt.behaviours.base import GoalLeaf, VlinbtBehaviour
from vlinbt.behaviours.clearance import KeepClear
from vlinbt.behaviours.context import Failure, FailureReason, Grip, RunContext, RunStats
from vlinbt.behaviours.drawer import CheckDrawer, Inspect, PullDrawer
from vlinbt.behaviours.gripper import CheckGrasp, Gripper
from vlinbt.behaviours.guards import TargetGuard
from vlinbt.behaviours.reach import Reach
from vlinbt.behaviours.registry import available, lookup, register
from vlinbt.behaviours.room import MakeRoom
from vlinbt.behaviours.targets import TargetSpec, parse_target
from vlinbt.behaviours.templates import Step
from vlinbt.behaviours.wait import Wait

__all__ = [
    "CheckDrawer",
    "CheckGrasp",
    "Failure",
    "FailureReason",
    "GoalLeaf",
    "Grip",
    "Gripper",
    "Inspect",
    "KeepClear",
    "MakeRoom",
    "PullDrawer",
    "Reach",
    "RunContext",
    "RunStats",
    "Step",
    "TargetGuard",
    "TargetSpec",
    "VlinbtBehaviour",
    "Wait",
    "available",
    "lookup",
    "parse_target",
    "register",
]

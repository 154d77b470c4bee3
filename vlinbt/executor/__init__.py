"""The executor: the control loop built from injected parts, its options, its report and the scene VLIN
plans from. ``Executor(scenario, RunOptions(...)).run() -> RunReport``."""

from vlinbt.executor.escalation import EscalateOnFailure
from vlinbt.executor.loop import PROGRESS_EVERY, Executor
from vlinbt.executor.options import EscalationFactory, RunOptions, TaskPlannerFactory
from vlinbt.executor.report import RunReport
from vlinbt.executor.scene import describe_scene
from vlinbt.scenario import MAX_TOP_DOWN_REACH_M, restrict_reach

__all__ = [
    "EscalateOnFailure",
    "EscalationFactory",
    "Executor",
    "MAX_TOP_DOWN_REACH_M",
    "PROGRESS_EVERY",
    "RunOptions",
    "RunReport",
    "TaskPlannerFactory",
    "describe_scene",
    "restrict_reach",
]

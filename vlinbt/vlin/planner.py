"""VLIN as the executor's task planner (``vlinbt.ports.TaskPlanner``): interpret, check, plan, feed back."""

from __future__ import annotations

from pathlib import Path

from vlinbt.vlin.interpreter import Interpreter
from vlinbt.vlin.loop import PlanResult, plan_instruction
from vlinbt.vlin.scene import SceneDescription

__all__ = ["VlinPlanner"]


class VlinPlanner:
    """``plan_instruction`` with one interpreter, domain and round budget. It replans after a failed subtask,
    and planning costs no sim time (the interpreter's wall time is reported, not charged)."""

    replans = True
    latency_s = 0.0

    def __init__(
        self, interpreter: Interpreter, domain_path: str | Path, max_rounds: int, name: str = "vlin"
    ):
        self.interpreter = interpreter
        self.domain_path = domain_path
        self.max_rounds = max_rounds
        self.name = name

    def plan(self, instruction: str, scene: SceneDescription) -> PlanResult:
        return plan_instruction(instruction, scene, self.domain_path, self.interpreter, self.max_rounds)

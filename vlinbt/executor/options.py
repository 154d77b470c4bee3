"""How to run a scenario: ``RunOptions`` (the CLI's flags) and the parts a run may be built from."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from vlinbt.motion import DEFAULT_MOTION
from vlinbt.ports import Escalation, PerceptionPipeline, TaskPlanner, TickObserver
from vlinbt.scenario import Scenario
from vlinbt.sim.camera import Cameras

__all__ = ["RunOptions", "TaskPlannerFactory", "EscalationFactory", "PerceptionFactory"]

# (scenario, the default VLIN task planner) -> the run's task planner (a baseline may wrap or replace it)
TaskPlannerFactory = Callable[[Scenario, TaskPlanner], TaskPlanner]
# scenario -> the run's escalation policy
EscalationFactory = Callable[[Scenario], Escalation]
# (the world's cameras, scenario) -> the run's perception
PerceptionFactory = Callable[[Cameras, Scenario], PerceptionPipeline]
LlmOption = str | float


@dataclass
class RunOptions:
    """How to run a scenario. The last five fields inject parts: None means the defaults (VLIN task planning
    with ``llm``; escalate to VLIN only when a subtask fails; ``vlinbt.perception.Perception``) and the
    observers run after the recording (when telemetry is on)."""

    seed: int = 0
    instruction: str | None = None
    llm: str = "rule"
    llm_options: dict[str, LlmOption] = field(default_factory=dict)
    motion: str = DEFAULT_MOTION
    checkpoint: str | None = None
    rrd: Path | None = None
    spawn: bool = False
    telemetry: bool = True
    gui: bool = False
    realtime: bool = False
    report: Path | None = None
    max_wall_s: float | None = None
    log: Callable[[str], None] | None = None
    # "partial": each arm's chain starts a step when the steps it depends on are done; "sequential": the
    # arms' chains one after the other (the baseline partial order is measured against)
    order: str = "partial"
    # called every PROGRESS_EVERY ticks with (sim time s, the running leaf's name, replans so far)
    progress: Callable[[float, str, int], None] | None = None
    task_planner: TaskPlannerFactory | None = None
    escalation: EscalationFactory | None = None
    perception: PerceptionFactory | None = None
    observers: list[TickObserver] = field(default_factory=list)  # called beside the recording

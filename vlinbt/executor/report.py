"""What a run reports: ``RunReport``, written as redacted JSON (the contract other tools read)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlinbt.motion import DEFAULT_MOTION
from vlinbt.outputs import redact_data, write_text_atomic

__all__ = ["RunReport", "json_default"]


@dataclass
class RunReport:
    scenario: str
    seed: int
    instruction: str
    success: bool
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    ticks: int = 0
    plan: list[str] = field(default_factory=list)  # the first plan
    plans: list[list[str]] = field(default_factory=list)
    final_plan: list[str] = field(default_factory=list)  # the last plan: the one that ran to the end
    # each goal atom on ground truth: {atom, holds, measured, why} (vlinbt.goal_evaluator)
    goal: list[dict] = field(default_factory=list)
    # each escalation: {reason, tick, text, leaf}
    replans: list[dict] = field(default_factory=list)
    retargets: int = 0
    retarget_log: list[dict] = field(default_factory=list)
    collisions: int = 0
    # of those, two arms pressed together without a contact 1 mm deep (GroundTruth.arm_presses): counted as
    # collisions here, not sensed by the leaves
    arm_presses: int = 0
    final_pos_error_m: float | None = None
    failure: str | None = None
    motion: str = DEFAULT_MOTION
    interpreter: str = "rule"
    rounds: list[dict] = field(default_factory=list)
    planning_ms: list[float] = field(default_factory=list)
    # sim time the arms held still waiting for the task planner (``TaskPlanner.latency_s`` per plan)
    llm_wait_s: float = 0.0
    policy_ms_median: float | None = None
    realtime_overruns: int = 0
    rrd: str | None = None
    # the signal that stopped the run ("SIGINT", "SIGTERM"), else None
    interrupted: str | None = None
    # the recording could not be finished (a full disk, say): why; None when it was written or not asked for
    recording_error: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def write(self, path: Path) -> None:
        """Write the report as JSON, redacted, atomically (a temporary file renamed over ``path``).

        Raises OSError (a full disk, a read-only folder); the target then holds its old content or nothing.
        """
        data = redact_data(json.loads(json.dumps(self.to_dict(), default=json_default)))
        write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def json_default(o: Any) -> Any:
    """JSON for numpy scalars and arrays; anything else as its ``str``."""
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)

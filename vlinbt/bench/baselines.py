"""The paper's baselines as implementations of the executor's ports (``vlinbt.ports``), not flags in it.

- ``FixedPlan`` (a TaskPlanner): RL-Only's hand-written action sequence; it never replans.
- ``ModelledLatency`` (a TaskPlanner): another task planner whose every answer takes ``latency_s`` of sim
  time, the arms holding still (a language model's response time, modelled: ``vlinbt.bench.methods``).
- ``EscalateOnMove`` (an Escalation): VLA-Only's policy, every perceived move of an object is a replan.
"""

from __future__ import annotations

from collections.abc import Sequence

from vlinbt.behaviours.context import RunContext
from vlinbt.ports import Failure, FailureReason, TaskPlanner
from vlinbt.sim.world import DRAWER_NAMES
from vlinbt.vlin.loop import PlanResult
from vlinbt.vlin.scene import SceneDescription

__all__ = ["FixedPlan", "ModelledLatency", "EscalateOnMove"]


class FixedPlan:
    """The same action sequence whatever the instruction and scene; a failed subtask ends the run. Its plan
    carries no PDDL problem, so the run is checked against the scenario's expected goal (``success:``)."""

    name = "fixed"
    replans = False
    latency_s = 0.0

    def __init__(self, steps: Sequence[tuple[str, Sequence[str]]]):
        self.steps = [(action, list(args)) for action, args in steps]

    def plan(self, instruction: str, scene: SceneDescription) -> PlanResult:
        return PlanResult(True, None, "", [(a, list(args)) for a, args in self.steps], [], "")


class ModelledLatency:
    """``inner``, with each plan arriving ``latency_s`` sim seconds after it was asked for."""

    def __init__(self, inner: TaskPlanner, latency_s: float):
        self.inner = inner
        self.latency_s = float(latency_s)
        self.name = inner.name
        self.replans = inner.replans

    def plan(self, instruction: str, scene: SceneDescription) -> PlanResult:
        return self.inner.plan(instruction, scene)


class EscalateOnMove:
    """Escalate every object perception sees move, except what moves because the robot moves it: the item
    in a hand, an item inside a drawer (pulled or pushed with it). Appearing, going out of view and a
    drawer opening are not moves a planner would be asked about."""

    def __init__(self, items: Sequence[str]):
        self.items = frozenset(items)
        self._seen_event = -1

    def watch(self, ctx: RunContext) -> Failure | None:
        perception = ctx.perception
        events = perception.events_since(self._seen_event)
        if not events:
            return None
        self._seen_event = max(e.id for e in events)
        items = self.items - {g.item for g in ctx.grips.values()}
        for e in events:
            if e.kind == "moved" and e.name in items and not _in_drawer(perception.estimate(e.name)):
                return Failure(
                    FailureReason.TARGET_MOVED,
                    "perception saw a target move (VLA-only escalates every change)",
                    "executor",
                    ctx.tick(),
                    item=e.name,
                )
        return None


def _in_drawer(est) -> bool:
    """Perceived inside a drawer (it moves when the drawer is pulled or pushed)."""
    return est is not None and est.inside in DRAWER_NAMES

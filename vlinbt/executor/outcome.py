"""How a run ends: the goal it is checked against, the check on ground truth, and the leaf that raised."""

from __future__ import annotations

import json

import py_trees

from vlinbt.executor.report import RunReport, json_default
from vlinbt.goal_evaluator import evaluate_goal
from vlinbt.scenario import Scenario, object_kind
from vlinbt.sim.world import World

__all__ = ["expected_goal", "evaluate_run", "result_summary", "raising_behaviour"]


def expected_goal(scenario: Scenario, own_instruction: bool) -> list[str] | None:
    """The scenario's ``success:`` as goal atoms, when it applies: not for an ``--instruction`` of the
    user's own (``own_instruction``), which is checked against its own goal."""
    if scenario.success is None or own_instruction:
        return None
    kind, item, place = scenario.success
    return [f"({'on' if kind == 'placed_on' else 'in'} {item} {place})"]


def evaluate_run(
    report: RunReport, world: World, goal: list, scenario: Scenario, goal_rejected: bool
) -> None:
    """Check the planned goal on ground truth, atom by atom (``vlinbt.goal_evaluator``), into the report:
    its goal, success, final position error and, when it failed, why."""
    gt = world.ground_truth()
    rep = report
    rep.sim_time_s = world.sim_time
    boxes = {o.name for o in scenario.world.objects if object_kind(o.cls, scenario.catalogue) == "box"}
    try:
        furniture = scenario.world.furniture
        checks = evaluate_goal(gt, goal, set(furniture.drawers), boxes, furniture.regions)
    except Exception as exc:  # the world may be gone after a crash; the report still gets written
        checks = []
        rep.failure = rep.failure or f"evaluation failed: {type(exc).__name__}: {exc}"
    rep.goal = [c.to_dict() for c in checks]
    rep.success = (
        bool(checks) and all(c.holds for c in checks) and not goal_rejected and rep.interrupted is None
    )
    rep.final_pos_error_m = next(
        (c.measured["distance_xy_m"] for c in checks if "distance_xy_m" in c.measured), None
    )
    if rep.success:
        rep.failure = None
    elif rep.failure is None:
        missed = [c.atom + (f" ({c.why})" if c.why else "") for c in checks if not c.holds]
        rep.failure = "goal not met: " + ("; ".join(missed) if missed else "no goal was planned")


def result_summary(report: RunReport) -> str:
    """The report's headline fields as JSON, for the recording's last event."""
    keys = ("success", "sim_time_s", "ticks", "retargets", "collisions", "final_pos_error_m", "failure")
    summary = {k: getattr(report, k) for k in (*keys, "interrupted")}
    return json.dumps(summary, default=json_default)


def raising_behaviour(exc: BaseException) -> str:
    """The name of the innermost behaviour on the exception's stack (the leaf that raised)."""
    name = "?"
    tb = exc.__traceback__
    while tb is not None:
        me = tb.tb_frame.f_locals.get("self")
        if isinstance(me, py_trees.behaviour.Behaviour):
            name = me.name
        tb = tb.tb_next
    return name

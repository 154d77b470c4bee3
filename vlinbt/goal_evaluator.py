"""The goal evaluator: every atom of the planned PDDL goal, checked on simulator ground truth.

A run succeeds when each atom of the goal the interpreter wrote for the instruction holds in the world at
the end, not when the tree says so and not by a condition fixed in the scenario. Each atom is reported
with ``holds`` and what was measured (a distance, a drawer's opening, a tilt, who grips what), so a
reader of the report sees why. A predicate the evaluator cannot measure is reported as not holding, with
that reason: a run is never called a success on an atom nobody checked.

Checks (ground truth from ``vlinbt.sim.ground_truth.GroundTruth``):

| atom | holds when |
|---|---|
| ``(on ITEM SURFACE)`` | resting on the surface object's top inside its footprint; for ``desk``, on the desk top itself; for a desk region, on the desk top inside the region's rectangle |
| ``(in ITEM CONTAINER)`` | inside the box's walls, or inside the drawer's volume lying flat (tilt under 10 degrees) |
| ``(open DRAWER)`` / ``(closed DRAWER)`` | opening at least 10 cm / under 2 cm; ``(open box)`` always |
| ``(holding ARM ITEM)`` / ``(hand-empty ARM)`` | both fingers of the arm touch the item / touch nothing |

``(not ATOM)`` holds when the atom does not.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

from vlinbt.furniture import DeskRegion
from vlinbt.vlin.pddl_reader import Literal, PddlSyntaxError, read_problem

__all__ = [
    "AtomCheck",
    "goal_atoms",
    "literals",
    "evaluate_goal",
    "OPEN_MIN_M",
    "CLOSED_MAX_M",
    "FLAT_MAX_RAD",
]

OPEN_MIN_M = 0.10  # a drawer counts as open from here (perception's threshold too)
CLOSED_MAX_M = 0.02
FLAT_MAX_RAD = math.radians(10.0)


@dataclass
class AtomCheck:
    """One goal atom on ground truth: ``holds`` and the quantities measured to decide it."""

    atom: str
    holds: bool
    measured: dict[str, Any] = field(default_factory=dict)
    why: str = ""
    checked: bool = True  # False: the atom could not be measured (so neither it nor its negation holds)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def goal_atoms(problem_text: str) -> list[Literal]:
    """The goal literals of a PDDL problem ([] if it does not parse: then nothing can be checked)."""
    try:
        return list(read_problem(problem_text).goal)
    except PddlSyntaxError:
        return []


def literals(atoms: list[str]) -> list[Literal]:
    """``["(on mouse mouse_pad)", "(not (open drawer_left))"]`` as goal literals."""
    return goal_atoms(f"(define (problem p) (:domain d) (:objects) (:init) (:goal (and {' '.join(atoms)})))")


def _round(v: float) -> float:
    return round(float(v), 4)


def _check(gt, drawers: set[str], boxes: set[str], lit: Literal, regions: dict) -> AtomCheck:
    pred, args = lit.predicate, lit.args
    atom = "(" + " ".join((pred, *args)) + ")"
    try:
        if pred == "on" and len(args) == 2:
            item, surface = args
            if surface == "desk":
                pos, _ = gt.pose(item)
                return AtomCheck(atom, gt.on_desk(item), {"height_m": _round(pos[2])})
            if surface in regions:
                pos, _ = gt.pose(item)
                r = regions[surface]
                off = (_round(pos[0] - r.xy[0]), _round(pos[1] - r.xy[1]))
                ok = gt.on_region(item, surface)
                why = (
                    ""
                    if ok
                    else ("outside the region" if not r.contains(pos[:2]) else "not resting on the desk")
                )
                measured = {"distance_xy_m": _round(math.hypot(*off)), "offset_from_centre_m": off}
                return AtomCheck(atom, ok, {**measured, "height_m": _round(pos[2])}, why)
            return AtomCheck(
                atom, gt.on(item, surface), {"distance_xy_m": _round(gt.distance_xy(item, surface))}
            )
        if pred == "in" and len(args) == 2:
            item, container = args
            if container in drawers:
                tilt = gt.tilt_rad(item)
                inside = gt.inside(item, container)
                ok = inside and tilt < FLAT_MAX_RAD
                why = (
                    "" if ok else ("not inside the drawer's volume" if not inside else "inside but not flat")
                )
                return AtomCheck(atom, ok, {"tilt_deg": round(math.degrees(tilt), 1)}, why)
            return AtomCheck(
                atom, gt.inside(item, container), {"distance_xy_m": _round(gt.distance_xy(item, container))}
            )
        if pred in ("open", "closed") and len(args) == 1:
            (thing,) = args
            if thing in boxes:
                return AtomCheck(atom, pred == "open", {}, "" if pred == "open" else "a box is always open")
            opening = gt.drawer_opening(thing)
            ok = opening >= OPEN_MIN_M if pred == "open" else opening < CLOSED_MAX_M
            return AtomCheck(atom, ok, {"opening_m": _round(opening)})
        if pred == "holding" and len(args) == 2:
            arm, item = args
            gripped = sorted(gt.gripped_by(arm))
            return AtomCheck(atom, item in gripped, {"gripped": gripped})
        if pred == "hand-empty" and len(args) == 1:
            gripped = sorted(gt.gripped_by(args[0]))
            return AtomCheck(atom, not gripped, {"gripped": gripped})
    except (KeyError, StopIteration) as exc:  # a name the world does not have
        return AtomCheck(atom, False, {}, f"not in the simulated world: {exc}", checked=False)
    return AtomCheck(atom, False, {}, f"the evaluator cannot measure '{pred}' on ground truth", checked=False)


def evaluate_goal(
    gt, literals: list[Literal], drawers: set[str], boxes: set[str], regions: Iterable[DeskRegion] = ()
) -> list[AtomCheck]:
    """Check each goal literal on ground truth ``gt``; a negative literal holds when its atom does not.
    ``drawers``, ``boxes`` and ``regions`` (desk regions, ``vlinbt.furniture.DeskRegion``) say what a
    place name is."""
    by_name = {r.name: r for r in regions}
    out = []
    for lit in literals:
        res = _check(gt, drawers, boxes, lit, by_name)
        if not lit.positive:
            res = AtomCheck(
                f"(not {res.atom})", res.checked and not res.holds, res.measured, res.why, res.checked
            )
        out.append(res)
    return out

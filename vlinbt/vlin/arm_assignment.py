"""Which arm does which part of a plan: the nearer one.

Fast Downward's plans are optimal in their number of steps, and with two arms that both reach a place either
may get an item: the plan can send the right arm to the item on the left and the left arm to the one on the
right, and the arms cross (over a drawer holding both items, one hand meets the other or the other's item).
``assign_nearer_arms`` tries the plan under each renaming of its arms (a permutation of the scene's arms) and
keeps the one whose steps lie nearest their arms' bases: the sum, over the steps, of the distance from the
step's arm's base to each object of the step with a known position. A renamed plan is kept only when it
replays on the problem (``checks.simulate_plan``: every arm still reaches where it works) and is strictly
nearer; otherwise the plan is returned as it is.
"""

from __future__ import annotations

import itertools
import math

from vlinbt.vlin.checks import simulate_plan
from vlinbt.vlin.pddl_reader import Domain, Problem
from vlinbt.vlin.scene import SceneDescription

__all__ = ["assign_nearer_arms", "plan_reach_cost", "MAX_ARMS_PERMUTED"]

MAX_ARMS_PERMUTED = 4  # 4! renamings at most; a scene with more arms keeps the planner's assignment

Plan = list[tuple[str, list[str]]]


def plan_reach_cost(plan: Plan, scene: SceneDescription) -> float:
    """The sum over the plan's steps of the distance (m, in the plane) from the step's arm's base to each
    object of the step whose position the scene knows; steps without an arm count nothing."""
    arms = set(scene.arm_bases)
    where = {o.name: o.position for o in scene.objects if o.position is not None}
    total = 0.0
    for _, args in plan:
        arm = next((a for a in args if a in arms), None)
        if arm is None:
            continue
        bx, by = scene.arm_bases[arm]
        for a in args:
            if a in where:
                total += math.hypot(where[a][0] - bx, where[a][1] - by)
    return total


def assign_nearer_arms(plan: Plan, scene: SceneDescription, domain: Domain, problem: Problem) -> Plan:
    """``plan`` with its arms renamed so that the steps lie nearest their arms' bases (see the module text);
    the plan itself when no renaming that replays on ``problem`` is strictly nearer, or when the scene does
    not know every arm's base."""
    arms = list(scene.arms)
    if len(arms) < 2 or len(arms) > MAX_ARMS_PERMUTED or any(a not in scene.arm_bases for a in arms):
        return plan
    used = {a for _, args in plan for a in args if a in arms}
    if len(used) < 2:
        return plan  # one arm does it all: the planner chose it, and the reach facts allowed it
    best, best_cost = plan, plan_reach_cost(plan, scene)
    for perm in itertools.permutations(arms):
        rename = dict(zip(arms, perm))
        if all(k == v for k, v in rename.items()):
            continue
        cand = [(name, [rename.get(a, a) for a in args]) for name, args in plan]
        cost = plan_reach_cost(cand, scene)
        if cost < best_cost - 1e-9 and simulate_plan(domain, problem, cand) is None:
            best, best_cost = cand, cost
    return best

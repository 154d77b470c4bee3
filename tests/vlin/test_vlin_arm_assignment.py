"""The nearer arm does each part of a plan: with both items in one drawer, the planner may send the right
arm to the item on the left and the left arm to the one on the right, and the arms cross. Real Fast
Downward, the office domain, the rule interpreter."""

from __future__ import annotations

from pathlib import Path

from conftest import office_scene

from vlinbt.vlin.arm_assignment import assign_nearer_arms, plan_reach_cost
from vlinbt.vlin.loop import plan_instruction
from vlinbt.vlin.pddl_reader import read_domain, read_problem
from vlinbt.vlin.rule_based import RuleInterpreter
from vlinbt.vlin.scene import SceneObject

DOMAIN = Path(__file__).resolve().parents[2] / "vlinbt" / "domains" / "office.pddl"
BASES = {"left": (0.0, 0.35), "right": (0.0, -0.35)}
INSTRUCTION = "Put the mouse on the mouse pad and the remote in the box."


def _two_in_one_drawer(bases=True):
    scene = office_scene(
        SceneObject("mouse", "mouse", "item", position=(0.52, 0.035, 0.037), inside="drawer_middle"),
        SceneObject("remote", "remote", "item", position=(0.56, -0.045, 0.031), inside="drawer_middle"),
    )
    scene.get("drawer_middle").is_open = True
    scene.get("mouse_pad").position = (0.26, 0.16, 0.002)
    scene.get("box").position = (0.28, -0.17, 0.035)
    if bases:
        scene.arm_bases = dict(BASES)
    return scene


def _arm_of(plan, item):
    return {args[1] for name, args in plan if args and args[0] in BASES and len(args) > 1 and args[1] == item}


def test_each_item_goes_to_the_arm_nearer_it():
    scene = _two_in_one_drawer()
    res = plan_instruction(INSTRUCTION, scene, DOMAIN, RuleInterpreter())
    assert res.ok, res.message
    arms = {args[1]: args[0] for name, args in res.plan if name.startswith("pick")}
    assert arms == {"mouse": "left", "remote": "right"}, res.plan


def test_a_crossed_plan_is_renamed_only_when_it_replays_and_is_nearer():
    scene = _two_in_one_drawer()
    domain = read_domain(DOMAIN.read_text())
    problem = read_problem(RuleInterpreter().interpret(INSTRUCTION, scene, DOMAIN.read_text()))
    crossed = [
        ("pick-from-drawer", ["right", "mouse", "drawer_middle"]),
        ("pick-from-drawer", ["left", "remote", "drawer_middle"]),
        ("place", ["right", "mouse", "mouse_pad"]),
        ("put-in", ["left", "remote", "box"]),
    ]
    fixed = assign_nearer_arms(crossed, scene, domain, problem)
    assert fixed[0] == ("pick-from-drawer", ["left", "mouse", "drawer_middle"])
    assert plan_reach_cost(fixed, scene) < plan_reach_cost(crossed, scene)
    assert assign_nearer_arms(fixed, scene, domain, problem) == fixed  # already nearest: kept
    # the left arm cannot reach the right drawer: a renaming that does not replay is not taken
    scene.reach["left"] = [p for p in scene.reach["left"] if p != "box"]
    problem = read_problem(RuleInterpreter().interpret(INSTRUCTION, scene, DOMAIN.read_text()))
    kept = assign_nearer_arms(
        [(n, [{"left": "right", "right": "left"}.get(a, a) for a in args]) for n, args in fixed],
        scene,
        domain,
        problem,
    )
    assert [args[0] for _, args in kept if args[-1] == "box"] == ["right"]
    # without the arms' bases nothing is renamed
    assert assign_nearer_arms(crossed, _two_in_one_drawer(bases=False), domain, problem) == crossed

"""Every shipped scenario loads for several seeds and ``python -m vlinbt.plan --scenario NAME --json``
plans it; the harder office tasks plan the goal their instruction asks for."""

from __future__ import annotations

import json

import pytest

from vlinbt import plan
from vlinbt.scenario import load_scenario, scenario_names

SEEDS = (0, 1, 2)


def _plan(capsys, name: str, seed: int) -> dict:
    code = plan.main(["--scenario", name, "--seed", str(seed), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out.get("message")
    return out


def _goal(problem: str) -> set[str]:
    goal = problem[problem.index("(:goal") :]
    return {line.strip().rstrip(")") + ")" for line in goal.splitlines()[1:] if line.strip()}


def test_the_harder_office_tasks_are_shipped():
    assert {"tidy_drawers", "two_in_one_drawer", "stow_remote", "two_goals"} <= set(scenario_names())


@pytest.mark.parametrize("name", scenario_names())
def test_every_shipped_scenario_loads_and_plans(capsys, name):
    for seed in SEEDS:
        load_scenario(name, seed=seed)
        out = _plan(capsys, name, seed)
        assert out["ok"] and out["plan"], f"{name} seed {seed}: no plan"


@pytest.mark.parametrize(
    "name, goal",
    [
        ("tidy_drawers", {"(in mouse drawer_left)", "(in remote drawer_right)"}),
        ("two_in_one_drawer", {"(on mouse mouse_pad)", "(in remote box)"}),
        ("stow_remote", {"(in remote drawer_middle)", "(closed drawer_middle)"}),
        ("two_goals", {"(on mouse mouse_pad)", "(in remote box)"}),
    ],
)
def test_harder_tasks_plan_their_instructions_goal(capsys, name, goal):
    assert _goal(_plan(capsys, name, 0)["problem"]) == goal


def test_two_in_one_drawer_hides_both_items_in_the_same_drawer():
    for seed in SEEDS:
        sc = load_scenario("two_in_one_drawer", seed=seed)
        assert {o.drawer for o in sc.world.objects if o.cls in ("mouse", "remote")} == {"drawer_middle"}
        assert sc.initial_scene().get("remote").visible is False


def test_two_goals_lays_each_goal_on_one_arms_side():
    sc = load_scenario("two_goals", seed=0)
    y = {o.name: o.xy[1] for o in sc.world.objects}
    assert y["mouse"] > 0 and y["mouse_pad"] > 0 and y["remote"] < 0 and y["box"] < 0

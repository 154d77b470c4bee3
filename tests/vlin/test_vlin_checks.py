"""Layered checks: each bad problem of the corpus is rejected under its own category, naming the symbol."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlinbt.vlin.checks import CATEGORIES, check_problem, simulate_plan
from vlinbt.vlin.downward import FastDownward
from vlinbt.vlin.loop import check_and_plan
from vlinbt.vlin.pddl_reader import read_domain, read_problem

BAD_PROBLEMS = Path(__file__).resolve().parents[1] / "data" / "bad_problems"
CORPUS = sorted(BAD_PROBLEMS.glob("*.pddl"))


def _header(path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        if line.startswith("; ") and ":" in line:
            key, _, value = line[2:].partition(":")
            out[key.strip()] = value.strip()
    return out


def test_corpus_covers_every_category():
    seen = {_header(p)["expect"].split()[0] for p in CORPUS}
    assert seen == set(CATEGORIES)


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.stem)
def test_bad_problem_is_rejected_with_its_category_and_symbol(path, domain_text):
    head = _header(path)
    category, symbol = head["expect"].split(maxsplit=1)
    planner = FastDownward(time_limit_s=float(head.get("planner-time-limit-s", 10.0)))
    scene = head["scene-objects"].split() if "scene-objects" in head else None
    res = check_and_plan(domain_text, path.read_text(), planner, scene)
    assert not res.ok
    assert res.category == category, res.message
    assert symbol in res.message
    assert res.plan == []


def test_static_fault_message_names_the_line(domain_text):
    res = check_and_plan(domain_text, (BAD_PROBLEMS / "undefined_object_mousepad.pddl").read_text())
    assert res.message.startswith("line ")
    assert "'mousepad'" in res.message and "mouse_pad" in res.message  # names the fault and the candidates


def test_invented_object_is_caught_only_against_the_scene(domain_text):
    # Declared and used consistently, the stapler passes every other layer and plans: only the scene's
    # object list tells that it does not exist.
    path = BAD_PROBLEMS / "not_in_scene_invented_stapler.pddl"
    assert check_and_plan(domain_text, path.read_text()).ok
    res = check_and_plan(domain_text, path.read_text(), scene_objects=_header(path)["scene-objects"].split())
    assert res.category == "not-in-scene"
    assert "'stapler'" in res.message and "remote" in res.message  # the fault and the scene's objects


def test_goal_over_a_scene_fact_names_the_goal_relations(domain_text):
    res = check_and_plan(domain_text, (BAD_PROBLEMS / "goal_relation_can_reach.pddl").read_text())
    assert res.category == "goal-relation" and res.message.startswith("line ")
    relations = res.message.rsplit("goal relations: ", 1)[1].split(", ")
    assert relations == ["closed", "hand-empty", "holding", "in", "on", "open"]


def test_negative_goal_over_a_predicate_no_action_deletes_is_a_goal_relation_fault(domain_text):
    text = (BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text()
    text = text.replace("(on mouse mouse_pad)", "(on mouse mouse_pad) (not (can-reach left desk))")
    assert "(not (can-reach left desk))" in text
    prob, fault = check_problem(read_domain(domain_text), text)
    assert (
        fault is not None and fault.category == "goal-relation" and "makes 'can-reach' false" in fault.message
    )


def test_fast_downward_alone_plans_with_a_wrongly_typed_argument(domain_text):
    # Why type-mismatch is checked before the planner: the translator accepts (holding remote left).
    text = (BAD_PROBLEMS / "type_mismatch_init_arm_item.pddl").read_text()
    fd = FastDownward().solve(domain_text, text)
    assert fd.status == "plan"
    assert check_and_plan(domain_text, text).category == "type-mismatch"


def test_valid_problem_plans_and_replays(domain_text):
    text = (BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text()  # valid; only its limit is too short
    res = check_and_plan(domain_text, text)
    assert res.ok, res.message
    names = [a for a, _ in res.plan]
    assert names[0] == "open-drawer" and "inspect" in names and names[-1] == "place"
    assert res.plan[-1][1][1:] == ["mouse", "mouse_pad"]
    assert res.timings_ms["planner"] > 0


def test_replay_names_the_first_step_whose_precondition_fails(domain_text):
    domain = read_domain(domain_text)
    prob = read_problem((BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text())
    plan = [("inspect", ["drawer_left", "mouse"])]  # the drawer is still closed
    why = simulate_plan(domain, prob, plan)
    assert why is not None and "step 1" in why and "(open drawer_left)" in why


def test_replay_rejects_a_plan_that_stops_short_of_the_goal(domain_text):
    domain = read_domain(domain_text)
    prob = read_problem((BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text())
    why = simulate_plan(domain, prob, [("open-drawer", ["left", "drawer_left"])])
    assert why is not None and "(on mouse mouse_pad)" in why


def test_replay_rejects_an_arm_for_an_item_argument(domain_text):
    domain = read_domain(domain_text)
    prob = read_problem((BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text())
    why = simulate_plan(domain, prob, [("pick", ["left", "right", "desk"])])
    assert why is not None and "'right'" in why


def test_static_checks_take_well_under_a_planner_call(domain_text):
    # Not a timing target (that is the bench's job): the checker must not re-read the domain per call.
    domain = read_domain(domain_text)
    prob, fault = check_problem(domain, (BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text())
    assert fault is None and prob is not None and set(prob.objects) >= {"mouse", "box", "left"}


def test_unsolvable_message_points_at_the_unreachable_goal(domain_text):
    res = check_and_plan(domain_text, (BAD_PROBLEMS / "unsolvable_no_beliefs.pddl").read_text())
    assert res.category == "unsolvable"
    assert "(on mouse mouse_pad)" in res.message and "maybe-in" in res.message


def test_memory_limit_is_enforced_and_reported(domain_text):
    text = (BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text()
    res = check_and_plan(domain_text, text, FastDownward(memory_limit_mb=10))
    assert not res.ok and res.category == "timeout" and "out of memory (limit 10 MB)" in res.message


def test_driver_script_and_direct_components_find_the_same_plan(domain_text):
    text = (BAD_PROBLEMS / "timeout_planner_limit.pddl").read_text()
    direct = FastDownward().solve(domain_text, text)
    driver = FastDownward(use_driver=True).solve(domain_text, text)
    assert direct.status == driver.status == "plan"
    assert direct.plan == driver.plan


PARSE_LEVEL = {
    "arity",
    "duplicate-object",
    "type-mismatch",
    "undefined-object",
    "undefined-predicate",
    "undefined-type",
}


def test_unified_planning_reader_agrees_on_the_parse_level_faults(domain_text):
    # An independent, full PDDL parser as a cross-check of this checker's verdicts.
    import warnings

    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import get_environment

    env = get_environment()
    env.error_used_name = False  # the office names an object like its type (box - box)
    for path in CORPUS:
        category = _header(path)["expect"].split()[0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                PDDLReader(environment=env).parse_problem_string(domain_text, path.read_text())
                up_rejects = False
            except Exception:
                up_rejects = True
        # Beyond parsing (domain name, :init literals, goal state, planning) unified-planning accepts.
        assert up_rejects == (category in PARSE_LEVEL or path.stem == "syntax_unclosed_goal"), path.stem

"""The rule-based interpreter grounds every content word or refuses, naming what it could not use."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlinbt.scenario import load_scenario
from vlinbt.vlin.interpreter import InstructionError
from vlinbt.vlin.loop import plan_instruction
from vlinbt.vlin.rule_based import RuleInterpreter, ground_goal

DOMAIN = Path(__file__).resolve().parents[2] / "vlinbt" / "domains" / "office.pddl"
RELATIONS = ("'on' (an item on a surface", "'in' (an item in a container", "'open' / 'closed' (a drawer")


def _refusal(text: str, scene) -> str:
    with pytest.raises(InstructionError) as exc:
        ground_goal(text, scene)
    return str(exc.value)


# ---------------------------------------------------------------- the four cases found on main


def test_close_it_after_a_hidden_item_is_refused_not_dropped(find_mouse_scene):
    msg = _refusal("Find my mouse and put it on the mouse pad and close it", find_mouse_scene)
    assert "cannot express 'close it'" in msg
    assert "not known before the search" in msg
    assert "say which drawer (drawer_left, drawer_middle, drawer_right) or 'the drawers'" in msg
    assert all(r in msg for r in RELATIONS)


def test_next_to_is_refused_with_the_relations_a_goal_can_use(mouse_and_box_scene):
    msg = _refusal("Put the mouse next to the box", mouse_and_box_scene)
    assert "cannot express 'next to'" in msg and "the domain has no relation for it" in msg
    assert all(r in msg for r in RELATIONS)
    assert "mouse_pad" in msg and "box" in msg  # the places each relation applies to


@pytest.mark.parametrize(
    ("text", "phrase"),
    [
        ("put the remote beside the box", "beside"),
        ("put the remote under the mouse pad", "under"),
        ("leave the remote behind the box", "behind"),
        ("put the remote in front of the box", "in front of"),
        ("move the remote to the left of the box", "left of"),
        ("put the remote near the mouse pad", "near"),
        ("put the remote by the box", "by"),
        ("put the remote in the box with the mouse", "with mouse"),
        ("put the remote between the box and the mouse pad", "between"),
    ],
)
def test_relations_the_domain_lacks_are_refused_by_name(text, phrase, mouse_and_box_scene):
    msg = _refusal(text, mouse_and_box_scene)
    assert f"cannot express '{phrase}" in msg and all(r in msg for r in RELATIONS)


@pytest.mark.parametrize(
    "text",
    [
        "Put my mouse on the mouse pad when you find it",
        "When you find my mouse, please put it on the mouse pad",
        "Once you've found my mouse put it on the mouse pad",
        "After finding my mouse, place it on the mouse pad",
        "As soon as you locate my mouse, put it on the mousepad",
        "Put my mouse back on the mouse pad wherever it is",
        "Could you find my mouse somewhere and put it on the mouse pad",
    ],
)
def test_function_word_paraphrases_ground_to_the_goal(text, find_mouse_scene):
    assert ground_goal(text, find_mouse_scene) == ["(on mouse mouse_pad)"]


def test_when_you_find_it_plans_like_the_scenario_instruction(find_mouse_scene):
    res = plan_instruction(
        "Put my mouse on the mouse pad when you find it", find_mouse_scene, DOMAIN, RuleInterpreter()
    )
    assert res.ok, res.message
    assert [a for a, _ in res.plan] == ["open-drawer", "inspect", "pick-from-drawer", "place"]


def test_a_bare_class_that_fits_two_items_lists_them_with_their_place(two_mice_scene):
    msg = _refusal("put the mouse on the mouse pad", two_mice_scene)
    assert msg.startswith("which mouse: mouse_a (left, on desk) or mouse_b (right, on desk)?")
    assert "'mouse_a'" in msg and "'the left mouse'" in msg
    assert "no goal" not in msg


@pytest.mark.parametrize(
    ("text", "goal"),
    [
        ("put mouse_b on the mouse pad", ["(on mouse_b mouse_pad)"]),
        ("put the left mouse on the mouse pad", ["(on mouse_a mouse_pad)"]),
        ("put the right mouse in the box", ["(in mouse_b box)"]),
        ("find mouse_a", ["(on mouse_a mouse_pad)"]),
    ],
)
def test_an_instance_is_named_by_scene_name_or_by_where_it_is_seen(text, goal, two_mice_scene):
    assert ground_goal(text, two_mice_scene) == goal


def test_a_qualifier_no_instance_has_lists_the_instances(two_mice_scene):
    msg = _refusal("put the middle mouse on the mouse pad", two_mice_scene)
    assert "no middle mouse" in msg and "mouse_a (left, on desk), mouse_b (right, on desk)" in msg


def test_instances_side_by_side_or_unseen_get_no_position_qualifier(two_mice_scene):
    two_mice_scene.get("mouse_b").position = (0.45, 0.11, 0.01)  # 1 cm from mouse_a along y
    msg = _refusal("find my mouse", two_mice_scene)
    assert "which mouse: mouse_a (on desk) or mouse_b (on desk)?" in msg
    assert "'the left mouse'" not in msg
    hidden = two_mice_scene.get("mouse_b")
    hidden.visible, hidden.on, hidden.position = False, None, None
    assert "mouse_a (on desk) or mouse_b (not seen)?" in _refusal("find my mouse", two_mice_scene)
    with pytest.raises(InstructionError, match="no left mouse"):
        ground_goal("put the left mouse in the box", two_mice_scene)


# ---------------------------------------------------------------- words it cannot use


def test_every_unknown_word_is_named_at_once(mouse_and_box_scene):
    msg = _refusal("frobnicate the remote into the fridge", mouse_and_box_scene)
    assert msg.startswith("unknown word 'frobnicate' (and 'fridge') in instruction")
    assert "known objects: desk" in msg


def test_open_or_close_with_no_drawer_is_refused(mouse_and_box_scene):
    assert "'open' names no drawer" in _refusal("open", mouse_and_box_scene)
    assert "only drawers open and close; 'box' is box" in _refusal("open the box", mouse_and_box_scene)
    msg = _refusal("put the remote in the box and close it", mouse_and_box_scene)
    assert "cannot express 'close it'" in msg and "'it' is remote, which does not open or close" in msg


def test_a_place_with_no_role_is_refused_not_dropped(mouse_and_box_scene):
    msg = _refusal("put the remote in the box and the desk", mouse_and_box_scene)
    assert "'desk' has no part in" in msg


def test_the_robots_own_parts_may_be_mentioned_but_not_chosen(mouse_and_box_scene):
    goal = ground_goal("robot, put the remote in the box with your hand", mouse_and_box_scene)
    assert goal == ["(in remote box)"]
    msg = _refusal("using the left arm, put the remote in the box", mouse_and_box_scene)
    assert "cannot express 'left arm'" in msg and "not which arm does it" in msg


@pytest.mark.parametrize(
    "text", ["put the remote here", "put the remote over there", "put the remote around the box"]
)
def test_places_that_are_no_scene_object_are_refused(text, mouse_and_box_scene):
    assert "cannot express '" in _refusal(text, mouse_and_box_scene)


# ---------------------------------------------------------------- what the domain can express, done


def test_close_it_after_taking_from_a_named_drawer_closes_that_drawer(find_mouse_scene):
    text = "take the mouse out of the left drawer and close it"
    assert ground_goal(text, find_mouse_scene) == ["(closed drawer_left)", "(on mouse mouse_pad)"]


def test_close_it_closes_the_drawer_the_item_is_seen_in(find_mouse_scene):
    mouse = find_mouse_scene.get("mouse")
    find_mouse_scene.get("drawer_middle").is_open = True
    mouse.visible, mouse.inside = True, "drawer_middle"
    text = "take the mouse, put it on the mouse pad and close it"
    assert ground_goal(text, find_mouse_scene) == ["(on mouse mouse_pad)", "(closed drawer_middle)"]
    res = plan_instruction(text, find_mouse_scene, DOMAIN, RuleInterpreter())
    assert res.ok, res.message
    assert sorted(a for a, _ in res.plan) == ["close-drawer", "pick-from-drawer", "place"]
    assert [args[1] for a, args in res.plan if a == "close-drawer"] == ["drawer_middle"]


def test_close_the_drawers_closes_every_drawer_and_plans(find_mouse_scene):
    text = "find my mouse, put it on the mouse pad and close the drawers"
    assert ground_goal(text, find_mouse_scene) == [
        "(on mouse mouse_pad)",
        "(closed drawer_left)",
        "(closed drawer_middle)",
        "(closed drawer_right)",
    ]
    res = plan_instruction(text, find_mouse_scene, DOMAIN, RuleInterpreter())
    assert res.ok, res.message
    names = [a for a, _ in res.plan]
    assert names[0] == "open-drawer" and names[-1] == "close-drawer" and "place" in names


def test_a_plural_as_a_destination_is_ambiguous(mouse_and_box_scene):
    msg = _refusal("put the remote in the drawers", mouse_and_box_scene)
    assert msg.startswith("which drawer: drawer_left, drawer_middle or drawer_right?")


def test_close_it_after_putting_into_a_drawer_closes_it_after_the_put(pick_place_scene):
    text = "put the remote in the left drawer and close it"
    assert ground_goal(text, pick_place_scene) == ["(in remote drawer_left)", "(closed drawer_left)"]
    res = plan_instruction(text, pick_place_scene, DOMAIN, RuleInterpreter())
    assert res.ok, res.message
    assert [a for a, _ in res.plan][-2:] == ["put-in", "close-drawer"]


# ---------------------------------------------------------------- the office scenarios keep their goals


@pytest.mark.parametrize(
    ("name", "goal"),
    [("find_mouse", ["(on mouse mouse_pad)"]), ("dynamic_pick_place", ["(in remote box)"])],
)
def test_the_office_scenario_instructions_keep_their_goals(name, goal):
    sc = load_scenario(name)
    assert ground_goal(sc.instruction, sc.initial_scene()) == goal

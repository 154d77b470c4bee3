"""The rule-based interpreter grounds paraphrases to the intended goal and writes beliefs for hidden items."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlinbt.vlin.interpreter import InstructionError
from vlinbt.vlin.loop import plan_instruction
from vlinbt.vlin.pddl_reader import read_problem
from vlinbt.vlin.rule_based import RuleInterpreter, ground_goal
from vlinbt.vlin.scene import SceneObject

DOMAIN = Path(__file__).resolve().parents[2] / "vlinbt" / "domains" / "office.pddl"

FIND_MOUSE = [
    "Find my mouse and put it on the mouse pad.",
    "find the computer mouse and place it on the mousepad",
    "Where is my mouse? Put it on the mouse mat please.",
    "Please locate my mouse and set it onto the mouse pad",
    "I lost my mouse, could you bring it to the mouse pad?",
    "search the drawers for my mouse and put it on the pad",
    "Bring my wireless mouse to the mousepad.",
    "find my mouse",
    "Look for the mouse, then place it on the mouse mat.",
    "can you fetch my computer mouse and put it onto the mouse pad",
    "Put the mouse on the mouse pad.",
    "move the mouse onto the mousepad",
    "I can't find my mouse, please put it back on the mouse pad",
    "mouse to mouse pad",
    "Find my mouse in the drawers and put it on the mouse pad.",
]

PICK_PLACE = [
    "Put the remote in the box.",
    "place the tv remote into the box",
    "Drop the remote control in the bin.",
    "could you put the remote into the box please",
    "move the remote to the box",
    "store the remote in the box",
    "pick up the remote and put it in the box",
    "Put the remote control inside the box",
    "tidy the remote away into the box",
    "the remote goes in the box",
    "remote into box",
    "grab the clicker and drop it in the box",
    "Take the remote off the desk and put it in the box",
]


@pytest.mark.parametrize("text", FIND_MOUSE)
def test_find_mouse_paraphrase_grounds_to_mouse_on_pad(text, find_mouse_scene):
    assert ground_goal(text, find_mouse_scene) == ["(on mouse mouse_pad)"]


@pytest.mark.parametrize("text", PICK_PLACE)
def test_pick_place_paraphrase_grounds_to_remote_in_box(text, pick_place_scene):
    assert ground_goal(text, pick_place_scene) == ["(in remote box)"]


def test_scenario_instructions_plan_end_to_end(find_mouse_scene, pick_place_scene):
    interp = RuleInterpreter()
    res = plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, interp)
    assert res.ok, res.message
    assert [a for a, _ in res.plan] == ["open-drawer", "inspect", "pick-from-drawer", "place"]
    assert res.plan[-1] == ("place", [res.plan[-1][1][0], "mouse", "mouse_pad"])
    res = plan_instruction(PICK_PLACE[0], pick_place_scene, DOMAIN, interp)
    assert res.ok, res.message
    assert [a for a, _ in res.plan] == ["pick", "put-in"]
    assert res.plan[-1][1][1:] == ["remote", "box"]
    assert len(res.rounds) == 1 and res.rounds[0].latency_ms > 0


def test_hidden_mouse_gets_a_belief_for_every_closed_unchecked_drawer(find_mouse_scene, domain_text):
    prob = read_problem(RuleInterpreter().interpret(FIND_MOUSE[0], find_mouse_scene, domain_text))
    beliefs = {lit.args for lit in prob.init if lit.predicate == "maybe-in"}
    assert beliefs == {("mouse", "drawer_left"), ("mouse", "drawer_middle"), ("mouse", "drawer_right")}
    assert not any(lit.predicate in ("on", "in") for lit in prob.init)


def test_replan_after_drawer_left_checked_empty_searches_another_drawer(find_mouse_scene, domain_text):
    interp = RuleInterpreter()
    first = plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, interp)
    assert ("inspect", ["drawer_left", "mouse"]) in first.plan
    # The Inspect leaf saw drawer_left empty; the drawer stays open.
    find_mouse_scene.get("drawer_left").is_open = True
    find_mouse_scene.checked_empty.add("drawer_left")
    find_mouse_scene.notes.append("drawer_left checked, empty")
    prob = read_problem(interp.interpret(FIND_MOUSE[0], find_mouse_scene, domain_text))
    beliefs = {lit.args[1] for lit in prob.init if lit.predicate == "maybe-in"}
    assert beliefs == {"drawer_middle", "drawer_right"}
    second = plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, interp)
    assert second.ok, second.message
    inspected = [args[0] for name, args in second.plan if name == "inspect"]
    assert len(inspected) == 1 and inspected[0] in ("drawer_middle", "drawer_right")
    assert second.plan[-1][1][1:] == ["mouse", "mouse_pad"]


def test_open_drawer_seen_without_the_item_gets_no_belief(find_mouse_scene, domain_text):
    find_mouse_scene.get("drawer_middle").is_open = True  # open, looked into, no mouse seen
    prob = read_problem(RuleInterpreter().interpret("find my mouse", find_mouse_scene, domain_text))
    assert {lit.args[1] for lit in prob.init if lit.predicate == "maybe-in"} == {
        "drawer_left",
        "drawer_right",
    }
    assert any(lit.atom == ("open", "drawer_middle") for lit in prob.init)


def test_an_item_lost_after_every_drawer_was_checked_reopens_the_search(find_mouse_scene, domain_text):
    # every drawer was opened, seen without the mouse and closed again; then the mouse is lost (it slipped
    # from a hand): the checks were of the search before it moved, so each closed drawer is a maybe again
    for d in ("drawer_left", "drawer_middle", "drawer_right"):
        find_mouse_scene.checked_empty.add(d)
    prob = read_problem(RuleInterpreter().interpret(FIND_MOUSE[0], find_mouse_scene, domain_text))
    assert {lit.args for lit in prob.init if lit.predicate == "maybe-in"} == {
        ("mouse", "drawer_left"),
        ("mouse", "drawer_middle"),
        ("mouse", "drawer_right"),
    }
    res = plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, RuleInterpreter())
    assert res.ok, res.message
    assert [a for a, _ in res.plan][:2] == ["open-drawer", "inspect"]
    # one drawer still unchecked: only it is searched, as before
    find_mouse_scene.checked_empty.discard("drawer_right")
    prob = read_problem(RuleInterpreter().interpret(FIND_MOUSE[0], find_mouse_scene, domain_text))
    assert {lit.args[1] for lit in prob.init if lit.predicate == "maybe-in"} == {"drawer_right"}


def test_an_item_with_no_place_left_to_search_fails_naming_it(find_mouse_scene):
    for d in ("drawer_left", "drawer_middle", "drawer_right"):
        find_mouse_scene.get(d).is_open = True  # each open and seen without the mouse
        find_mouse_scene.checked_empty.add(d)
    res = plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, RuleInterpreter())
    assert not res.ok and res.category == "unsolvable"
    assert "mouse is nowhere known" in res.message and "no closed drawer is left to search" in res.message


def test_objects_and_reach_come_from_the_scene(pick_place_scene, domain_text):
    pick_place_scene.reach["right"] = ["desk"]  # the right arm now reaches only the desk
    prob = read_problem(RuleInterpreter().interpret(PICK_PLACE[0], pick_place_scene, domain_text))
    reach = {lit.args for lit in prob.init if lit.predicate == "can-reach"}
    assert ("right", "desk") in reach and ("right", "box") not in reach
    assert prob.objects["box"] == "box" and prob.objects["remote"] == "item"
    assert "mouse" not in prob.objects


def test_held_item_is_written_as_holding(pick_place_scene, domain_text):
    pick_place_scene.holding["left"] = "remote"
    pick_place_scene.get("remote").on = None
    prob = read_problem(RuleInterpreter().interpret(PICK_PLACE[0], pick_place_scene, domain_text))
    atoms = {lit.atom for lit in prob.init}
    assert ("holding", "left", "remote") in atoms and ("hand-empty", "left") not in atoms
    res = plan_instruction(PICK_PLACE[0], pick_place_scene, DOMAIN, RuleInterpreter())
    assert res.plan == [("put-in", ["left", "remote", "box"])]


@pytest.mark.parametrize(
    ("text", "goal"),
    [
        ("open the left drawer", ["(open drawer_left)"]),
        ("please open drawer_right", ["(open drawer_right)"]),
        ("pull out the middle drawer", ["(open drawer_middle)"]),
        ("put the remote in the left drawer", ["(in remote drawer_left)"]),
        ("put the remote on the desk and then into the box", ["(in remote box)"]),
    ],
)
def test_drawers_are_named_by_qualifier_or_symbol(text, goal, pick_place_scene):
    assert ground_goal(text, pick_place_scene) == goal


def test_close_names_an_open_drawer(pick_place_scene):
    pick_place_scene.get("drawer_middle").is_open = True
    assert ground_goal("shut the middle drawer", pick_place_scene) == ["(closed drawer_middle)"]


def test_two_items_to_one_place(pick_place_scene):
    pick_place_scene.objects.append(SceneObject("mouse", "mouse", "item", on="desk"))
    assert ground_goal("put the mouse and the remote in the box", pick_place_scene) == [
        "(in mouse box)",
        "(in remote box)",
    ]


def test_unknown_word_is_named_with_the_known_objects(pick_place_scene):
    with pytest.raises(InstructionError) as exc:
        ground_goal("put the remote in the fridge", pick_place_scene)
    msg = str(exc.value)
    assert "'fridge'" in msg and "remote" in msg and "box" in msg


def test_empty_instruction_is_an_error(pick_place_scene):
    for text in ("", "   "):
        with pytest.raises(InstructionError, match="empty instruction"):
            ground_goal(text, pick_place_scene)


def test_object_not_in_the_scene_is_an_error(pick_place_scene, find_mouse_scene):
    with pytest.raises(InstructionError, match="keyboard.*none in this scene"):
        ground_goal("put the keyboard in the box", pick_place_scene)
    with pytest.raises(InstructionError, match="none in this scene"):
        ground_goal("put the mouse in the box", pick_place_scene)
    with pytest.raises(InstructionError, match="none in this scene"):
        ground_goal("put the mouse in the box", find_mouse_scene)  # no box there


def test_ambiguous_drawer_asks_which(pick_place_scene):
    with pytest.raises(InstructionError, match=r"which drawer: drawer_left, drawer_middle or drawer_right\?"):
        ground_goal("put the remote in a drawer", pick_place_scene)


def test_negation_is_not_read_as_its_opposite(pick_place_scene):
    with pytest.raises(InstructionError, match="'dont'"):
        ground_goal("don't put the remote in the box", pick_place_scene)


def test_instruction_without_a_goal_is_an_error(pick_place_scene):
    with pytest.raises(InstructionError, match="no goal"):
        ground_goal("please", pick_place_scene)
    with pytest.raises(InstructionError, match="no destination for 'remote'"):
        ground_goal("pick up the remote", pick_place_scene)


def test_goal_already_true_is_reported_not_planned(pick_place_scene):
    res = plan_instruction("put the remote on the desk", pick_place_scene, DOMAIN, RuleInterpreter())
    assert not res.ok and res.category == "goal-already-true" and "(on remote desk)" in res.message
    assert len(res.rounds) == 1  # deterministic: a second round would repeat the same problem


def test_reach_to_places_the_scene_lacks_is_left_out(find_mouse_scene, domain_text):
    find_mouse_scene.reach["left"].append("box")  # the scenario's reach, but this scene has no box
    prob = read_problem(RuleInterpreter().interpret(FIND_MOUSE[0], find_mouse_scene, domain_text))
    assert ("left", "box") not in {lit.args for lit in prob.init if lit.predicate == "can-reach"}
    assert plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, RuleInterpreter()).ok


def test_item_seen_after_the_drawer_opened_is_picked_from_it(find_mouse_scene):
    mouse = find_mouse_scene.get("mouse")
    find_mouse_scene.get("drawer_middle").is_open = True
    mouse.visible, mouse.inside = True, "drawer_middle"
    res = plan_instruction(FIND_MOUSE[0], find_mouse_scene, DOMAIN, RuleInterpreter())
    assert res.ok and [a for a, _ in res.plan] == ["pick-from-drawer", "place"]
    assert res.plan[0][1][1:] == ["mouse", "drawer_middle"]

"""Success is the goal of the instruction: every atom of the planned goal is checked on simulator ground
truth and reported with what was measured; a scenario's ``success:`` is the expected goal of its own
instruction only, and a goal that already holds is a success, not a failure."""

from __future__ import annotations

import pytest
from scenario_copies import copy_scenario

from vlinbt.executor import Executor, RunOptions
from vlinbt.goal_evaluator import OPEN_MIN_M, evaluate_goal, literals
from vlinbt.scenario import load_scenario
from vlinbt.sim import World
from vlinbt.sim.world import DRAWER_NAMES


def _goal(*atoms: str):
    return literals(list(atoms))


@pytest.fixture
def find_world():
    sc = load_scenario("find_mouse", seed=0)
    w = World(sc.world, seed=0)
    w.step(120)  # let the objects settle
    yield sc, w
    w.close()


def _by_atom(sc, w, *atoms):
    checks = evaluate_goal(w.ground_truth(), _goal(*atoms), set(DRAWER_NAMES), {"box"})
    return {c.atom: c for c in checks}


def test_each_goal_atom_is_measured_on_ground_truth(find_world):
    sc, w = find_world
    hidden = sc.hidden_in
    c = _by_atom(
        sc,
        w,
        f"(in mouse {hidden})",
        "(closed drawer_left)",
        "(open drawer_left)",
        "(hand-empty left)",
        "(holding left mouse)",
        "(on mouse mouse_pad)",
        "(on mouse_pad desk)",
    )
    assert c[f"(in mouse {hidden})"].holds and c[f"(in mouse {hidden})"].measured["tilt_deg"] < 10
    assert c["(closed drawer_left)"].holds and c["(closed drawer_left)"].measured["opening_m"] < 0.02
    assert not c["(open drawer_left)"].holds
    assert c["(hand-empty left)"].holds and c["(hand-empty left)"].measured["gripped"] == []
    assert not c["(holding left mouse)"].holds
    on_pad = c["(on mouse mouse_pad)"]
    assert not on_pad.holds and on_pad.measured["distance_xy_m"] > 0.05
    assert c["(on mouse_pad desk)"].holds  # the desk as a place: no crash, a real check


def test_negation_unknown_predicates_and_unknown_names_never_pass_unchecked(find_world):
    sc, w = find_world
    checks = evaluate_goal(
        w.ground_truth(),
        _goal("(not (open drawer_left))", "(maybe-in mouse drawer_left)", "(in mouse drawer_top)"),
        set(DRAWER_NAMES),
        {"box"},
    )
    by = {c.atom: c for c in checks}
    assert by["(not (open drawer_left))"].holds
    assert (
        not by["(maybe-in mouse drawer_left)"].holds
        and "cannot measure" in by["(maybe-in mouse drawer_left)"].why
    )
    assert (
        not by["(in mouse drawer_top)"].holds
        and "not in the simulated world" in by["(in mouse drawer_top)"].why
    )


@pytest.mark.slow
def test_an_instruction_of_the_users_own_is_checked_against_its_own_goal(tmp_path):
    sc = load_scenario("find_mouse", seed=0)
    rep = Executor(
        sc, RunOptions(seed=0, motion="ik", telemetry=False, instruction="Open the middle drawer")
    ).run()
    assert rep.success and rep.failure is None, rep.failure
    (atom,) = rep.goal
    assert atom["atom"] == "(open drawer_middle)" and atom["holds"]
    assert atom["measured"]["opening_m"] >= OPEN_MIN_M
    assert rep.final_plan == rep.plans[-1]


def _scenario(tmp_path, drop=(), **changes):
    def change(raw):
        raw.update(changes)
        for key in drop:
            del raw[key]

    return load_scenario(copy_scenario(tmp_path, change), seed=0)


def test_a_scenario_instruction_read_as_another_goal_fails_before_moving(tmp_path):
    sc = _scenario(tmp_path, instruction="Open the middle drawer")  # success: placed_on [mouse, mouse_pad]
    rep = Executor(sc, RunOptions(seed=0, motion="ik", telemetry=False)).run()
    assert not rep.success
    assert "(open drawer_middle)" in rep.failure and "expected goal (on mouse mouse_pad)" in rep.failure
    assert rep.ticks == 0 and rep.plans  # planned, never executed


def test_success_is_optional_and_a_goal_that_already_holds_is_a_success_with_no_failure(tmp_path):
    sc = _scenario(tmp_path, drop=("success",), instruction="Close the left drawer")
    assert sc.success is None
    rep = Executor(sc, RunOptions(seed=0, motion="ik", telemetry=False)).run()
    assert rep.success and rep.failure is None, rep.failure
    assert [g["atom"] for g in rep.goal] == ["(closed drawer_left)"] and rep.goal[0]["holds"]
    assert rep.final_plan == []  # nothing had to be done

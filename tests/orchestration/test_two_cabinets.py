"""Two cabinets of two drawers each, end to end: an instruction naming a drawer of the second cabinet is
grounded, planned, carried out in PyBullet and checked on ground truth; ``vlinbt.plan --scenario`` writes
the problem ``vlinbt.run`` plans first."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from cabinet_scenes import write_two_cabinets

from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import SCENARIOS_DIR, load_scenario, restrict_reach
from vlinbt.telemetry import Telemetry


@pytest.mark.slow  # a whole run through the real stack
def test_opening_a_drawer_of_the_second_cabinet_by_name_is_done_and_checked_on_ground_truth(tmp_path):
    sc = load_scenario(write_two_cabinets(tmp_path))
    rep = Executor(sc, RunOptions(telemetry=False, instruction="Open supply_1")).run()
    assert rep.plan == ["(open-drawer right supply_1)"], rep.plan
    assert rep.success, rep.failure
    (atom,) = rep.goal
    assert atom["atom"] == "(open supply_1)" and atom["holds"] and atom["measured"]["opening_m"] >= 0.10


@pytest.mark.slow  # a whole run through the real stack
def test_the_remote_put_in_the_second_cabinets_drawer_by_name_lies_flat_inside_it(tmp_path):
    def beside_the_right_arm(raw):
        raw["scene"]["objects"]["remote"]["xy"] = [0.22, -0.08]  # clear of the drawer as it opens

    sc = load_scenario(write_two_cabinets(tmp_path, beside_the_right_arm))
    rep = Executor(sc, RunOptions(telemetry=False, instruction="Put the remote in supply_2.")).run()
    assert rep.plan == [
        "(open-drawer right supply_2)",
        "(pick right remote desk)",
        "(put-in right remote supply_2)",
    ], rep.plan
    assert rep.success, rep.failure
    (atom,) = rep.goal
    assert atom["atom"] == "(in remote supply_2)" and atom["holds"] and atom["measured"]["tilt_deg"] < 10


@pytest.mark.slow  # a whole run through the real stack
def test_a_mouse_taken_out_of_the_second_cabinets_first_drawer_lands_on_the_pad(tmp_path):
    def mouse_in_supply_1(raw):
        raw["scene"]["objects"] = {
            "mouse": {"class": "mouse", "in_drawer": ["supply_1"], "xy": [0.085, 0.0]},
            "mouse_pad": {"class": "mouse_pad", "xy": [0.30, -0.05]},
        }
        raw["scene"]["arms"]["left"]["reach"] = ["desk", "left_side", "mouse_pad"]
        raw["scene"]["arms"]["right"]["reach"] = ["supply", "desk", "mouse_pad"]

    sc = load_scenario(write_two_cabinets(tmp_path, mouse_in_supply_1))
    instruction = "Take the mouse out of supply_1 and put it on the mouse pad."
    rep = Executor(sc, RunOptions(telemetry=False, instruction=instruction)).run()
    assert rep.plan == [
        "(open-drawer right supply_1)",
        "(inspect supply_1 mouse)",
        "(pick-from-drawer right mouse supply_1)",
        "(place right mouse mouse_pad)",
    ], rep.plan
    assert rep.success and not rep.replans, rep.failure
    (atom,) = rep.goal
    assert (
        atom["atom"] == "(on mouse mouse_pad)" and atom["holds"] and atom["measured"]["distance_xy_m"] < 0.03
    )


@pytest.mark.slow  # a whole run through the real stack
def test_an_item_put_on_a_named_desk_region_is_checked_inside_its_rectangle(tmp_path):
    def on_the_left(raw):
        raw["scene"]["objects"]["remote"]["xy"] = [0.30, 0.0]

    sc = load_scenario(write_two_cabinets(tmp_path, on_the_left))
    rep = Executor(sc, RunOptions(telemetry=False, instruction="Put the remote on left_side.")).run()
    assert rep.plan == ["(pick left remote desk)", "(place left remote left_side)"], rep.plan
    assert rep.success, rep.failure
    (atom,) = rep.goal
    assert atom["atom"] == "(on remote left_side)" and atom["holds"]
    # the region is 20 x 16 cm: the remote's centre lands near its middle, not just inside
    assert (
        atom["measured"]["distance_xy_m"] < 0.03
        and rep.final_pos_error_m == atom["measured"]["distance_xy_m"]
    )


def test_plan_cli_writes_the_problem_the_run_plans_for_two_cabinets_and_a_region(tmp_path):
    path = write_two_cabinets(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(SCENARIOS_DIR.parents[1])}
    p = subprocess.run(
        [sys.executable, "-m", "vlinbt.plan", "--scenario", str(path), "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-1500:] + p.stderr[-1500:]
    cli = json.loads(p.stdout)
    sc = load_scenario(path)
    ex = Executor(sc, RunOptions(telemetry=False))
    ex.telemetry = Telemetry(enabled=False)
    res = ex._plan(restrict_reach(sc.initial_scene(), sc))
    assert res.ok and res.problem == cli["problem"]
    assert "filing_1 filing_2 supply_1 supply_2 - drawer" in res.problem
    assert "desk left_side - surface" in res.problem
    # each arm reaches its own cabinet's drawers (the scenario names the cabinet) and nothing else's
    assert "(can-reach right supply_1)" in res.problem and "(can-reach left supply_1)" not in res.problem
    assert "(can-reach left left_side)" in res.problem
    assert [(a, args) for a, args in cli["plan"]] == [
        ("open-drawer", ["right", "supply_1"]),
        ("pick", ["right", "remote", "desk"]),
        ("put-in", ["right", "remote", "supply_1"]),
    ]

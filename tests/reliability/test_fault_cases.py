"""Fault cases change a copy of their scenario in the way they say, and a faulted run ends well: the
carried item knocked out of the hand is detected from finger state, replanned, and put in the box."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from reliability_support import run_cli

from vlinbt.errors import ConfigError
from vlinbt.faults import (
    AT_GRASP_M,
    FAULTS,
    GRASP_NUDGE_M,
    KNOCK_M,
    LAST_SEARCHED_DRAWER,
    apply_fault,
    fault_seeds,
    load_faulted,
)
from vlinbt.scenario import load_scenario


def test_every_fault_leaves_the_loaded_scenario_untouched():
    for name, case in FAULTS.items():
        seed = fault_seeds(name, 1)[0]
        base = load_scenario(case.scenario, seed=seed)
        before = (repr(base.world.disturbances), repr(base.world.camera_faults), base.world.stuck_drawers)
        faulted = apply_fault(name, base)
        assert faulted is not base and faulted.world is not base.world
        after = (repr(base.world.disturbances), repr(base.world.camera_faults), base.world.stuck_drawers)
        assert after == before, name


def test_item_moved_at_grasp_slides_the_remote_out_of_the_open_fingers_away_from_the_box():
    for seed in range(3):
        sc = load_faulted("item_moved_at_grasp", seed)
        (d,) = sc.world.disturbances
        remote = next(o for o in sc.world.objects if o.name == "remote")
        dx, dy, dyaw = d.move_by
        assert d.body == "remote" and d.when_near == AT_GRASP_M and dyaw == 0.0
        assert math.hypot(dx, dy) == pytest.approx(GRASP_NUDGE_M)
        # across the long axis (the fingers' closing direction), so the fingers close on nothing
        along = dx * math.cos(remote.yaw) + dy * math.sin(remote.yaw)
        assert abs(along) < 1e-9
        # outwards: the remote starts at y < 0 and the box sits on the centre line
        assert remote.xy[1] < 0 and dy < 0


def test_knock_fires_while_carried_and_throws_the_item_outwards():
    sc = load_faulted("item_knocked_from_gripper", 0)
    (d,) = sc.world.disturbances
    assert d.when_held and d.body == "remote" and d.move_by == (0.0, -KNOCK_M, 0.0)


def test_stuck_drawer_cases_jam_an_empty_drawer_or_the_one_with_the_mouse():
    for seed in fault_seeds("stuck_drawer", 3):
        sc = load_faulted("stuck_drawer", seed)
        assert sc.world.stuck_drawers == ("drawer_left",) and sc.hidden_in != "drawer_left"
    for seed in range(3):
        sc = load_faulted("stuck_drawer_with_item", seed)
        assert sc.world.stuck_drawers == (sc.hidden_in,)
    assert FAULTS["stuck_drawer_with_item"].expect == "fail-clearly"


def test_last_drawer_case_only_takes_seeds_hiding_the_mouse_in_the_right_drawer():
    seeds = fault_seeds("hidden_in_last_drawer", 3)
    assert len(set(seeds)) == 3
    assert all(load_scenario("find_mouse", seed=s).hidden_in == LAST_SEARCHED_DRAWER for s in seeds)
    other = next(s for s in range(20) if s not in seeds)
    with pytest.raises(ConfigError, match="does not fit find_mouse seed"):
        load_faulted("hidden_in_last_drawer", other)


def test_camera_faults_blank_one_second_and_add_five_millimetres_of_depth_noise():
    starts = set()
    for seed in range(3):
        cf = load_faulted("camera_dropout", seed).world.camera_faults
        ((a, b),) = cf.dropouts
        assert b - a == pytest.approx(1.0)
        starts.add(a)
    assert len(starts) == 3  # the seed moves the blackout across the task
    assert load_faulted("depth_noise", 0).world.camera_faults.depth_noise_m == pytest.approx(0.005)


def test_unknown_fault_or_wrong_scenario_is_a_config_error():
    with pytest.raises(ConfigError, match=r"unknown fault 'meteor' \(known: target_moved"):
        load_faulted("meteor", 0)
    with pytest.raises(ConfigError, match="applies to scenario 'dynamic_pick_place', not 'find_mouse'"):
        apply_fault("camera_dropout", load_scenario("find_mouse"))


@pytest.mark.slow
def test_bench_rejects_an_unknown_fault_case_with_exit_2():
    p = run_cli("vlinbt.bench", "faults", "--faults", "meteor", "--motion", "ik")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "--faults: unknown case(s) meteor" in p.stderr


@pytest.mark.slow
def test_item_knocked_from_gripper_is_replanned_and_the_run_succeeds_with_files_written(tmp_path):
    from vlinbt.bench.fault_runs import run_one

    row = run_one(("item_knocked_from_gripper", 0, "ik", None, str(tmp_path)))
    assert row["traceback"] is None, row["traceback"]
    assert row["success"], row["failure"]
    assert row["disturbances_fired"] == [1, 1]  # the knock happened
    assert row["replan_reasons"][0] == "grasp-slipped"
    assert row["ended_well"] and row["report_written"] and row["rrd_written"]
    report = json.loads((tmp_path / "item_knocked_from_gripper-0.json").read_text())
    assert report["success"] and len(report["plans"]) == len(report["replans"]) + 1
    assert np.isfinite(report["sim_time_s"]) and report["sim_time_s"] < 90

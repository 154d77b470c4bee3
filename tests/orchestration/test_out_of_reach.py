"""A target moved beyond every arm's reach is not chased: the reaching leaf fails with ``out-of-reach``,
naming the item and its distance, within a perception frame or two of the move, escalates once, and the
run ends with that reason and no collision."""

from __future__ import annotations

import copy

import pytest

from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import load_scenario
from vlinbt.sim import Disturbance
from vlinbt.sim.panda import REACH_M


@pytest.mark.slow
def test_a_remote_moved_out_of_every_reach_fails_out_of_reach_once_without_a_chase():
    sc = load_scenario("dynamic_pick_place", seed=0)
    sc = copy.deepcopy(sc)
    move_at = 1.0  # the park prelude is done, the grasp reach is under way
    # injected after loading, as a fault: the loader refuses scripted moves out of every reach
    sc.world.disturbances = [Disturbance("remote", at_s=move_at, move_to=(0.95, -0.62, 0.0))]
    rep = Executor(sc, RunOptions(seed=0, motion="ik", telemetry=False)).run()
    assert not rep.success
    assert rep.collisions == 0
    out = [r for r in rep.replans if r["reason"] == "out-of-reach"]
    assert len(out) == 1, rep.replans
    assert "remote" in out[0]["text"] and f"beyond its reach ({REACH_M:.2f} m)" in out[0]["text"]
    # the replan found nothing to do, so the run ended at the failure: its sim time is the failure's
    assert rep.sim_time_s - move_at <= 0.3, (
        rep.sim_time_s
    )  # a camera frame (0.1 s) + 0.2 s, not the 8 s timeout
    assert "after out-of-reach" in rep.failure

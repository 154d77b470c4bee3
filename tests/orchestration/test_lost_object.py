"""A target knocked off the desk is not grasped again at its last estimate: the cameras look where it was
and do not see it, so the reaching leaf fails with ``target-lost`` and the replan no longer places it on
the desk (it searches from what is seen: the drawers)."""

from __future__ import annotations

import copy

import pytest

from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import load_scenario
from vlinbt.sim import Disturbance


@pytest.mark.slow
def test_a_remote_knocked_off_the_desk_is_not_grasped_again_at_its_last_estimate():
    sc = copy.deepcopy(load_scenario("stow_remote", seed=0))
    knock_at = 1.0  # the park prelude is done, the left hand is on its way to the remote
    # injected after loading, as a fault: the loader refuses scripted moves off the desk
    sc.world.disturbances = [Disturbance("remote", at_s=knock_at, move_to=(0.30, 1.10, 0.0))]
    lines: list[str] = []
    rep = Executor(sc, RunOptions(seed=0, motion="ik", telemetry=False, log=lines.append)).run()
    assert not rep.success and rep.collisions == 0
    reasons = [str(r["reason"]) for r in rep.replans]
    # one failure at the stale estimate (the hand may already have closed on the empty spot), then the
    # cameras' looks contradict it: target-lost once, not once per grasp
    assert reasons.count("target-lost") == 1, rep.replans
    at = reasons.index("target-lost")
    assert at <= 1 and set(reasons[:at]) <= {"grasp-failed"}, rep.replans
    assert "remote" in rep.replans[at]["text"] and "not where it was estimated" in rep.replans[at]["text"]
    # the plans after the loss never pick the remote from the desk again: they search for it
    later = rep.plans[at + 1 :]
    assert later, (rep.failure, lines)
    assert not any("(pick left remote desk)" in p or "(pick right remote desk)" in p for p in later), later
    assert all(any(s.startswith(("(open-drawer", "(inspect")) for s in p) for p in later), later

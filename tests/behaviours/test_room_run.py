"""Two items side by side in one drawer, the mouse 1.2 cm from the drawer's wall (two_in_one_drawer, seed 1):
the pick slides them apart first (MakeRoom), so neither finger lands on the wall's top or on the other item
and pushes the drawer shut; the run succeeds with no collision and no failed reach. Real PyBullet, real
Fast Downward, the default motion."""

from __future__ import annotations

import pytest

from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import load_scenario


@pytest.mark.slow
def test_two_items_side_by_side_in_a_drawer_are_slid_apart_and_both_picked():
    sc = load_scenario("two_in_one_drawer", seed=1)
    rep = Executor(sc, RunOptions(seed=1, telemetry=False)).run()
    assert rep.success, (rep.failure, rep.replans)
    assert rep.collisions == 0
    # the only replan is the search's (the items are not in the first drawer looked into): no reach timed
    # out beside the wall, no grasp failed
    assert {str(r["reason"]) for r in rep.replans} <= {"not-found"}, rep.replans
    assert rep.goal and all(g["holds"] for g in rep.goal)

"""Partial-order execution in a real run: with two goals, each arm starts its next step the tick its own
step ends, instead of waiting, holding the item, for the other arm's step of the same plan group."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import load_scenario


class StepTimes:
    """A tick observer: the tick each plan step's subtree first ran and first succeeded."""

    def __init__(self, labels: list[str]):
        self.labels = set(labels)
        self.started: dict[str, int] = {}
        self.done: dict[str, int] = {}
        self.tree = None

    def on_tree(self, tree) -> None:
        self.tree = tree

    def on_step(self, tick, sim_time, frames) -> None:
        pass

    def on_tick(self, tick, tick_start) -> None:
        for node in self.tree.root.iterate():
            if node.name in self.labels and isinstance(node, py_trees.composites.Sequence):
                if node.status in (Status.RUNNING, Status.SUCCESS):
                    self.started.setdefault(node.name, tick)
                if node.status == Status.SUCCESS:
                    self.done.setdefault(node.name, tick)


@pytest.mark.slow
def test_two_goals_left_arm_places_the_mouse_as_soon_as_it_holds_it():
    pick_l, place_l = "(pick left mouse desk)", "(place left mouse mouse_pad)"
    pick_r, put_r = "(pick right remote desk)", "(put-in right remote box)"
    times = StepTimes([pick_l, place_l, pick_r, put_r])
    rep = Executor(
        load_scenario("two_goals", seed=0), RunOptions(seed=0, telemetry=False, observers=[times])
    ).run()
    assert rep.success, rep.failure
    # no contact the robots sense; the one collision counted is the arms pressed together as both start
    # (left panda_link6 on right panda_link5, ~600 N at t = 1.8 s: the line prior checks each arm's line
    # against where the other arm is, not where it goes; RunReport.arm_presses)
    assert rep.collisions == rep.arm_presses <= 1 and not rep.replans
    assert rep.plan == [pick_r, pick_l, place_l, put_r]  # the plan this test is about
    # each arm's next step starts the tick after its pick succeeded (a pick ends holding the item)
    assert times.started[place_l] - times.done[pick_l] <= 1, (times.started, times.done)
    assert times.started[put_r] - times.done[pick_r] <= 1, (times.started, times.done)
    # and the arm that finished its pick first did not wait for the other's pick (the old Parallel did)
    first, second = sorted([(times.done[pick_l], place_l), (times.done[pick_r], put_r)])
    assert times.started[first[1]] < second[0], (times.started, times.done)

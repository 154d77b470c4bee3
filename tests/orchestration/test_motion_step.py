"""The motion step tells the planner about the other moving arm: one planner call per tick carries every
moving arm's goal (its planned occupancy), and a second arm in the same tick takes its step from that call
rather than advancing the planner's history twice."""

from __future__ import annotations

import numpy as np

from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.motion_step import step_toward
from vlinbt.scenario import load_scenario
from vlinbt.sim import World


class RecordingPlanner:
    """Steps every arm with a target by a fixed small dq and records the targets of each call."""

    closed_loop = True

    def __init__(self):
        self.calls: list[list] = []

    def reset(self, arm=None) -> None:
        pass

    def take_planning_time(self) -> float:
        return 0.0

    def act(self, arms, targets):
        self.calls.append(list(targets))
        return [np.full(7, 0.001) if t is not None else np.zeros(7) for t in targets]


def _goal(x: float):
    return np.array([x, 0.0, 0.3]), np.array([1.0, 0.0, 0.0, 0.0])


def test_both_arms_moving_share_one_planner_call_that_knows_both_goals():
    sc = load_scenario("two_goals", seed=0)
    world = World(sc.world, seed=0)
    try:
        planner, tick = RecordingPlanner(), [0]
        ctx = RunContext(world.robots, None, planner, lambda: 0.0, lambda: tick[0], 1 / 30)
        step_toward(ctx, "left", _goal(0.3))  # tick 0: the right arm has not moved yet
        assert planner.calls[-1][1] is None
        step_toward(ctx, "right", _goal(0.4))  # same tick: the left arm was planned already, not again
        assert len(planner.calls) == 2 and planner.calls[-1][0] is None
        tick[0] = 1
        step_toward(ctx, "left", _goal(0.31))
        step_toward(ctx, "right", _goal(0.401))  # a carrot a mm on: taken from the left arm's call
        assert len(planner.calls) == 3
        both = planner.calls[-1]
        assert np.allclose(both[0][0], [0.31, 0, 0.3]) and np.allclose(both[1][0], [0.4, 0, 0.3])
        tick[0] = 3  # the right arm stopped two ticks ago: it is standing, not moving toward its goal
        step_toward(ctx, "left", _goal(0.32))
        assert planner.calls[-1][1] is None
    finally:
        world.close()

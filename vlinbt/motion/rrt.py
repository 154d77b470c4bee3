"""OMPL RRT-Connect (``vlinbt.policy.rrt_connect.RRTConnectPlanner``) behind the ``vlinbt.ports.MotionPlanner`` port."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vlinbt.ports import Target
from vlinbt.sim.panda import ArmState

__all__ = ["TimedRRT"]


class TimedRRT:
    """RRT-Connect that charges its planning time to the robot: ``take_planning_time()`` says how long the
    arms must wait for the plans made since the last call.

    The time charged is the planner's CPU time (``RRTConnectPlanner.last_plan_s``), so the sim time a run
    takes does not depend on the machine's load; ``planning_wall_s`` adds up the wall clock."""

    closed_loop = False  # plans once per goal: Reach gives it the goal, not a moving carrot

    def __init__(self, n_arms: int):
        from vlinbt.policy.rrt_connect import RRTConnectPlanner

        self.planner = RRTConnectPlanner(n_arms=n_arms)
        self.plans = 0
        self.planning_s = 0.0
        self.planning_wall_s = 0.0
        self._pending = 0.0

    def reset(self, arm: int | None = None) -> None:
        self.planner.reset(arm)

    def act(self, arms: Sequence[ArmState], targets: Sequence[Target]) -> list[np.ndarray]:
        before = self.planner.plan_count
        out = self.planner.act(arms, targets)
        if self.planner.plan_count != before:
            self.plans += 1
            self.planning_s += self.planner.last_plan_s
            self.planning_wall_s += self.planner.last_plan_wall_s
            self._pending += self.planner.last_plan_s
        return out

    def take_planning_time(self) -> float:
        t, self._pending = self._pending, 0.0
        return t

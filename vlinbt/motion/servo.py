"""Analytic motion planners behind the ``vlinbt.ports.MotionPlanner`` port, for baselines and comparisons.

``IkServo`` re-solves PyBullet IK from the current joints every tick and steps at most MAX_DELTA_Q toward
the solution (closed loop). ``Waypoints`` executes a precomputed joint path open loop: it is planned once
per goal and never looks again, as the VLA-only and VLIN-RRT baselines do. The RL policy
(``vlinbt.policy.ReachPolicy``) is the default planner of a run.
"""

from __future__ import annotations

import numpy as np

from vlinbt.ports import RobotIO, Target
from vlinbt.sim.panda import MAX_DELTA_Q, ArmState

__all__ = ["IkServo", "Waypoints"]


class IkServo:
    """Closed-loop resolved IK: one IK solve per arm per tick, seeded at the current joints."""

    closed_loop = True

    def __init__(self, robots: RobotIO):
        self.robots = robots

    def reset(self, arm: int | None = None) -> None:
        pass

    def take_planning_time(self) -> float:
        return 0.0  # one IK solve per tick is part of the tick

    def act(self, arms: list[ArmState], targets: list[Target]) -> list[np.ndarray]:
        out = []
        for name, state, target in zip(self.robots.names, arms, targets):
            if target is None:
                out.append(np.zeros(7))
                continue
            q_goal = self.robots.inverse_kinematics(name, target[0], target[1])
            out.append(np.clip(q_goal - state.q, -MAX_DELTA_Q, MAX_DELTA_Q))
        return out


class Waypoints:
    """Open-loop joint interpolation toward a goal planned once (re-planned only when the goal changes
    by more than ``replan_m``, at a cost in planning time that the caller measures)."""

    closed_loop = False  # plans once per goal: Reach gives it the goal, not a moving carrot

    def __init__(self, robots: RobotIO, replan_m: float = 0.005):
        self.robots = robots
        self.replan_m = replan_m
        self._plans: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.plans_made = 0

    def reset(self, arm: int | None = None) -> None:
        if arm is None:
            self._plans.clear()
        else:
            self._plans.pop(arm, None)

    def take_planning_time(self) -> float:
        return 0.0  # an IK solve per goal, not charged to the robot

    def act(self, arms: list[ArmState], targets: list[Target]) -> list[np.ndarray]:
        out = []
        for i, (name, state, target) in enumerate(zip(self.robots.names, arms, targets)):
            if target is None:
                out.append(np.zeros(7))
                continue
            plan = self._plans.get(i)
            if plan is None or np.linalg.norm(plan[0] - target[0]) > self.replan_m:
                q_goal = self.robots.inverse_kinematics(name, target[0], target[1], iterations=200)
                plan = (np.asarray(target[0]).copy(), q_goal)
                self._plans[i] = plan
                self.plans_made += 1
            out.append(np.clip(plan[1] - state.q, -MAX_DELTA_Q, MAX_DELTA_Q))
        return out

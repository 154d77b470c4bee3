"""Joint-space motions shared by the planners and the experts: capped joint steps, densified waypoint
paths, and OMPL RRT-Connect paths checked in a ``CollisionWorld``.

Planning time counts the planning thread's CPU time (``cpu_time_limit``), not the wall clock, so what a
plan costs and how far it gets do not depend on what else the machine runs.
"""

from __future__ import annotations

import time

import numpy as np

from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = ["scale_step", "densify", "cpu_time_limit", "joint_space_setup", "plan_joint_path"]


def scale_step(d: np.ndarray, limit: float = MAX_DELTA_Q) -> np.ndarray:
    """Scale rows of joint differences so the largest joint change is at most ``limit``."""
    n = np.abs(d).max(axis=-1, keepdims=True)
    return d * np.minimum(1.0, limit / np.maximum(n, 1e-12))


def densify(pts: np.ndarray, limit: float = MAX_DELTA_Q) -> np.ndarray:
    """Interpolate a waypoint path (steps, ...) so consecutive points differ by at most ``limit`` per joint."""
    dense = [pts[0]]
    for p0, p1 in zip(pts[:-1], pts[1:]):
        steps = max(1, int(np.ceil(np.abs(p1 - p0).max() / limit)))
        dense.extend(p0 + (p1 - p0) * (i / steps) for i in range(1, steps + 1))
    return np.array(dense)


def cpu_time_limit(seconds: float):
    """An OMPL termination condition that holds once the calling thread has used ``seconds`` of CPU
    time from now (OMPL evaluates it in the thread that plans)."""
    from ompl import base as ob

    end = time.thread_time() + seconds
    return ob.PlannerTerminationCondition(lambda: time.thread_time() >= end)


def joint_space_setup(n_arms: int):
    """OMPL's joint space of ``n_arms`` Pandas (7 joints each, within the joint limits) and a SimpleSetup."""
    from ompl import base as ob
    from ompl import geometric as og

    dim = 7 * n_arms
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for j in range(n_arms):
        for k in range(7):
            bounds.setLow(7 * j + k, float(JOINT_LOWER[k]))
            bounds.setHigh(7 * j + k, float(JOINT_UPPER[k]))
    space.setBounds(bounds)
    return space, og.SimpleSetup(space)


def plan_joint_path(
    world: CollisionWorld,
    copy: int,
    start: np.ndarray,
    goal: np.ndarray,
    time_limit: float = 0.5,
    resolution: float = 0.02,
    max_iterations: int | None = None,
) -> np.ndarray | None:
    """RRT-Connect in the joint space of all arms of one copy of ``world``, start/goal (n_arms, 7).

    Returns the densified path (steps, n_arms, 7) from start to goal (consecutive points at most
    MAX_DELTA_Q apart on every joint; segments checked every ``resolution`` rad of joint-space distance
    by OMPL), or None when no exact solution is found in ``time_limit`` s. With ``max_iterations`` the
    search stops after that many iterations instead, however long they take: the same search on a busy
    machine as on an idle one (OMPL's sampling is the same too once ``ompl.util.RNG.setSeed`` was called
    before the process's first plan). The copy's joints are restored to ``start`` afterwards.
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    n = start.shape[0]
    dim = 7 * n
    space, ss = joint_space_setup(n)

    def to_q(s) -> np.ndarray:
        return np.array([s[i] for i in range(dim)]).reshape(n, 7)

    def valid(s) -> bool:
        q = to_q(s)
        for a in range(n):
            world.set_q(copy, a, q[a])
        return not world.collisions([copy])[copy].any()

    ss.setStateValidityChecker(valid)
    space.setup()
    ss.getSpaceInformation().setStateValidityCheckingResolution(resolution / space.getMaximumExtent())
    s0, s1 = space.allocState(), space.allocState()
    for i, v in enumerate(np.asarray(start, float).ravel()):
        s0[i] = float(v)
    for i, v in enumerate(np.asarray(goal, float).ravel()):
        s1[i] = float(v)
    ss.setStartAndGoalStates(s0, s1)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    try:
        if max_iterations is None:
            solved = ss.solve(time_limit)
        else:
            checks = iter(range(max_iterations))  # RRT-Connect checks the condition once an iteration
            solved = ss.solve(ob.PlannerTerminationCondition(lambda: next(checks, None) is None))
        out = None
        if bool(solved) and str(solved) == "Exact solution":
            path = ss.getSolutionPath()
            ps = og.PathSimplifier(ss.getSpaceInformation())
            # Two cheap shortcutting passes (simplifySolution's full loop costs ~5x the search here).
            ps.reduceVertices(path)
            ps.ropeShortcutPath(path)
            pts = np.array([to_q(path.getState(i)) for i in range(path.getStateCount())])
            out = densify(pts)
    finally:
        for a in range(n):
            world.set_q(copy, a, start[a])
    return out

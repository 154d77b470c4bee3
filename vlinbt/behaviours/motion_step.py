"""One motion-planner action for one arm: the step every leaf that moves a hand takes each tick."""

from __future__ import annotations

import time

import numpy as np

from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.targets import Pose
from vlinbt.policy import kinematics as kin

__all__ = ["step_toward", "capped_step"]


def capped_step(q: np.ndarray, dq: np.ndarray, cap_m: float) -> np.ndarray:
    """dq scaled down so that the hand moves at most ``cap_m`` (its displacement by forward kinematics)."""
    pos, _ = kin.fk(np.stack([q, q + dq]))
    moved = float(np.linalg.norm(pos[1] - pos[0]))
    return dq * (cap_m / moved) if moved > cap_m else dq


def step_toward(ctx: RunContext, arm: str, goal: Pose, max_speed: float | None = None) -> None:
    """Ask the motion planner for ``arm``'s joint step toward ``goal`` (the other arms get no target) and
    command it; with ``max_speed`` (m/s) the hand moves no faster. The planner call's wall time goes to
    ``ctx.stats.policy_ms``."""
    i = ctx.arm_index(arm)
    targets: list[Pose | None] = [None] * len(ctx.arm_names)
    targets[i] = goal
    t = time.perf_counter()
    states = ctx.robots.states()
    dq = ctx.motion.act(states, targets)[i]
    ctx.stats.policy_ms.append((time.perf_counter() - t) * 1000.0)
    if max_speed is not None:
        dq = capped_step(states[i].q, dq, max_speed * ctx.control_dt)
    ctx.robots.move_by(arm, dq)

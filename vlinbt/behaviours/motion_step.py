"""One motion-planner action for one arm: the step every leaf that moves a hand takes each tick.

The planner hears every arm that is moving, not only the one asking: an arm that moved toward a goal in
the tick before (its leaf asked then) is passed with that goal, so a planner that plans around the other
arm (the learned policy reads the other arm's links and, when it has a goal, its path ahead) knows its
current and planned occupancy, as in the two-arm WsReach tasks it was trained on. One planner call per tick
serves every arm: a second leaf in the same tick takes its arm's step from that call (planned toward its
goal of the tick before, a carrot a few mm behind) instead of advancing the planner's history twice.
"""

from __future__ import annotations

import time

import numpy as np

from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.targets import Pose
from vlinbt.policy import kinematics as kin

__all__ = ["step_toward", "capped_step"]

SAME_GOAL_M = 0.05  # a goal this close to the one planned this tick takes that plan (the policy's own
# history restarts only when its target jumps farther)


def _near(a: Pose, b: Pose) -> bool:
    return float(np.linalg.norm(np.asarray(a[0]) - np.asarray(b[0]))) < SAME_GOAL_M


def capped_step(q: np.ndarray, dq: np.ndarray, cap_m: float) -> np.ndarray:
    """dq scaled down so that the hand moves at most ``cap_m`` (its displacement by forward kinematics)."""
    pos, _ = kin.fk(np.stack([q, q + dq]))
    moved = float(np.linalg.norm(pos[1] - pos[0]))
    return dq * (cap_m / moved) if moved > cap_m else dq


def step_toward(ctx: RunContext, arm: str, goal: Pose, max_speed: float | None = None) -> None:
    """Ask the motion planner for ``arm``'s joint step toward ``goal`` (with the other moving arms' goals,
    see the module's doc) and command it; with ``max_speed`` (m/s) the hand moves no faster. The planner
    call's wall time goes to ``ctx.stats.policy_ms``."""
    i, tick = ctx.arm_index(arm), ctx.tick()
    ctx.motion_goals[arm] = (tick, goal)
    states = ctx.robots.states()
    done = ctx.motion_tick
    if done is not None and done[0] == tick and done[1][i] is not None and _near(done[1][i], goal):
        dq = done[2][i]  # planned in this tick's call, with the other arm
    else:
        planned_now = done[1] if done is not None and done[0] == tick else [None] * len(ctx.arm_names)
        targets: list[Pose | None] = [None] * len(ctx.arm_names)
        for j, other in enumerate(ctx.arm_names):
            last = ctx.motion_goals.get(other)
            # an arm already planned this tick is not planned again (its history would advance twice)
            if j != i and last is not None and last[0] >= tick - 1 and planned_now[j] is None:
                targets[j] = last[1]
        targets[i] = goal
        t = time.perf_counter()
        steps = ctx.motion.act(states, targets)
        ctx.stats.policy_ms.append((time.perf_counter() - t) * 1000.0)
        ctx.motion_tick = (tick, targets, steps)
        dq = steps[i]
    if max_speed is not None:
        dq = capped_step(states[i].q, dq, max_speed * ctx.control_dt)
    ctx.robots.move_by(arm, dq)

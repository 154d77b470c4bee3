"""``KeepClear``: an arm that waits for another arm's step keeps its hand out of that arm's way.

Two arms of one desk share the space between them. An arm whose chain waits (for a drawer the other arm
opens, say) would otherwise stand wherever its last step left it, often holding an item right beside the
other arm's work: the other hand, rising from a drawer's pull tab, then meets it, and the motion layer
finds no branch clear of it. What the other arms occupy is read from their state and from where each hand
is headed (``RunContext.headed``: the running motion leaf's goal, a pull's end), the straight segment
between the two standing for its path.
"""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from vlinbt.behaviours.base import GoalLeaf
from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.motion_step import step_toward
from vlinbt.behaviours.registry import register

__all__ = ["KeepClear", "clear_shift", "HAND_CLEAR_M", "MAX_SHIFT_M"]

# horizontal distance a waiting hand keeps from another hand and its path: two top-down Panda hands are
# about 20 cm long across their fingers, so two hands side by side, both turned across the line between
# them, touch at 20 cm centre to centre
HAND_CLEAR_M = 0.24
MAX_SHIFT_M = 0.15  # a waiting hand moves at most this far from where its wait began (it stays in reach)
_SEARCH_STEP_M = 0.005
_MOVE_MIN_M = 0.01  # a hand this little short of clear stays put
_MARGIN_M = 0.01  # and one that moves goes this much farther, so that it does not move again at once


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Horizontal distance from point ``p`` to the segment ``a``-``b`` (x, y only)."""
    ab = b[:2] - a[:2]
    span = float(ab @ ab)
    t = 0.0 if span < 1e-12 else min(1.0, max(0.0, float((p[:2] - a[:2]) @ ab) / span))
    return float(np.hypot(*(p[:2] - a[:2] - t * ab)))


def clear_shift(
    ctx: RunContext, arm: str, pos: np.ndarray, clear_m: float = HAND_CLEAR_M, limit: float = MAX_SHIFT_M
) -> np.ndarray:
    """The horizontal move (world, m) that brings ``arm``'s hand at ``pos`` ``clear_m`` from every other arm's
    hand and the segment to where that hand is headed, along the line from the other arm's base to this
    arm's (toward its own side of the desk), at most ``limit``; zero when it is clear already."""
    own = ctx.robots.state(arm)
    move = np.zeros(3)
    for other in ctx.arm_names:
        if other == arm:
            continue
        o = ctx.robots.state(other)
        a = np.asarray(o.ee_pos, float)
        b = np.asarray(ctx.headed.get(other, a), float)
        away = np.zeros(3)
        away[:2] = np.asarray(own.base_pos, float)[:2] - np.asarray(o.base_pos, float)[:2]
        norm = math.hypot(away[0], away[1])
        if norm < 1e-9:
            continue
        away /= norm
        room = limit - float(np.linalg.norm(move))
        s = 0.0
        while _segment_distance(pos + move + s * away, a, b) < clear_m and s < room:
            s += _SEARCH_STEP_M
        move = move + min(s, max(room, 0.0)) * away
    return move


@register("KeepClear")
class KeepClear(GoalLeaf):
    """While ``arm`` waits, keep its hand ``clear_m`` horizontally from every other arm's hand and that hand's
    path (``clear_shift``): when one comes closer, the hand moves away toward its own side, at its height
    and orientation, by at most MAX_SHIFT_M from where the wait began; otherwise it stands still.

    Never succeeds: it runs beside the wait (the executor's ``keep_clear_while_waiting``), which ends it.
    FAILURE on a collision, or when the held item slips out of the hand."""

    def __init__(self, name: str, arm: str, clear_m: float = HAND_CLEAR_M, tolerance: float = 0.01):
        super().__init__(name)
        self.arm, self.clear_m, self.tolerance = arm, clear_m, tolerance
        self.goal = None

    def initialise(self) -> None:
        state = self.ctx.robots.state(self.arm)
        self.anchor, self.quat = state.ee_pos.copy(), state.ee_quat.copy()
        self.holding = self.ctx.holding.get(self.arm)
        self.goal = None
        self.feedback_message = f"{self.arm}: waiting, clear of the other arms"

    def update(self) -> Status:
        ctx, arm = self.ctx, self.arm
        state = ctx.robots.state(arm)
        if (hit := self.collided("while waiting", item=self.holding)) is not None:
            return hit
        if (slip := self.slipped(self.holding, state.finger_width)) is not None:
            return slip
        if self.goal is None:
            used = float(np.linalg.norm(state.ee_pos[:2] - self.anchor[:2]))
            move = clear_shift(ctx, arm, state.ee_pos, self.clear_m, MAX_SHIFT_M - used)
            dist = float(np.linalg.norm(move))
            if dist < _MOVE_MIN_M:
                return Status.RUNNING
            extra = min(_MARGIN_M, MAX_SHIFT_M - used - dist)
            self.goal = state.ee_pos + move * (1.0 + max(0.0, extra) / dist), self.quat
            ctx.headed[arm] = self.goal[0].copy()
            ctx.motion.reset(ctx.arm_index(arm))
            self.feedback_message = f"{arm}: moving {dist * 100:.0f} cm out of the other arm's way"
        if float(np.linalg.norm(state.ee_pos - self.goal[0])) <= self.tolerance:
            ctx.robots.hold(arm)
            self.goal = None
            self.feedback_message = f"{arm}: waiting, clear of the other arms"
            return Status.RUNNING
        step_toward(ctx, arm, self.goal)
        return Status.RUNNING

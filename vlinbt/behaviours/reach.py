"""``Reach``: bring one arm's grasp frame to a target pose with the motion planner."""

from __future__ import annotations

import math
import time

import numpy as np
from py_trees.common import Status

from vlinbt.behaviours.base import GoalLeaf
from vlinbt.behaviours.context import FailureReason
from vlinbt.behaviours.motion_step import step_toward
from vlinbt.behaviours.registry import register
from vlinbt.behaviours.targets import Pose, TargetSpec
from vlinbt.geometry import distance, floats, quat_angle_between
from vlinbt.sim.panda import REACH_M

__all__ = ["Reach", "APPROACH_FLOOR_M_S"]

APPROACH_FLOOR_M_S = 0.005  # Reach's approach_speed cap never goes below this (it would never arrive)
CLIMB_SLACK_M = 0.01  # climb_first: a hand this close below the goal's height crosses at once
SLIDE_LIFT_M = 0.008  # slide_first: the hand rises at most this much while it slides across
SLIDE_DONE_M = 0.002  # and slides until this close to the goal's x, y, then rises
# or once the slide has stopped closing in for SLIDE_STALL_S: something holds the item back (it drags on
# the desk), and pressing on across only twists it in the hand and the hand away from the goal
SLIDE_STALL_S = 0.5
SLIDE_RISE_LEAD_M = 0.03  # rising after the slide, the hand is led up this far over itself at a time


def _within(pos, goal, xy: float, z: float) -> bool:
    (px, py, pz), (gx, gy, gz) = floats(pos)[:3], floats(goal)[:3]
    dx, dy, dz = px - gx, py - gy, pz - gz
    return dx * dx + dy * dy <= xy * xy and abs(dz) <= z


def _pose_error(state, goal: Pose) -> tuple[float, float]:
    return distance(state.ee_pos, goal[0]), quat_angle_between(state.ee_quat, goal[1])


@register("Reach")
class Reach(GoalLeaf):
    """Bring one arm's grasp frame to a target pose with the motion planner (the RL policy by default).

    SUCCESS within ``tolerance`` m and ``orient_tolerance`` rad, or, with ``settle_tolerance``, within that
    looser horizontal distance (and ``settle_z`` vertically, default the same; orientation within
    ``settle_orient_tolerance``, default ``orient_tolerance``) once the hand has stopped
    getting closer for ``settle_s`` (the policy has converged short of the tight tolerance, or something
    below the hand stops it); FAILURE on timeout, collision, lost target or (with ``holding``) when the
    held item slips out. ``retarget()`` swaps the goal mid-motion
    without resetting the policy: the guard calls it when perception reports the target moved.

    With ``descend_lead`` the goal is approached from straight above, as a carrot: the policy is given
    the point over the goal at most ``descend_lead`` m below the hand, and no lower than the hand while
    the hand is more than ``2 * descend_align`` m off the goal horizontally (full descent within
    ``descend_align``, linear between). A held item then comes down onto its place instead of swinging
    in on the policy's own path, which drags it across a box's rim or a pad's edge. Only a closed-loop
    motion planner gets the carrot: one that plans a path once per goal (``closed_loop = False``: the
    open-loop baselines) is given the goal itself.

    With ``climb_first`` as well, a hand below the goal and off it horizontally first rises straight up to
    the goal's height (the carrot over the hand), then crosses: a held item is not dragged diagonally up
    into what stands between (a drawer's front, on the way into it).

    With ``slide_first`` a goal off to the side of where the hand started (a lift that first draws the held
    item out from under a drawer's pull tab: ``targets``) is reached across first, the hand no more than
    SLIDE_LIFT_M above its start, then up, led SLIDE_RISE_LEAD_M at a time straight over the goal's x, y.

    With ``approach_speed`` (m/s) the hand slows down as it closes in, whatever the motion planner asks
    for (a residual actor's straight step is normalised: it keeps the joint limit, ~35 cm/s at the hand,
    until it is at its goal): within ``approach_zone`` m of the goal its speed is capped at
    ``approach_speed`` times the share of the zone still to go (never below ``APPROACH_FLOOR_M_S``), the
    joint step scaled down to fit (its hand displacement from the arm's forward kinematics). The set-downs
    of Place and PutIn use it, so that the item meets its support gently.
    """

    def __init__(
        self,
        name: str,
        arm: str,
        target: TargetSpec,
        tolerance: float = 0.01,
        orient_tolerance: float = 0.1,
        timeout_s: float | None = None,
        holding: str | None = None,
        settle_tolerance: float | None = None,
        settle_s: float = 0.4,
        settle_z: float | None = None,
        settle_orient_tolerance: float | None = None,
        descend_lead: float | None = None,
        descend_align: float = 0.01,
        approach_speed: float | None = None,
        approach_zone: float = 0.03,
        climb_first: bool = False,
        slide_first: bool = False,
    ):
        super().__init__(name)
        self.arm = arm
        self.target = target
        self.tolerance = tolerance
        self.orient_tolerance = orient_tolerance
        self.timeout_s = timeout_s
        self.holding = holding
        if settle_tolerance is not None and settle_tolerance < tolerance:
            raise ValueError(f"{name}: settle_tolerance {settle_tolerance} is below tolerance {tolerance}")
        self.settle_tolerance = settle_tolerance
        self.settle_s = settle_s
        self.settle_z = settle_z if settle_z is not None else settle_tolerance
        self.settle_orient = orient_tolerance if settle_orient_tolerance is None else settle_orient_tolerance
        if self.settle_orient < orient_tolerance:
            raise ValueError(
                f"{name}: settle_orient_tolerance {self.settle_orient} is below orient_tolerance {orient_tolerance}"
            )
        if descend_lead is not None and (descend_lead <= 0 or descend_align <= 0):
            raise ValueError(f"{name}: descend_lead and descend_align must be > 0 m")
        self.descend_lead = descend_lead
        self.descend_align = descend_align
        if approach_speed is not None and (approach_speed <= 0 or approach_zone <= 0):
            raise ValueError(f"{name}: approach_speed and approach_zone must be > 0")
        self.approach_speed, self.approach_zone = approach_speed, approach_zone
        self.climb_first, self.slide_first = climb_first, slide_first
        self._slid = False
        self._slide_best = (float("inf"), 0.0)
        self._best = (float("inf"), 0.0)  # (closest distance so far, when)
        self.goal: Pose | None = None
        self.first_action_tick: int | None = None
        self.pending_retarget: dict | None = None  # the guard's log entry, completed by the next action

    def initialise(self) -> None:
        self.start = self.ctx.robots.state(self.arm)
        self.t0 = self.now()
        self.goal = self.target.resolve(self.ctx, self.arm, self.start)
        self._headed()
        self._best = (float("inf"), self.t0)
        self.ctx.motion.reset(self.ctx.arm_index(self.arm))
        self._slid = False
        self._slide_best = (float("inf"), self.t0)  # (closest across so far, when)
        self.feedback_message = f"{self.arm}: {self.target.describe()}"

    def _headed(self) -> None:
        """Say where the hand is headed (``RunContext.headed``), for the other arms to keep clear of."""
        if self.goal is not None:
            self.ctx.headed[self.arm] = np.asarray(self.goal[0], float).copy()

    def concerns(self) -> dict[str, str | None]:
        """The item and the place this reach is about (what its failures name): the item to grasp, else
        the held one; the drawer, surface or container the target is on."""
        kind, subject = self.target.kind, self.target.subject
        if kind == "grasp":
            return {"item": subject, "place": None}
        if kind in ("handle", "place_on", "put_in", "out_of"):
            return {"item": self.holding or self.target.item, "place": subject}
        return {"item": self.holding, "place": None}

    def retarget(self, min_shift_m: float = 1e-4) -> bool:
        """Re-resolve the goal from perception; True when it moved (the policy keeps its state)."""
        new = self.target.resolve(self.ctx, self.arm, self.start)
        if new is None or self.goal is None:
            return False
        shift = distance(new[0], self.goal[0])
        if shift < min_shift_m and quat_angle_between(new[1], self.goal[1]) < 0.02:
            return False
        self.goal = new
        self._headed()
        if self.settle_tolerance is None or shift >= self.settle_tolerance:
            # A goal that moved less than the settle tolerance keeps the settle clock: a target that
            # creeps because the held item drags it (a pad pushed along) would otherwise never settle.
            self._best = (float("inf"), self.now())
        self.first_action_tick = None
        return True

    def update(self) -> Status:
        ctx, arm = self.ctx, self.arm
        timeout = self.timeout_s or ctx.limits.get("reach_timeout_s", 8.0)
        if self.goal is None:
            self.goal = self.target.resolve(ctx, arm, self.start)
            self._headed()
            if self.goal is None:
                if self.now() - self.t0 > ctx.limits.get("target_lost_s", 2.0):
                    return self.failed(
                        FailureReason.TARGET_LOST,
                        f"{arm}: cannot locate {self.target.subject}",
                        **self.concerns(),
                    )
                self.feedback_message = f"{arm}: waiting to see {self.target.subject}"
                return Status.RUNNING
        state = ctx.robots.state(arm)
        if self.target.watch is not None:  # a perceived target can be moved out of every reach
            away = math.hypot(self.goal[0][0] - state.base_pos[0], self.goal[0][1] - state.base_pos[1])
            if away > REACH_M:
                return self.failed(
                    FailureReason.OUT_OF_REACH,
                    f"{arm}: {self.target.subject} is {away:.2f} m from the {arm} arm's base, beyond its "
                    f"reach ({REACH_M:.2f} m)",
                    **self.concerns(),
                    distance_m=float(away),
                )
        if (slip := self.slipped(self.holding, state.finger_width, self.concerns()["place"])) is not None:
            return slip
        if (hit := self.collided(f"while reaching {self.target.describe()}", **self.concerns())) is not None:
            return hit
        dp, do = _pose_error(state, self.goal)
        if dp <= self.tolerance and do <= self.orient_tolerance:
            ctx.robots.hold(arm)
            self.feedback_message = f"{arm}: at {self.target.describe()} ({dp * 1000:.1f} mm)"
            return Status.SUCCESS
        if self.settle_tolerance is not None:
            now = self.now()
            if dp < self._best[0] - 0.001:
                self._best = (dp, now)
            elif (
                now - self._best[1] >= self.settle_s
                and do <= self.settle_orient
                and _within(state.ee_pos, self.goal[0], self.settle_tolerance, self.settle_z)
            ):
                ctx.robots.hold(arm)
                self.feedback_message = f"{arm}: settled at {self.target.describe()} ({dp * 1000:.1f} mm)"
                return Status.SUCCESS
        if self.now() - self.t0 > timeout:
            return self.failed(
                FailureReason.MOTION_TIMEOUT,
                f"{arm}: {self.target.describe()} not reached in {timeout:.0f} s ({dp * 1000:.0f} mm off)",
                **self.concerns(),
                distance_m=float(dp),
            )
        carrot = self.descend_lead is not None and ctx.motion.closed_loop
        step_goal = self._carrot(state.ee_pos, self.goal) if carrot else self.goal
        if self.slide_first:
            step_goal = self._slide(state.ee_pos, step_goal, self.now())
        self._step_toward(step_goal, dp)
        self.feedback_message = (
            f"{arm}: {self.target.describe()}, {dp * 1000:.0f} mm / {math.degrees(do):.0f} deg to go"
        )
        return Status.RUNNING

    def _slide(self, ee, goal: Pose, now: float | None = None) -> Pose:
        """``slide_first``: while the hand is off the goal horizontally (and the goal is off the start), the
        goal's x, y at no more than SLIDE_LIFT_M over the start; given the time ``now``, a slide stalled for
        SLIDE_STALL_S ends there."""
        gx, gy, gz = floats(goal[0])[:3]
        sx, sy, sz = floats(self.start.ee_pos)[:3]
        ex, ey, _ = floats(ee)[:3]
        if math.hypot(gx - sx, gy - sy) < 1e-3:
            return goal  # nothing to slide out from under: straight up
        off = math.hypot(ex - gx, ey - gy)
        stalled = False
        if now is not None:
            if off < self._slide_best[0] - 0.001:
                self._slide_best = (off, now)
            stalled = now - self._slide_best[1] > SLIDE_STALL_S
        if self._slid or off <= SLIDE_DONE_M or stalled:
            self._slid = True  # across once: then up, a carrot SLIDE_RISE_LEAD_M over the hand at the
            # goal's x, y (sent straight to a goal 15 cm up, the joint line swings the hand back across
            # by a centimetre, and the item into the pull tab it was drawn out from under)
            if not self.ctx.motion.closed_loop:
                return goal  # a planner that plans once per goal gets the goal itself (as with descend_lead)
            ez = floats(ee)[2]
            return np.array([gx, gy, min(gz, max(ez, sz) + SLIDE_RISE_LEAD_M)]), goal[1]
        return np.array([gx, gy, min(gz, sz + SLIDE_LIFT_M)]), goal[1]

    def _carrot(self, ee, goal: Pose) -> Pose:
        """The point the policy is sent to on a descent from above (see ``descend_lead``)."""
        gx, gy, gz = floats(goal[0])[:3]
        ex, ey, z = floats(ee)[:3]
        off = math.hypot(ex - gx, ey - gy)
        if self.climb_first and z < gz - CLIMB_SLACK_M and off > 2 * self.descend_align:
            return np.array([ex, ey, gz]), goal[1]
        if z <= gz:
            return goal
        share = min(1.0, max(0.0, 2.0 - off / self.descend_align))  # 1 within align, 0 beyond twice it
        cz = max(gz, z - share * self.descend_lead)
        return (goal[0] if cz <= gz else np.array([gx, gy, cz])), goal[1]

    def _step_toward(self, goal: Pose, dp: float) -> None:
        """One motion-planner action toward ``goal``, ``dp`` m from the real goal (``approach_speed``)."""
        ctx = self.ctx
        max_speed = None
        if self.approach_speed is not None and dp < self.approach_zone:
            max_speed = max(APPROACH_FLOOR_M_S, self.approach_speed * dp / self.approach_zone)
        step_toward(ctx, self.arm, goal, max_speed)
        if self.first_action_tick is None:
            self.first_action_tick = ctx.tick()
        if self.pending_retarget is not None:  # the first action toward a new goal
            self.pending_retarget.update(
                first_action_tick=ctx.tick(), first_action_wall_s=time.perf_counter()
            )
            self.pending_retarget = None

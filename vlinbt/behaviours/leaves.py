"""vlinbt's leaf library: motion, gripper, grasp check, drawer and inspection behaviours.

Every leaf keeps the py_trees lifecycle: ``__init__`` configures only, ``setup(context=...)`` receives the
RunContext once, ``initialise()`` runs when the leaf starts, ``update()`` does one non-blocking control step
and returns RUNNING / SUCCESS / FAILURE, ``terminate()`` cleans up (also when pre-empted). On FAILURE a leaf
records why in ``context.fail(...)``: that reason is what escalation to VLIN reports.
"""

from __future__ import annotations

import math
import time

import numpy as np
import py_trees
from py_trees.common import Status

from vlinbt.behaviours.context import FailureReason, Grip, RunContext
from vlinbt.behaviours.registry import register
from vlinbt.behaviours.targets import Pose, TargetSpec
from vlinbt.geometry import distance, floats, quat_angle_between, quat_rotate, yaw_of_quat
from vlinbt.policy import kinematics as kin
from vlinbt.sim.panda import REACH_M

__all__ = [
    "VlinbtBehaviour",
    "Reach",
    "Gripper",
    "CheckGrasp",
    "PullDrawer",
    "CheckDrawer",
    "Inspect",
    "Wait",
    "EMPTY_GRIP_M",
]

EMPTY_GRIP_M = 0.004  # fingers closer than this hold nothing
APPROACH_FLOOR_M_S = 0.005  # Reach's approach_speed cap never goes below this (it would never arrive)
# PullDrawer's hand speeds up at most this fast (m/s^2): below the ~5.9 m/s^2 that the mouse's friction on
# a drawer floor (combined coefficient 0.6) can give it, so what lies in the drawer comes out with it.
PULL_ACCEL_M_S2 = 1.5


class VlinbtBehaviour(py_trees.behaviour.Behaviour):
    """Base for vlinbt leaves: holds the RunContext handed over in ``setup``."""

    ctx: RunContext

    def setup(self, **kwargs) -> None:
        try:
            self.ctx = kwargs["context"]
        except KeyError:
            raise KeyError(f"{self.name}: setup() needs context=RunContext(...)") from None

    def now(self) -> float:
        return self.ctx.clock()

    def failed(
        self,
        reason: FailureReason | str,
        text: str,
        *,
        item: str | None = None,
        place: str | None = None,
        distance_m: float | None = None,
    ) -> Status:
        """Record why this subtask failed (``RunContext.fail``) and say it; returns FAILURE."""
        self.feedback_message = text
        self.ctx.fail(reason, text, self.name, item=item, place=place, distance_m=distance_m)
        return Status.FAILURE


def _within(pos, goal, xy: float, z: float) -> bool:
    (px, py, pz), (gx, gy, gz) = floats(pos)[:3], floats(goal)[:3]
    dx, dy, dz = px - gx, py - gy, pz - gz
    return dx * dx + dy * dy <= xy * xy and abs(dz) <= z


def _capped(q: np.ndarray, dq: np.ndarray, cap_m: float) -> np.ndarray:
    """dq scaled down so that the hand moves at most ``cap_m`` (its displacement by forward kinematics)."""
    pos, _ = kin.fk(np.stack([q, q + dq]))
    moved = float(np.linalg.norm(pos[1] - pos[0]))
    return dq * (cap_m / moved) if moved > cap_m else dq


def _pose_error(state, goal: Pose) -> tuple[float, float]:
    return distance(state.ee_pos, goal[0]), quat_angle_between(state.ee_quat, goal[1])


@register("Reach")
class Reach(VlinbtBehaviour):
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
    open-loop baselines) is given the goal itself, as it was before.

    With ``approach_speed`` (m/s) the hand slows down as it closes in, whatever the motion planner asks
    for (a residual actor's straight step is normalised: it keeps the joint limit, ~35 cm/s at the hand,
    until it is at its goal): within ``approach_zone`` m of the goal its speed is capped at
    ``approach_speed`` times the share of the zone still to go (never below ``APPROACH_FLOOR_M_S``), the
    joint step scaled down to fit (its hand displacement from the arm's forward kinematics). The set-downs
    of Place and PutIn use it: seeds 0-19 with the default actor, final item-to-place distance with and
    without it, `find_mouse` 1.0 / 2.1 mm (max 2.4 / 6.4 mm), `dynamic_pick_place` 4.9 ± 1.6 / 3.5 ± 3.3
    mm (max 7.3 / 12 mm), for 0.3-0.4 s more per run.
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
        self._best = (float("inf"), 0.0)  # (closest distance so far, when)
        self.goal: Pose | None = None
        self.goal_changed_tick: int | None = None
        self.first_action_tick: int | None = None
        self.pending_retarget: dict | None = None  # the guard's log entry, completed by the next action

    def initialise(self) -> None:
        self.start = self.ctx.robots.state(self.arm)
        self.t0 = self.now()
        self.goal = self.target.resolve(self.ctx, self.arm, self.start)
        self._best = (float("inf"), self.t0)
        self.ctx.motion.reset(self.ctx.arm_index(self.arm))
        self.feedback_message = f"{self.arm}: {self.target.describe()}"

    def retarget(self, min_shift_m: float = 1e-4) -> bool:
        """Re-resolve the goal from perception; True when it moved (the policy keeps its state)."""
        new = self.target.resolve(self.ctx, self.arm, self.start)
        if new is None or self.goal is None:
            return False
        shift = distance(new[0], self.goal[0])
        if shift < min_shift_m and quat_angle_between(new[1], self.goal[1]) < 0.02:
            return False
        self.goal = new
        if self.settle_tolerance is None or shift >= self.settle_tolerance:
            # A goal that moved less than the settle tolerance keeps the settle clock: a target that
            # creeps because the held item drags it (a pad pushed along) would otherwise never settle.
            self._best = (float("inf"), self.now())
        self.goal_changed_tick = self.ctx.tick()
        self.first_action_tick = None
        return True

    def update(self) -> Status:
        ctx, arm = self.ctx, self.arm
        timeout = self.timeout_s or ctx.limits.get("reach_timeout_s", 8.0)
        if self.goal is None:
            self.goal = self.target.resolve(ctx, arm, self.start)
            if self.goal is None:
                if self.now() - self.t0 > ctx.limits.get("target_lost_s", 2.0):
                    return self.failed(
                        FailureReason.TARGET_LOST,
                        f"{arm}: cannot locate {self.target.subject}",
                        item=self.target.subject,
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
                    item=self.target.subject,
                    distance_m=float(away),
                )
        if self.holding and state.finger_width < EMPTY_GRIP_M:
            ctx.grips.pop(arm, None)
            return self.failed(
                FailureReason.GRASP_SLIPPED,
                f"{arm}: {self.holding} slipped out of the gripper",
                item=self.holding,
            )
        contacts = ctx.robots.contacts(arm)
        if contacts:
            return self.failed(
                FailureReason.COLLISION,
                f"{arm}: collision while reaching {self.target.describe()} ({', '.join(contacts[:2])})",
            )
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
                distance_m=float(dp),
            )
        carrot = self.descend_lead is not None and ctx.motion.closed_loop
        self._step_toward(self._carrot(state.ee_pos, self.goal) if carrot else self.goal, dp)
        self.feedback_message = (
            f"{arm}: {self.target.describe()}, {dp * 1000:.0f} mm / {math.degrees(do):.0f} deg to go"
        )
        return Status.RUNNING

    def _carrot(self, ee, goal: Pose) -> Pose:
        """The point the policy is sent to on a descent from above (see ``descend_lead``)."""
        gx, gy, gz = floats(goal[0])[:3]
        ex, ey, z = floats(ee)[:3]
        if z <= gz:
            return goal
        off = math.hypot(ex - gx, ey - gy)
        share = min(1.0, max(0.0, 2.0 - off / self.descend_align))  # 1 within align, 0 beyond twice it
        cz = max(gz, z - share * self.descend_lead)
        return (goal[0] if cz <= gz else np.array([gx, gy, cz])), goal[1]

    def _step_toward(self, goal: Pose, dp: float | None = None, max_speed: float | None = None) -> None:
        """One motion-planner action toward ``goal``; with ``max_speed`` (m/s) the hand moves no faster."""
        ctx = self.ctx
        i = ctx.arm_index(self.arm)
        targets: list[Pose | None] = [None] * len(ctx.arm_names)
        targets[i] = goal
        t = time.perf_counter()
        states = ctx.robots.states()
        dq = ctx.motion.act(states, targets)[i]
        ctx.stats.policy_ms.append((time.perf_counter() - t) * 1000.0)
        if self.approach_speed is not None and dp is not None and dp < self.approach_zone:
            cap = max(APPROACH_FLOOR_M_S, self.approach_speed * dp / self.approach_zone)
            max_speed = cap if max_speed is None else min(cap, max_speed)
        if max_speed is not None:
            dq = _capped(states[i].q, dq, max_speed * ctx.control_dt)
        ctx.robots.move_by(self.arm, dq)
        if self.first_action_tick is None:
            self.first_action_tick = ctx.tick()
        if self.pending_retarget is not None:  # the first action toward a new goal
            self.pending_retarget.update(
                first_action_tick=ctx.tick(), first_action_wall_s=time.perf_counter()
            )
            self.pending_retarget = None

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and hasattr(self, "ctx"):
            self.ctx.robots.hold(self.arm)


@register("Gripper")
class Gripper(VlinbtBehaviour):
    """Open or close one gripper to ``width`` m and wait until the fingers stop moving.

    Closing on an object stops the fingers early: that is still SUCCESS (CheckGrasp judges the grasp).
    With ``release`` the arm's grip record is cleared when the fingers have opened.
    """

    def __init__(
        self,
        name: str,
        arm: str,
        width: float,
        release: bool = False,
        min_time_s: float = 0.25,
        timeout_s: float = 1.5,
    ):
        super().__init__(name)
        self.arm, self.width, self.release = arm, width, release
        self.min_time_s, self.timeout_s = min_time_s, timeout_s

    def initialise(self) -> None:
        self.ctx.robots.set_gripper(self.arm, self.width)
        self.t0 = self.now()
        self.last = self.ctx.robots.finger_width(self.arm)
        self.feedback_message = f"{self.arm}: gripper to {self.width * 100:.0f} cm"

    def update(self) -> Status:
        w = self.ctx.robots.finger_width(self.arm)
        elapsed = self.now() - self.t0
        settled = elapsed >= self.min_time_s and abs(w - self.last) < 2e-4
        self.last = w
        if settled or elapsed > self.timeout_s:
            if self.release:
                self.ctx.grips.pop(self.arm, None)
            self.feedback_message = f"{self.arm}: fingers at {w * 100:.1f} cm"
            return Status.SUCCESS
        return Status.RUNNING


@register("CheckGrasp")
class CheckGrasp(VlinbtBehaviour):
    """Judge a grasp from finger state and finger contact force (never ground truth)."""

    def __init__(
        self,
        name: str,
        arm: str,
        item: str,
        min_width: float = 0.008,
        min_force: float = 0.5,
        askew_m: float = 0.0045,
    ):
        super().__init__(name)
        self.arm, self.item, self.min_width, self.min_force = arm, item, min_width, min_force
        self.askew_m = askew_m

    def update(self) -> Status:
        r = self.ctx.robots
        w, f = r.finger_width(self.arm), r.finger_force(self.arm)
        if w < self.min_width or f < self.min_force:
            return self.failed(
                FailureReason.GRASP_FAILED,
                f"{self.arm}: no grasp on {self.item} (fingers {w * 100:.1f} cm, force {f:.1f} N)",
                item=self.item,
            )
        state = r.state(self.arm)
        est = self.ctx.perception.estimate(self.item)
        if est is not None and w > est.size[1] + self.askew_m:
            # the fingers stopped wider than the item's short side: it is held across a corner or tilted,
            # and would slip while carried; let go and try again from where it lies
            return self.failed(
                FailureReason.GRASP_FAILED,
                f"{self.arm}: {self.item} held askew (fingers {w * 100:.1f} cm for a {est.size[1] * 100:.1f} cm side)",
                item=self.item,
            )
        hand_yaw = yaw_of_quat(state.ee_quat)
        if est is not None:
            bottom = est.position[2] - est.size[2] / 2
            offset = (0.0, 0.0)
            fresh = est.visible and self.now() - est.stamp < 0.3
            if fresh:
                d = np.asarray(est.position, float) - state.ee_pos
                hx, hy = (
                    quat_rotate(state.ee_quat, [1.0, 0.0, 0.0]),
                    quat_rotate(state.ee_quat, [0.0, 1.0, 0.0]),
                )
                offset = (float(d @ hx), float(d @ hy))
                # farther than half the item's long side: that estimate is not of the item in this hand
                if np.hypot(*offset) > est.size[0] / 2:
                    offset = (0.0, 0.0)
            grip = Grip(self.item, float(state.ee_pos[2] - bottom), float(est.yaw - hand_yaw), offset)
        else:
            grip = Grip(self.item, 0.02, 0.0)
        self.ctx.grips[self.arm] = grip
        self.feedback_message = f"{self.arm}: holding {self.item} ({w * 100:.1f} cm, {f:.0f} N)"
        return Status.SUCCESS


@register("PullDrawer")
class PullDrawer(Reach):
    """Pull a grasped drawer handle straight out along the cabinet's -x axis by ``distance`` m.

    The goal is a carrot ``lead`` m ahead of the hand on the pull line, so the policy tracks a straight
    line, and the hand speeds up at no more than ``PULL_ACCEL_M_S2``: pulled at once to full speed, a
    mouse in the drawer slid 1.6 cm toward its back (find_mouse seed 4; 1.4 mm with the cap). A negative
    ``distance`` pushes the drawer shut. FAILURE when the hand stops making progress (the drawer is
    stuck) or the handle slips.
    """

    def __init__(
        self,
        name: str,
        arm: str,
        drawer: str,
        distance: float = 0.17,
        lead: float = 0.03,
        stall_s: float = 1.5,
        timeout_s: float | None = 6.0,
    ):
        super().__init__(name, arm, TargetSpec("lift", 0.0), tolerance=0.01, timeout_s=timeout_s)
        self.drawer, self.lead, self.stall_s = drawer, lead, stall_s
        self.sign = 1.0 if distance >= 0 else -1.0
        self.distance = abs(distance)

    def initialise(self) -> None:
        super().initialise()
        self.origin = self.start.ee_pos.copy()
        self.best, self.best_t = 0.0, self.now()
        self.feedback_message = f"{self.arm}: pulling {self.drawer}"

    def retarget(self, min_shift_m: float = 1e-4) -> bool:
        return False

    def update(self) -> Status:
        ctx, arm = self.ctx, self.arm
        state = ctx.robots.state(arm)
        progress = self.sign * float(self.origin[0] - state.ee_pos[0])
        if progress >= self.distance - 0.01:
            ctx.robots.hold(arm)
            self.feedback_message = f"{arm}: pulled {self.drawer} {progress * 100:.0f} cm"
            return Status.SUCCESS
        if state.finger_width < EMPTY_GRIP_M:
            return self.failed(
                FailureReason.DRAWER_STUCK, f"{arm}: lost the handle of {self.drawer}", place=self.drawer
            )
        if progress > self.best + 0.003:
            self.best, self.best_t = progress, self.now()
        elif self.now() - self.best_t > self.stall_s:
            return self.failed(
                FailureReason.DRAWER_STUCK,
                f"{self.drawer} did not open (stuck after {progress * 100:.0f} cm)",
                place=self.drawer,
            )
        if self.now() - self.t0 > (self.timeout_s or 6.0):
            return self.failed(
                FailureReason.MOTION_TIMEOUT, f"{arm}: pulling {self.drawer} timed out", place=self.drawer
            )
        carrot = self.origin - self.sign * np.array([min(progress + self.lead, self.distance), 0.0, 0.0])
        self._step_toward(
            (carrot, self.start.ee_quat), max_speed=PULL_ACCEL_M_S2 * (self.now() - self.t0 + 0.05)
        )
        self.feedback_message = f"{arm}: pulling {self.drawer}, {progress * 100:.0f} cm"
        return Status.RUNNING


@register("CheckDrawer")
class CheckDrawer(VlinbtBehaviour):
    """Ask perception whether a drawer is open (or closed) as expected."""

    def __init__(
        self, name: str, drawer: str, open: bool = True, min_opening: float = 0.12, timeout_s: float = 1.5
    ):
        super().__init__(name)
        self.drawer, self.want_open, self.min_opening, self.timeout_s = drawer, open, min_opening, timeout_s

    def initialise(self) -> None:
        self.t0 = self.now()

    def update(self) -> Status:
        d = self.ctx.perception.drawer(self.drawer)
        opening = None if d is None else d.opening
        if opening is not None:
            ok = opening >= self.min_opening if self.want_open else opening < 0.02
            if ok:
                self.feedback_message = (
                    f"{self.drawer} {'open' if self.want_open else 'closed'} ({opening * 100:.0f} cm)"
                )
                return Status.SUCCESS
        if self.now() - self.t0 > self.timeout_s:
            seen = "unseen" if opening is None else f"{opening * 100:.0f} cm"
            return self.failed(
                FailureReason.DRAWER_STUCK,
                f"{self.drawer} did not {'open' if self.want_open else 'close'} ({seen})",
                place=self.drawer,
            )
        return Status.RUNNING


@register("Inspect")
class Inspect(VlinbtBehaviour):
    """The sensing action: does perception see ``item`` in the open ``drawer``?

    SUCCESS when seen. FAILURE "not-found" after ``dwell_s`` of frames that see into the drawer without the
    item; the drawer is then recorded as checked and empty, which the next interpretation uses.
    """

    def __init__(self, name: str, drawer: str, item: str, dwell_s: float = 0.4, timeout_s: float = 2.5):
        super().__init__(name)
        self.drawer, self.item, self.dwell_s, self.timeout_s = drawer, item, dwell_s, timeout_s

    def initialise(self) -> None:
        self.t0 = self.now()
        self.feedback_message = f"looking for {self.item} in {self.drawer}"

    def update(self) -> Status:
        seen = self.ctx.perception.seen_in(self.item, self.drawer)
        elapsed = self.now() - self.t0
        if seen:
            self.feedback_message = f"{self.item} found in {self.drawer}"
            return Status.SUCCESS
        if seen is False and elapsed >= self.dwell_s:
            self.ctx.checked_empty.add(self.drawer)
            return self.failed(
                FailureReason.NOT_FOUND,
                f"{self.item} is not in {self.drawer}",
                item=self.item,
                place=self.drawer,
            )
        if elapsed > self.timeout_s:
            return self.failed(
                FailureReason.CANNOT_SEE, f"cannot see into {self.drawer}", item=self.item, place=self.drawer
            )
        return Status.RUNNING


@register("Wait")
class Wait(VlinbtBehaviour):
    """Succeed after ``duration_s`` of sim time."""

    def __init__(self, name: str, duration_s: float):
        super().__init__(name)
        self.duration_s = duration_s

    def initialise(self) -> None:
        self.t0 = self.now()

    def update(self) -> Status:
        return Status.SUCCESS if self.now() - self.t0 >= self.duration_s else Status.RUNNING

"""The drawer's leaves: ``PullDrawer`` pulls (or pushes) a gripped handle, ``CheckDrawer`` sees whether it
is open, ``Inspect`` looks into an open one for an item."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from vlinbt.behaviours.base import EMPTY_GRIP_M, GoalLeaf, VlinbtBehaviour
from vlinbt.behaviours.context import FailureReason
from vlinbt.behaviours.motion_step import step_toward
from vlinbt.behaviours.registry import register

__all__ = ["PullDrawer", "CheckDrawer", "Inspect", "PULL_ACCEL_M_S2", "SHUT_M"]

# PullDrawer's hand speeds up at most this fast (m/s^2): below the ~5.9 m/s^2 that the mouse's friction on
# a drawer floor (combined coefficient 0.6) can give it, so what lies in the drawer comes out with it.
PULL_ACCEL_M_S2 = 1.5
CLOSE_OVERSHOOT_M = 0.005  # a push with no distance goes this much past the opening perception sees
FIT_SLACK_M = 0.006  # a pull for an item leaves this much more than it needs (the hand sets it down +-3 mm)
TRAVEL_SPARE_M = 0.005  # a pull stops this short of the drawer's stop (a stall there would read as stuck)
SHUT_M = 0.02  # a push that stalls with the drawer seen open less than this has shut it (CheckDrawer's test)


@register("PullDrawer")
class PullDrawer(GoalLeaf):
    """Pull a grasped drawer handle straight out along its cabinet's axis (the furniture map's
    ``pull_axis``) by ``distance`` m.

    The motion planner is sent to a carrot ``lead`` m ahead of the hand on the pull line, so it tracks a
    straight line, and the hand speeds up at no more than ``PULL_ACCEL_M_S2``: pulled at once to full
    speed, what lies in the drawer would slide toward its back. A pull never runs into the stop (from
    part-open, ``distance`` is cut to the travel left); let go, the drawer coasts on a centimetre or two.
    Told by the builder which items later steps put into the drawer (``plan_successors``), a pull opens it
    farther when the longest of them would not lie flat in ``distance`` (an 18 cm remote needs 20 cm of
    the drawer's floor out of the cabinet, a 17 cm pull leaves 16).

    A negative ``distance`` pushes the drawer shut; ``distance=None`` pushes it by as much as perception
    sees it open (CLOSE_OVERSHOOT_M more). A push that stalls with the drawer seen shut (open less than
    ``SHUT_M``) succeeds: the drawer was open less than the push. FAILURE when the hand stops making
    progress (the drawer is stuck) or the handle slips, and after
    ``timeout_s``. Its ``goal`` is the hand's pose when the pull started (the pull line's origin).
    """

    def __init__(
        self,
        name: str,
        arm: str,
        drawer: str,
        distance: float | None = 0.17,
        lead: float = 0.03,
        stall_s: float = 1.5,
        timeout_s: float | None = 6.0,
    ):
        super().__init__(name)
        self.arm, self.drawer, self.lead, self.stall_s = arm, drawer, lead, stall_s
        self.timeout_s = timeout_s
        self.sign = 1.0 if distance is not None and distance >= 0 else -1.0
        self.given = None if distance is None else abs(distance)
        self.distance = self.given or 0.0
        self.fit_for: list[str] = []  # objects later put into the drawer (plan_successors)
        self.goal = None

    def initialise(self) -> None:
        self.start = self.ctx.robots.state(self.arm)
        self.t0 = self.now()
        self.goal = self.start.ee_pos.copy(), self.start.ee_quat.copy()
        self.ctx.motion.reset(self.ctx.arm_index(self.arm))
        self.origin = self.start.ee_pos.copy()
        cab = self.ctx.perception.furniture.cabinet_of(self.drawer)
        self.axis = cab.pull_axis
        self.best, self.best_t = 0.0, self.now()
        seen = self.ctx.perception.drawer(self.drawer)
        now_open = float(seen.opening) if seen is not None and seen.opening is not None else None
        if self.given is None:  # push it shut by as much as it is seen open
            self.distance = CLOSE_OVERSHOOT_M + (cab.travel if now_open is None else now_open)
        if self.sign > 0:
            if self.fit_for:
                self.distance = max(self.distance, self._opening_needed(cab) - (now_open or 0.0))
            # never into the stop: pulled again from part-open, a drawer runs out of travel
            self.distance = min(self.distance, cab.travel - TRAVEL_SPARE_M - (now_open or 0.0))
        # the pull's end, for the other arms to keep clear of (the hand comes toward them along the axis)
        self.ctx.headed[self.arm] = self.origin + self.sign * self.distance * self.axis
        self.feedback_message = f"{self.arm}: pulling {self.drawer}"

    def plan_successors(self, steps: list) -> None:
        """The plan steps that need this pull (the builder's causal links), each ``(step, preconditions,
        adds)`` grounded: an object a step puts into the drawer (an added atom names it with the drawer,
        no precondition does: a put-in, not a look for what may be there) is what the pull opens the
        drawer far enough for."""
        fit = set()
        for _, pre, add in steps:
            had = {a for _, args in pre if self.drawer in args for a in args}
            fit |= {a for _, args in add if self.drawer in args for a in args if a not in had}
        self.fit_for = sorted(fit - {self.drawer})

    def _opening_needed(self, cab) -> float:
        """How far to pull so the longest perceived item of ``fit_for`` lies flat in the drawer's part out of
        the cabinet, its long side along the drawer (targets.DRAWER_END_CLEAR_M at each end, FIT_SLACK_M
        more), with the pull's own 1 cm short-fall (the opening wanted, not the pull from where the drawer
        is: ``initialise`` subtracts that and stops short of the travel). Only as far as needed:
        a drawer pulled out all the way puts its pull tab over the desk in front of it."""
        from vlinbt.behaviours.targets import DRAWER_END_CLEAR_M

        lengths = []
        for name in self.fit_for:
            est = self.ctx.perception.estimate(name)
            if est is not None and est.size is not None:
                lengths.append(max(float(est.size[0]), float(est.size[1])))
        if not lengths:
            return 0.0
        need = cab.interior[0] + max(lengths) + 2 * DRAWER_END_CLEAR_M + FIT_SLACK_M + 0.01
        return need

    def update(self) -> Status:
        ctx, arm = self.ctx, self.arm
        state = ctx.robots.state(arm)
        progress = self.sign * float(np.dot(state.ee_pos - self.origin, self.axis))
        if progress >= self.distance - 0.01:
            ctx.robots.hold(arm)
            self.feedback_message = f"{arm}: pulled {self.drawer} {progress * 100:.0f} cm"
            return Status.SUCCESS
        if state.finger_width < EMPTY_GRIP_M:
            return self.failed(
                FailureReason.HANDLE_LOST, f"{arm}: lost the handle of {self.drawer}", place=self.drawer
            )
        if progress > self.best + 0.003:
            self.best, self.best_t = progress, self.now()
        elif self.now() - self.best_t > self.stall_s:
            seen = ctx.perception.drawer(self.drawer)
            if self.sign < 0 and seen is not None and seen.opening < SHUT_M:
                ctx.robots.hold(arm)  # pushed against the carcass: it was open less than the push
                self.feedback_message = f"{arm}: pushed {self.drawer} shut ({progress * 100:.0f} cm)"
                return Status.SUCCESS
            return self.failed(
                FailureReason.DRAWER_STUCK,
                f"{self.drawer} did not open (stuck after {progress * 100:.0f} cm)",
                place=self.drawer,
            )
        if self.now() - self.t0 > (self.timeout_s or 6.0):
            return self.failed(
                FailureReason.MOTION_TIMEOUT, f"{arm}: pulling {self.drawer} timed out", place=self.drawer
            )
        carrot = self.origin + self.sign * min(progress + self.lead, self.distance) * self.axis
        step_toward(
            ctx, arm, (carrot, self.start.ee_quat), max_speed=PULL_ACCEL_M_S2 * (self.now() - self.t0 + 0.05)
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
            ok = opening >= self.min_opening if self.want_open else opening < SHUT_M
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

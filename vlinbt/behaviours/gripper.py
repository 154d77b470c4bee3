"""The hand's leaves: ``Gripper`` opens or closes the fingers, ``CheckGrasp`` judges what they hold."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from vlinbt.behaviours.base import VlinbtBehaviour
from vlinbt.behaviours.context import FailureReason, Grip
from vlinbt.behaviours.finger import DRAWER_FIT_CLEARANCE_M
from vlinbt.behaviours.registry import register
from vlinbt.geometry import quat_rotate, yaw_of_quat

__all__ = ["Gripper", "CheckGrasp", "NEIGHBOUR_M"]

NEIGHBOUR_M = 0.12  # Gripper(fit=...): an object whose centre is this close to the item's stands beside it


@register("Gripper")
class Gripper(VlinbtBehaviour):
    """Open or close one gripper to ``width`` m and wait until the fingers stop moving.

    Closing on an object stops the fingers early: that is still SUCCESS (CheckGrasp judges the grasp).
    With ``release`` the arm's grip record is cleared when the fingers have opened. With ``fit`` (an item
    about to be grasped) the fingers open no wider than perception's grasp opening for it (its width and
    the grasp clearance) when another perceived object stands beside it, within ``NEIGHBOUR_M`` and up
    off its support: fully open, a finger would come down on the neighbour. In a drawer they open only
    DRAWER_FIT_CLEARANCE_M wider than the item: the tapered fingers need all the room there is between it
    and the drawer's walls or the item beside it (``behaviours.room``).
    """

    def __init__(
        self,
        name: str,
        arm: str,
        width: float,
        release: bool = False,
        min_time_s: float = 0.25,
        timeout_s: float = 1.5,
        fit: str | None = None,
    ):
        super().__init__(name)
        self.arm, self.width, self.release = arm, width, release
        self.min_time_s, self.timeout_s = min_time_s, timeout_s
        self.fit, self.base_width = fit, width

    def _fitted_width(self) -> float:
        p = self.ctx.perception
        est = p.estimate(self.fit) if self.fit else None
        if est is None or est.grasp is None:
            return self.base_width
        pos, size = np.asarray(est.position, float), np.asarray(est.size, float)
        narrow = min(self.base_width, float(est.grasp.opening))
        furniture = p.furniture
        inside = est.inside
        if furniture is not None and inside and furniture.is_drawer(inside):
            # in a drawer the fingers open just wider than the item: the walls, 4.4 cm high, and what lies
            # beside it leave little room for the tapered fingers (behaviours.room)
            return min(narrow, float(est.grasp.width) + DRAWER_FIT_CLEARANCE_M)
        bottom = pos[2] - size[2] / 2
        held = {g.item for g in self.ctx.grips.values()}
        for name in p.names:
            if name == self.fit or name in held:
                continue
            other = p.estimate(name)
            if other is None:
                continue
            q, qs = np.asarray(other.position, float), np.asarray(other.size, float)
            beside = np.hypot(q[0] - pos[0], q[1] - pos[1]) < NEIGHBOUR_M
            if beside and q[2] + qs[2] / 2 > bottom + 0.005:  # not what it lies on
                return narrow
        return self.base_width

    def initialise(self) -> None:
        self.width = self._fitted_width() if self.fit else self.base_width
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
    """Judge a grasp from finger state and finger contact force (never ground truth).

    On SUCCESS it records the arm's ``Grip`` in ``ctx.grips``: how the item sits in the hand, taken from
    perception's estimate where it is fresh."""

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

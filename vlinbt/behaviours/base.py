"""What every vlinbt leaf is: ``VlinbtBehaviour``, and ``GoalLeaf``, a leaf that drives one arm's grasp frame
toward a goal pose.

Every leaf keeps the py_trees lifecycle: ``__init__`` configures only, ``setup(context=...)`` receives the
RunContext once, ``initialise()`` runs when the leaf starts, ``update()`` does one non-blocking control step
and returns RUNNING / SUCCESS / FAILURE, ``terminate()`` cleans up (also when pre-empted). On FAILURE a leaf
records why with ``self.failed(...)``: that reason, and the item and place it concerns, is what escalation
to VLIN reports.
"""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from vlinbt.behaviours.context import FailureReason, RunContext
from vlinbt.behaviours.targets import Pose

__all__ = ["VlinbtBehaviour", "GoalLeaf", "EMPTY_GRIP_M"]

EMPTY_GRIP_M = 0.004  # fingers closer than this hold nothing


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


class GoalLeaf(VlinbtBehaviour):
    """A leaf that moves one ``arm``'s grasp frame toward ``goal``, a world pose (position, quaternion xyzw),
    None until the leaf has one. The leaf replaces the ``goal`` tuple whenever the goal changes, never edits
    it in place: a reader (the recording) may tell a new goal by identity. Reach and PullDrawer are such
    leaves."""

    arm: str
    goal: Pose | None = None

    def collided(self, doing: str, item: str | None = None, place: str | None = None) -> Status | None:
        """FAILURE (``collision``, naming the first two contacts) when the arm touches anything outside
        grasping, else None; ``doing`` ends the sentence "{arm}: collision while ..."."""
        contacts = self.ctx.robots.contacts(self.arm)
        if not contacts:
            return None
        text = f"{self.arm}: collision {doing} ({', '.join(contacts[:2])})"
        return self.failed(FailureReason.COLLISION, text, item=item, place=place)

    def slipped(self, holding: str | None, finger_width: float, place: str | None = None) -> Status | None:
        """FAILURE (``grasp-slipped``, the grip forgotten) when the item ``holding`` has left the fingers
        (closer than EMPTY_GRIP_M), else None."""
        if not holding or finger_width >= EMPTY_GRIP_M:
            return None
        self.ctx.grips.pop(self.arm, None)
        text = f"{self.arm}: {holding} slipped out of the gripper"
        return self.failed(FailureReason.GRASP_SLIPPED, text, item=holding, place=place)

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and hasattr(self, "ctx"):  # pre-empted: the arm stands still
            self.ctx.robots.hold(self.arm)

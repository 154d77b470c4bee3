"""What every vlinbt leaf receives once, through ``setup(context=...)``: the robot's face, perception's view,
the motion planner (all three typed by ``vlinbt.ports``), the clock, limits and the run's shared bookkeeping."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vlinbt.ports import Failure, FailureReason, MotionPlanner, PerceptionView, RobotIO

__all__ = ["RunStats", "Failure", "FailureReason", "Grip", "RunContext"]


@dataclass
class Grip:
    """An item in a hand: how high the grasp frame sits above the item's bottom, the item's yaw relative to
    the hand's, and where the item's centre sits from the grasp frame along the hand's x and y axes (closing
    fingers do not centre an item: both push at their force limit), all taken when the grasp was checked."""

    item: str
    height_in_hand: float
    yaw_in_hand: float
    offset_in_hand: tuple[float, float] = (0.0, 0.0)


@dataclass
class RunStats:
    retargets: int = 0
    retarget_log: list[dict] = field(default_factory=list)
    policy_ms: list[float] = field(default_factory=list)
    last_frame_wall_s: float | None = None  # wall clock when perception last processed a frame
    last_frame_tick: int | None = None


@dataclass
class RunContext:
    """The run's world as the leaves may see it. Holds no ground truth."""

    robots: RobotIO
    perception: PerceptionView
    motion: MotionPlanner
    clock: Callable[[], float]  # sim time (s), owned by the executor
    tick: Callable[[], int]
    control_dt: float
    limits: dict[str, float] = field(default_factory=dict)
    stats: RunStats = field(default_factory=RunStats)
    grips: dict[str, Grip] = field(default_factory=dict)
    checked_empty: set[str] = field(default_factory=set)
    failure: Failure | None = None
    events: Callable[[str, str, str], None] = lambda kind, text, level="INFO": None
    park_poses: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    desk_spots: dict[str, np.ndarray] = field(default_factory=dict)
    """Where on the desk each carried item is being set down (``place_on`` the desk): the spot its arm
    chose first, kept while it is carried and avoided by the other arms' choices."""
    headed: dict[str, np.ndarray] = field(default_factory=dict)
    """Where each arm's hand is headed: the goal position of its latest motion leaf (a reach's goal, a
    pull's end). With the hand's state it is the arm's planned occupancy, which a waiting arm keeps clear
    of (``behaviours.clearance``)."""

    @property
    def arm_names(self) -> list[str]:
        return list(self.robots.names)

    def arm_index(self, arm: str) -> int:
        return self.robots.names.index(arm)

    @property
    def holding(self) -> dict[str, str | None]:
        return {a: (self.grips[a].item if a in self.grips else None) for a in self.arm_names}

    def fail(
        self,
        reason: FailureReason | str,
        text: str,
        leaf: str,
        *,
        item: str | None = None,
        place: str | None = None,
        distance_m: float | None = None,
    ) -> None:
        """Record why a subtask failed (a ``FailureReason``, or a reason of the leaf's own); the executor reads
        it when the root fails and escalates."""
        self.failure = Failure(FailureReason.of(reason), text, leaf, self.tick(), item, place, distance_m)
        self.events("failure", f"{leaf}: {text}", "WARN")

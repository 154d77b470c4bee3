"""The seams between vlinbt's parts: typed protocols every part is written against.

- ``RobotIO`` (provided by ``vlinbt.sim.robots.Robots``; used by leaves and motion planners): arm states,
  joint and gripper commands, contacts.
- ``PerceptionView`` (``vlinbt.perception.Perception``; leaves, guards, the scene VLIN plans from):
  estimates, visibility, change events. ``PerceptionPipeline`` adds ``update``, for the executor only.
- ``MotionPlanner`` (``vlinbt.motion`` and its registry; goal leaves): per-tick joint steps and the
  capabilities a planner declares.
- ``TaskPlanner`` (``vlinbt.vlin.VlinPlanner``; baselines in ``vlinbt.bench.baselines``; the executor):
  scene + instruction -> plan.
- ``Escalation`` (``vlinbt.executor.EscalateOnFailure``; ``vlinbt.bench.baselines.EscalateOnMove``; the
  executor): a reason to replan while no subtask failed.
- ``TickObserver`` (the recording in ``vlinbt.executor.recording``, benchmarks, yours; the executor):
  after-step and after-tick hooks.
- ``Failure`` (leaves and guards; escalation and the report): a reason plus the item, place and distance
  it concerns.

A port names only what its users may call. Behaviours and perception never see ground truth: no port
carries it; the goal evaluator reads the simulator directly. See ``docs/architecture.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from vlinbt.behaviours.context import RunContext
    from vlinbt.furniture import Furniture
    from vlinbt.perception.tracking import ChangeEvent, DrawerEstimate, ObjectEstimate
    from vlinbt.sim.camera import CameraFrame
    from vlinbt.sim.panda import ArmState
    from vlinbt.sim.robots import Contact
    from vlinbt.tree_builder import ControlTree
    from vlinbt.vlin.loop import PlanResult
    from vlinbt.vlin.scene import SceneDescription

__all__ = [
    "Target",
    "FailureReason",
    "Failure",
    "RobotIO",
    "PerceptionView",
    "PerceptionPipeline",
    "MotionPlanner",
    "TaskPlanner",
    "Escalation",
    "TickObserver",
]

# a grasp-frame goal in the world frame: (position (3,), quaternion xyzw (4,)); None: no goal this tick
Target = tuple[np.ndarray, np.ndarray] | None


class FailureReason(StrEnum):
    """Why a subtask failed. The value is the key the report, the recording and VLIN's feedback show.

    ``FailureReason.of(text)`` is the member with that value, or the text itself for a reason of a
    leaf's own."""

    NOT_FOUND = "not-found"  # an inspected container does not hold the item
    CANNOT_SEE = "cannot-see"  # no camera sees into the container
    TARGET_LOST = "target-lost"  # perception lost the target a leaf was reaching for
    TARGET_MOVED = "target-moved"  # an escalation policy asks for a replan because something moved
    OUT_OF_REACH = "out-of-reach"  # the watched target is beyond the arm's reach
    GRASP_FAILED = "grasp-failed"  # the fingers closed on nothing
    GRASP_SLIPPED = "grasp-slipped"  # a held item left the hand
    DRAWER_STUCK = "drawer-stuck"  # a drawer would not move
    HANDLE_LOST = "handle-lost"  # the fingers slipped off a drawer's handle (the drawer may be fine)
    COLLISION = "collision"  # an arm touched something it must not
    MOTION_TIMEOUT = "motion-timeout"  # the motion did not arrive in its time limit
    UNKNOWN = "unknown"  # the tree failed and no leaf said why

    @classmethod
    def of(cls, reason: FailureReason | str) -> FailureReason | str:
        try:
            return cls(reason)
        except ValueError:
            return str(reason)


@dataclass(frozen=True)
class Failure:
    """Why a subtask failed: the reason, a sentence for people, the leaf and tick, and what it concerns.

    ``reason`` is a ``FailureReason``; a leaf of your own may name a reason of its own (a string such as
    "not-settled"), which escalates like any failure. ``item`` is the object the leaf handled, ``place``
    the drawer, box or surface involved, ``distance_m`` the measured distance where one decided the
    failure (a target out of reach). The executor acts on these fields, never on ``text``.
    """

    reason: FailureReason | str
    text: str
    leaf: str
    tick: int
    item: str | None = None
    place: str | None = None
    distance_m: float | None = None


@runtime_checkable
class RobotIO(Protocol):
    """What leaves and motion planners may read and command of the arms (no world state)."""

    names: list[str]

    def state(self, arm: str) -> ArmState:
        """Joints, grasp-frame pose and link positions of one arm (read-only arrays, one read per step)."""
        ...

    def states(self) -> list[ArmState]: ...

    def set_joint_targets(self, arm: str, q: np.ndarray) -> None: ...

    def move_by(self, arm: str, dq: np.ndarray) -> None:
        """Command the measured joints plus a bounded change."""
        ...

    def hold(self, arm: str) -> None:
        """Command the measured joints: stand still."""
        ...

    def set_gripper(self, arm: str, width: float) -> None:
        """Target opening between the fingers (0 closed .. 0.08 open)."""
        ...

    def finger_width(self, arm: str) -> float: ...

    def finger_force(self, arm: str) -> float:
        """Summed normal force on the fingers (a tactile reading)."""
        ...

    def inverse_kinematics(
        self, arm: str, pos: np.ndarray, quat: np.ndarray, iterations: int = 60
    ) -> np.ndarray:
        """Joints that put the grasp frame at (pos, quat), from the arm's own kinematic model."""
        ...

    def collisions(self) -> list[Contact]:
        """Contacts of any arm that count as collisions."""
        ...

    def contacts(self, arm: str) -> list[str]:
        """One line per colliding contact of this arm."""
        ...


@runtime_checkable
class PerceptionView(Protocol):
    """What perception tells leaves, guards and the scene description: estimates, never ground truth.

    ``revision`` counts changes to what perception knows; a reader that compares it skips work when
    nothing changed. ``names`` are the objects perception tracks; ``furniture`` the known furniture map.
    """

    revision: int

    @property
    def names(self) -> list[str]: ...

    @property
    def furniture(self) -> Furniture:
        """The furniture map: each cabinet's geometry (bays, drawer interiors, its frame), desk regions."""
        ...

    def estimate(self, name: str) -> ObjectEstimate | None: ...

    def pose(self, name: str) -> tuple[np.ndarray, float] | None:
        """Estimated (position (3,), yaw) of an object, or None when it was never seen."""
        ...

    def drawer(self, name: str) -> DrawerEstimate | None: ...

    def events_since(self, event_id: int) -> list[ChangeEvent]:
        """Change events (moved, appeared, lost, opened, ...) with an id above ``event_id``."""
        ...

    def seen_in(self, item: str, container: str) -> bool | None:
        """Whether the item was seen in the container; None while no camera has looked in."""
        ...

    def unseen_in_view_s(self, name: str) -> float:
        """Seconds the object has gone unseen although a camera looked, unobstructed, at its estimate
        (0.0 when seen since, or never looked at): how long its estimate has been contradicted."""
        ...


@runtime_checkable
class PerceptionPipeline(PerceptionView, Protocol):
    """The executor's side of perception: the view, plus ``update``, which processes the camera frames
    due at ``sim_time`` and returns them (the recording logs them). Leaves see only the view."""

    def update(self, sim_time: float) -> list[CameraFrame]: ...


@runtime_checkable
class MotionPlanner(Protocol):
    """Per-tick motion: joint changes that bring each arm's grasp frame to its target.

    ``closed_loop``: True when the planner follows a moving goal every tick (a Reach may then lead it with
    a carrot); False when it plans once per goal (it is given the goal itself).
    ``take_planning_time()``: sim seconds the arms must wait for the plans made since the last call
    (0.0 for a planner whose planning is part of the tick).
    """

    closed_loop: bool

    def reset(self, arm: int | None = None) -> None:
        """Forget what was planned or remembered for one arm (or all)."""
        ...

    def act(self, arms: Sequence[ArmState], targets: Sequence[Target]) -> list[np.ndarray]:
        """Per arm a joint step (7,) within ``vlinbt.sim.panda.MAX_DELTA_Q``; zeros where the target is None."""
        ...

    def take_planning_time(self) -> float: ...


@runtime_checkable
class TaskPlanner(Protocol):
    """Scene + instruction -> a plan (``vlinbt.vlin.loop.PlanResult``, with every round it took).

    ``replans``: whether the executor may ask again after a subtask failed (False: a failure ends the
    run). ``latency_s``: sim seconds the arms hold still before each plan arrives (a modelled language
    model; 0.0 when planning costs no sim time). ``name`` goes to the report.
    """

    name: str
    replans: bool
    latency_s: float

    def plan(self, instruction: str, scene: SceneDescription) -> PlanResult: ...


@runtime_checkable
class Escalation(Protocol):
    """When to replan although no subtask failed. ``watch`` runs before every tick; a Failure it returns
    escalates after that tick if the tree is still running."""

    def watch(self, ctx: RunContext) -> Failure | None: ...


@runtime_checkable
class TickObserver(Protocol):
    """Hooks the executor calls; an observer reads, it never commands.

    ``on_tree``: a tree was attached or its plan subtree replaced. ``on_step``: after each control step
    of physics (also while arms wait), with the frames perception processed. ``on_tick``: after the tree
    ticked, with the wall clock (``time.perf_counter``) at the tick's start. ``close``: the run ended.
    """

    def on_tree(self, tree: ControlTree) -> None: ...

    def on_step(self, tick: int, sim_time: float, frames: Sequence[CameraFrame]) -> None: ...

    def on_tick(self, tick: int, tick_start: float) -> None: ...

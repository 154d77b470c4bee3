"""Guards: decorators that watch a motion leaf's target in perception, every tick, before the leaf runs.

When perception reports the watched object moved, the guard re-targets the running leaf in that same tick
(no policy reset, no replanning) and counts a retarget. When the target has not been seen for longer than
``target_lost_s`` while the guard watches, the guard fails the subtask, which escalates to VLIN. It fails
sooner, and at once when it starts, when the cameras have looked at the target's estimate for
``LOST_IN_VIEW_S`` without seeing it there (``PerceptionView.unseen_in_view_s``): an estimate the cameras
contradict is not reached for again (a remote knocked off the desk), and the replan's scene no longer places
the item there (``vlinbt.executor.scene``).

Perception changes only when it processes a camera frame (10 Hz against 30 Hz control by default): a guard
re-reads estimates and events only when ``perception.revision`` moved, and between frames only advances the
target-lost clock.
"""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
from py_trees.common import Status

from vlinbt.behaviours.context import FailureReason, RunContext
from vlinbt.behaviours.reach import Reach

__all__ = ["TargetGuard", "LOST_IN_VIEW_S"]

LOST_IN_VIEW_S = 0.5  # five overhead frames in a row looked where the target was and did not see it


class TargetGuard(py_trees.decorators.Decorator):
    """Re-target ``child`` (a Reach) when its target moves; fail when the target is lost."""

    def __init__(self, child: Reach, name: str | None = None):
        super().__init__(name=name or f"guard: {child.target.watch}", child=child)
        self.reach = child
        self.watch = child.target.watch
        self._lost = False
        self._revision = None
        self._est = None
        self._t_start = 0.0

    def setup(self, **kwargs) -> None:
        self.ctx: RunContext = kwargs["context"]

    def initialise(self) -> None:
        events = self.ctx.perception.events_since(-1)
        self._last_event = max((e.id for e in events), default=-1)
        self._lost = False
        self._revision = None
        self._est = None
        self._t_start = self.ctx.clock()

    def _check(self) -> None:
        ctx = self.ctx
        revision = ctx.perception.revision
        if revision == self._revision and self.reach.status == Status.RUNNING:
            self._update_lost()  # nothing new seen since the last check
            return
        self._revision = revision if self.reach.status == Status.RUNNING else None
        moved = None
        for e in ctx.perception.events_since(self._last_event):
            self._last_event = max(self._last_event, e.id)
            if e.name == self.watch:
                moved = e
        if moved is not None and self.reach.status == Status.RUNNING and self.reach.retarget():
            ctx.stats.retargets += 1
            entry = {
                "tick": ctx.tick(),
                "leaf": self.reach.name,
                "object": self.watch,
                "event_id": moved.id,
                "frame_time_s": moved.stamp,
                "frame_tick": ctx.stats.last_frame_tick,
                "frame_wall_s": ctx.stats.last_frame_wall_s,
            }
            ctx.stats.retarget_log.append(entry)
            self.reach.pending_retarget = entry  # completed by the leaf's next action toward the new goal
            self.feedback_message = f"retargeted to moved {self.watch}"
            ctx.events("retarget", f"{self.reach.name}: {self.watch} moved, goal updated", "INFO")
        elif self.reach.status == Status.RUNNING:
            # between change events, follow perception's refining estimate (not counted as a retarget)
            self.reach.retarget(min_shift_m=0.002)
        if self.reach.target.kind == "handle":
            self._est = ctx.perception.drawer(self.watch)
        else:
            self._est = ctx.perception.estimate(self.watch)
        self._update_lost()

    def _update_lost(self) -> None:
        est, ctx = self._est, self.ctx
        if (
            self.reach.target.kind != "handle"
            and ctx.perception.unseen_in_view_s(self.watch) > LOST_IN_VIEW_S
        ):
            self._lost = True  # the cameras looked where it was estimated and it is not there
            return
        if est is not None and not est.visible and self.reach.status == Status.RUNNING:
            # counted from when this guard started watching at the earliest: a target last seen before a
            # wait (a replan, the language model) gets its full allowance to come back into view
            lost_for = ctx.clock() - max(est.stamp, self._t_start)
            self._lost = lost_for > ctx.limits.get("target_lost_s", 2.0)

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        self._check()
        if self._lost:
            unseen = self.ctx.perception.unseen_in_view_s(self.watch)
            text = (
                f"lost sight of {self.watch}: not where it was estimated for {unseen:.1f} s of camera looks"
                if unseen > LOST_IN_VIEW_S
                else f"lost sight of {self.watch}"
            )
            self.ctx.fail(FailureReason.TARGET_LOST, text, self.name, **self.reach.concerns())
            self.decorated.stop(Status.INVALID)
            new_status = Status.FAILURE
        else:
            yield from self.decorated.tick()
            new_status = self.update()
        if new_status != Status.RUNNING:
            self.stop(new_status)
        self.status = new_status
        yield self

    def update(self) -> Status:
        return self.decorated.status

"""The analytic prior behind the ``MotionPlanner`` port: ``LinePolicy`` (``--motion line``, the default, and
``--motion coordinated``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vlinbt.policy.features import FRAME_DIM, to_base
from vlinbt.policy.inference import ReachPolicy, nearest_arms
from vlinbt.policy.joint_paths import scale_step
from vlinbt.policy.threads import one_blas_thread
from vlinbt.ports import Target
from vlinbt.sim.panda import ArmState

__all__ = ["LinePolicy"]


class LinePolicy(ReachPolicy):
    """The analytic prior behind the ``MotionPlanner`` port (``--motion line``): the straight joint line
    to each arm's ``GoalTracker`` goal (its branch chosen and mesh-verified clear of the desk, the arm
    itself and the other arm), what ``evaluate --baseline goal`` runs and what a residual actor adds to.
    No network and no observation frames: the goal tracker's work is the tick's.

    With ``coordinate`` (two arms), the steps pass through ``vlinbt.policy.coordination.Coordinator``
    (``evaluate --baseline coordinated``): an arm whose look-ahead meets the other arm, moving (it had a
    target in one of the last two calls: the behaviours ask for one arm per call) or still, waits, and
    its goal is solved afresh after a wait."""

    def __init__(self, coordinate: bool = False) -> None:
        # no network, so no torch: the full observation frame, for the goal tracker's block
        self.actor, self.fast = None, None
        self._start(FRAME_DIM, None, {"planner": "line"})
        self.coordinator = None
        if coordinate:
            from vlinbt.policy.coordination import Coordinator

            self.coordinator = Coordinator(checker=self.goals.checker)
        self._calls = 0
        self._last_call: dict[int, int] = {}

    @one_blas_thread
    def act(self, arms: Sequence[ArmState], targets: Sequence[Target]) -> list[np.ndarray]:
        """Per arm a dq (7,) toward its IK goal, the largest joint at most MAX_DELTA_Q; zeros where the
        target is None."""
        n = len(arms)
        out = [np.zeros(7) for _ in range(n)]
        live = [i for i in range(n) if targets[i] is not None]
        self._calls += 1
        if not live:
            return out
        base_rot, base_pos = self._bases(arms, live)
        q = np.stack([np.asarray(arms[i].q, float) for i in live])
        t_pos = np.stack([np.asarray(targets[i][0], float) for i in live])
        t_rot = np.stack([self._target_rot(i, targets[i][1]) for i in live])
        nearest = nearest_arms(arms, live) if n > 1 else []
        fresh = [i not in self._prev or self._retargeted(i, t_pos[j], t_rot[j]) for j, i in enumerate(live)]
        rows = np.array(live)
        self.goals.reset(rows[np.array(fresh)])
        g = self.goals.update(
            rows,
            q,
            to_base(base_rot, base_pos, t_pos),
            base_rot.transpose(0, 2, 1) @ t_rot,
            lambda: self._scene(arms, live, nearest, base_rot, base_pos),
        )
        for j, i in enumerate(live):
            if fresh[j]:
                self._prev[i] = _NO_FRAME
                self._last_target[i] = (t_pos[j].copy(), t_rot[j].copy())
            self._last_call[i] = self._calls
            out[i] = scale_step(g[j] - q[j])
        if self.coordinator is not None and n == 2:
            out = self._coordinated(arms, live, g, out)
        return out

    def _coordinated(self, arms, live: list[int], g: np.ndarray, out: list[np.ndarray]) -> list[np.ndarray]:
        """The two arms' steps through the coordinator (an arm not in this call moves on its kept goal
        when it had a target in one of the last two calls, else stands still)."""
        c = self.coordinator
        stuck = c.stuck()
        if stuck.size and stuck.any():
            self.goals.reset(np.flatnonzero(stuck[0]))  # solved afresh at the next call for the arm
        q = np.stack([np.asarray(a.q, float) for a in arms])[None]
        goal = q.copy()
        active = np.zeros((1, 2), dtype=bool)
        for a in range(2):
            if a in live:
                goal[0, a], active[0, a] = g[live.index(a)], True
            elif self._calls - self._last_call.get(a, -10) <= 2 and self.goals.has[a]:
                goal[0, a], active[0, a] = self.goals.goal[a], True
        base = np.tile(np.eye(4), (1, 2, 1, 1))
        for a in range(2):
            base[0, a, :3, :3], base[0, a, :3, 3] = self._base_of(arms[a], a)
        dq = c.step(q, goal, base, active)
        return [dq[0, a] if a in live else out[a] for a in range(2)]


_NO_FRAME = np.zeros(0, np.float32)  # LinePolicy keeps no frames; an entry in _prev marks a started arm

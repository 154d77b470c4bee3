"""Two arms that share space: a look-ahead that lets one arm wait while the other passes.

Each arm's prior moves along the straight joint line to its ``GoalTracker`` goal, and the tracker chooses a
goal whose line is clear of the other arm *as it stands*. When both arms move at once, or a target moves
while the other arm is on its way, the two lines can still cross: on the dynamic WsReach split three in four
of the line prior's failures are arm-arm contacts. ``Coordinator`` looks ``horizon`` control steps ahead
along both lines with the capsules of ``vlinbt.policy.capsules`` (which bound the collision meshes, so a
positive capsule gap is a clear scene) and, where the arms would come within ``margin`` of each other,
picks who moves this step:

1. both arms, when their look-ahead stays clear;
2. else one arm holds still and the other goes on, when that is clear: the arm that goes is the one nearer
   its goal (it leaves the shared space sooner), or the only one whose going keeps the gap;
3. else the arm whose look-ahead gap is the smaller backs off one step along its line, and the other holds.

With a line checker the collision meshes decide what the capsules flag (the capsules are fatter than the
meshes; alone they hold arms that would have passed, which cost the static split more than it gained). An
arm moving into a still one (its goal refined toward a moving target, which the tracker does not check again)
holds, and an arm that waited ``resolve_after`` steps or resumes has its goal solved afresh. An arm without a
target is an obstacle where it stands. Measured on the first 300 tasks (``evaluate --baseline coordinated``
against ``--baseline goal``, 2026-12-25): static 99.33% / 0.33% against 99.0% / 1.0%, dynamic 92.33% / 7.33%
against 91.0% / 9.0%: most of the line prior's arm-arm contacts on the dynamic split remain.

This is prioritised planning in its simplest form (velocity tuning along fixed paths), not a joint-space
search: two arms whose goals each lie on the other's line still wait for each other until one target moves
or a fresh goal goes round, and a task may then end overtime rather than in contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlinbt.policy.capsules import _RADII, _segment_distance, capsule_segments
from vlinbt.policy.joint_paths import scale_step
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = ["Coordinator", "CoordinatorConfig", "pair_clearance"]


@dataclass(frozen=True)
class CoordinatorConfig:
    horizon: int = 8
    """Control steps looked ahead along both lines."""
    margin: float = 0.02
    """Smallest capsule gap (m) between the arms that counts as clear."""
    resolve_after: int = 10
    """Steps an arm may wait in a row before its goal is solved afresh (``stuck``): another IK branch or a
    via point may go round the arm in its way."""
    back_off: bool = True
    """Where neither arm can go alone, back the one moving into the other off a step (else both hold)."""


def pair_clearance(qa: np.ndarray, base_a: np.ndarray, qb: np.ndarray, base_b: np.ndarray) -> np.ndarray:
    """Smallest gap (m; negative: overlap) between the capsules of arm a and arm b, per row.

    qa, qb (..., 7) joints; base_a, base_b (..., 4, 4) world base frames (broadcast to qa's and qb's rows)."""
    shape = qa.shape[:-1]
    qa, qb = qa.reshape(-1, 7), qb.reshape(-1, 7)
    ba = np.broadcast_to(base_a, shape + (4, 4)).reshape(-1, 4, 4)
    bb = np.broadcast_to(base_b, shape + (4, 4)).reshape(-1, 4, 4)
    sa = capsule_segments(qa, ba)  # (3, B, K, 2)
    sb = capsule_segments(qb, bb)
    k = sa.shape[2]
    d = _segment_distance(
        sa[:, :, :, None, 0], sa[:, :, :, None, 1], sb[:, :, None, :, 0], sb[:, :, None, :, 1]
    )  # (B, K, K)
    d = d - (_RADII[:, None] + _RADII[None])
    return d.reshape(-1, k * k).min(axis=1).reshape(shape)


class Coordinator:
    """Chooses per control step which of two arms move along their lines (batched over scenes)."""

    def __init__(self, cfg: CoordinatorConfig | None = None, checker=None) -> None:
        """``checker``: a ``vlinbt.policy.collision_checks.LineChecker`` (or ``CapsuleLineChecker``): the
        capsules flag the look-aheads that may meet and the checker's collision meshes decide them (the
        capsules bound the meshes, so alone they hold arms that would have passed); None: capsules only."""
        self.cfg = cfg or CoordinatorConfig()
        self.checker = checker
        self.holds = 0
        """Arm steps held or backed off so far (a counter for reports and benchmarks)."""
        self.waited: np.ndarray | None = None
        """(E, 2) steps each arm has waited in a row."""
        self._resume: np.ndarray | None = None  # (E, 2) arms that were waiting before the last step

    def _ahead(self, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """(E, H, 7) joints along the line from q toward goal, one step of at most MAX_DELTA_Q per
        control step, stopping at the goal."""
        d = goal - q
        n = np.maximum(np.abs(d).max(axis=-1, keepdims=True) / MAX_DELTA_Q, 1e-9)  # steps to the goal
        k = np.arange(1, self.cfg.horizon + 1, dtype=float)[None, :, None]
        return np.clip(q[:, None] + np.minimum(k / n[:, None], 1.0) * d[:, None], JOINT_LOWER, JOINT_UPPER)

    def step(
        self,
        q: np.ndarray,
        goal: np.ndarray,
        base: np.ndarray,
        active: np.ndarray | None = None,
    ) -> np.ndarray:
        """q, goal (E, 2, 7) joints and IK goals of both arms; base (E, 2, 4, 4) world base frames;
        active (E, 2) which arms have a target (default all). Returns dq (E, 2, 7): each arm's straight
        step toward its goal, held (zeros) or reversed where the look-ahead says so."""
        e = q.shape[0]
        if active is None:
            active = np.ones((e, 2), dtype=bool)
        if self.waited is None or self.waited.shape[0] != e:
            self.waited = np.zeros((e, 2), dtype=int)
        dq = scale_step(goal - q) * active[..., None]
        goal = np.where(active[..., None], goal, q)
        wants = np.abs(dq).max(axis=-1) > 0
        self._resume = self.waited > 0  # set again below for the arms that still wait
        h = self.cfg.horizon
        go = [self._ahead(q[:, a], goal[:, a]) for a in range(2)]  # (E, H, 7)
        still = [np.repeat(q[:, a, None], h, axis=1) for a in range(2)]
        ba, bb = base[:, 0, None], base[:, 1, None]
        out = dq.copy()
        m = self.cfg.margin
        # Two moving arms: who goes. (One moving toward a still arm: ``_into_still``.)
        both = np.flatnonzero(wants.all(axis=1))
        tight = both[pair_clearance(go[0][both], ba[both], go[1][both], bb[both]).min(axis=1) <= m]
        if tight.size and self.checker is not None:
            tight = np.array(
                [i for i in tight if self._meets(base[i], q[i], go[0][i, -1], go[1][i, -1])], int
            )
        self._into_still(q, base, go, still, wants, out)
        if tight.size == 0:
            moving = np.abs(out).max(axis=-1) > 0
            self.waited = np.where(wants & ~moving, self.waited + 1, 0)
            return out
        t = tight
        gap_0 = pair_clearance(go[0][t], ba[t], still[1][t], bb[t]).min(axis=1)  # arm 0 goes, 1 holds
        gap_1 = pair_clearance(still[0][t], ba[t], go[1][t], bb[t]).min(axis=1)  # arm 1 goes, 0 holds
        if self.checker is not None:  # the meshes decide what the capsules flag
            for k, i in enumerate(t):
                if gap_0[k] <= m and not self._meets(base[i], q[i], go[0][i, -1], q[i, 1]):
                    gap_0[k] = m + 1e-3
                if gap_1[k] <= m and not self._meets(base[i], q[i], q[i, 0], go[1][i, -1]):
                    gap_1[k] = m + 1e-3
        left = np.abs(goal[t] - q[t]).max(axis=-1)  # (T, 2) the largest joint still to go
        prefer0 = left[:, 0] <= left[:, 1]
        ok0, ok1 = gap_0 > m, gap_1 > m
        go0 = (ok0 & (prefer0 | ~ok1)) & active[t, 0]
        go1 = ~go0 & ok1 & active[t, 1]
        neither = ~go0 & ~go1
        out[t[go0], 1] = 0.0
        out[t[go1], 0] = 0.0
        self.holds += int(go0.sum() + go1.sum())
        if neither.any() and not self.cfg.back_off:
            out[t[neither]] = 0.0
            self.holds += 2 * int(neither.sum())
        elif neither.any():
            r = t[neither]
            # Back off the arm with the smaller look-ahead gap (it is the one moving into the other).
            back = np.where(gap_0[neither] < gap_1[neither], 0, 1)
            back = np.where(active[r, back], back, 1 - back)
            rev = -scale_step(goal[r, back] - q[r, back])
            out[r, 1 - back] = 0.0
            out[r, back] = rev * active[r, back][:, None]
            self.holds += 2 * int(neither.sum())
        moving = np.abs(out).max(axis=-1) > 0
        self.waited = np.where(wants & ~moving, self.waited + 1, 0)
        return out

    def _into_still(self, q, base, go, still, wants, out) -> None:
        """One arm moving toward the other, which stands still: the mover's goal may have been refined
        toward a moving target since the goal tracker checked its line (it checks a new goal's line, not
        a refined one's). Where the look-ahead meets the still arm, the mover holds this step and its goal
        is solved afresh (the tracker then checks it against the arm where it stands)."""
        m = self.cfg.margin
        for a in range(2):
            b = 1 - a
            rows = np.flatnonzero(wants[:, a] & ~wants[:, b])
            if rows.size == 0:
                continue
            pa, pb = (go[a][rows], still[b][rows]) if a == 0 else (still[b][rows], go[a][rows])
            near = rows[pair_clearance(pa, base[rows, 0, None], pb, base[rows, 1, None]).min(axis=1) <= m]
            for i in near:
                ends = (go[0][i, -1], q[i, 1]) if a == 0 else (q[i, 0], go[1][i, -1])
                if self.checker is None or self._meets(base[i], q[i], *ends):
                    out[i, a] = 0.0
                    self.waited[i, a] = self.cfg.resolve_after - 1  # flagged by stuck() after this step
                    self.holds += 1

    def _meets(self, base: np.ndarray, q: np.ndarray, end0: np.ndarray, end1: np.ndarray) -> bool:
        """Whether the meshes of arm 0 moving q[0] -> end0 and arm 1 moving q[1] -> end1 together touch.

        The checker walks its first arm's line and takes the other as far along as the same number of
        control steps goes, so the arm with the longer line goes first: the other's line is then walked
        whole (with a still first arm, the other's would be checked where it stands only)."""
        if np.abs(end1 - q[1]).max() > np.abs(end0 - q[0]).max():
            return bool(self.checker.hits(base[1], q[1], end1, (base[0], q[0], end0)))
        return bool(self.checker.hits(base[0], q[0], end0, (base[1], q[1], end1)))

    def stuck(self) -> np.ndarray:
        """(E, 2) arms whose goal should be solved afresh before the next step: those that have waited
        ``resolve_after`` steps in a row (their waits restart at zero), and those whose wait ended at the
        last step (their goal was checked against the other arm on its way, which it no longer is)."""
        if self.waited is None:
            return np.zeros((0, 2), dtype=bool)
        out = self.waited >= self.cfg.resolve_after
        if self._resume is not None and self._resume.shape == out.shape:
            out |= self._resume & (self.waited == 0)
        self.waited[self.waited >= self.cfg.resolve_after] = 0
        self._resume = np.zeros_like(out)
        return out

"""Per-arm observation features, each in that arm's base frame; shared by the env and ``ReachPolicy``.

One frame of one arm is a flat float vector (``FRAME_DIM``):

=========================  ====  =====================================================================
block                      dims  why
=========================  ====  =====================================================================
desk normal + base height   4    the base pose relative to the desk plane (its only meaning here)
q (scaled to [-1, 1])       7    joint configuration (limits matter)
grasp pos, rot 6D           9    end-effector pose (rotation as first two matrix columns: continuous)
target pos, rot 6D          9    target pose
error x10, rotvec           6    target minus current, coarse scale
error fine (x100, clip 1)   6    the last centimetres, where precision is decided
links                      27    LINK_POINTS positions (arm shape)
links - target             27    target-relative link positions
other arm links + flag     28    the other arm's LINK_POINTS in this base frame; flag 0 when alone
DLS step dir, fine          14    damped-least-squares joint step J^+ e: direction (max |.| = 1) and
                                  clip(10 x step, +-1); the local "which way" that IK would take
proximity                   9    closest own-to-other link pair (distance, vector), lowest link height
                                  above the desk, closest hand-to-upper-arm pair (distance, vector):
                                  the three ways an arm collides, made explicit
IK goal step, far, flag    15    the joints of an IK solution for the target that ``GoalTracker`` keeps
                                  per arm (the branch whose straight joint line is clearest of the
                                  desk, the arm itself and the other arm, ``BranchChoice``, checked
                                  with the collision meshes when a ``LineChecker`` is given; refined
                                  as the target moves; where no checked branch has a clear line, a
                                  via configuration first, ``BranchChoice.via``): the straight joint
                                  step toward it (largest joint = 1), clip((goal - q) / 0.5, +-1),
                                  and 1 when the solve converged
clearance ahead             9    along that straight joint line, 3 and 10 steps ahead and at the goal
                                  (numpy FK): lowest link height above the desk, nearest distance to
                                  the other arm's links (as they are now), nearest hand-to-upper-arm
                                  distance — where the straight line would collide, before it does
both arms ahead             3    at the same three points, the nearest distance between this arm's
                                  links and the other arm's links on *its* straight line to *its* goal
                                  (``links_ahead``; capped at 1 m, 1 when alone): the two moving together
=========================  ====  =====================================================================

The policy sees two frames (current and previous), so ``OBS_SHAPE = (2, FRAME_DIM)`` per arm.

Blocks are only ever appended, so an actor trained on a shorter frame (``V1_FRAME_DIM``, before the IK
goal block) reads the first ``frame_dim`` columns of the current layout and computes what it did.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.threads import one_blas_thread
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = [
    "FRAME_DIM",
    "V1_FRAME_DIM",
    "FRAME_DIMS",
    "HISTORY",
    "OBS_SHAPE",
    "GOAL_DIM",
    "AHEAD_DIM",
    "V2_FRAME_DIM",
    "BranchChoice",
    "GoalScene",
    "GoalTracker",
    "links_ahead",
    "ahead_in_both_frames",
    "arm_frames",
    "pose_errors",
]

HISTORY = 2
V1_FRAME_DIM = 4 + 7 + 9 + 9 + 6 + 6 + 27 + 27 + 28 + 14 + 9
GOAL_DIM = 15 + 9
_LOOKAHEAD = (3, 10)  # steps of MAX_DELTA_Q along the straight joint line (then the goal itself)
_LOOK_DQ = np.array([k * MAX_DELTA_Q for k in _LOOKAHEAD] + [np.inf])
AHEAD_DIM = 3
V2_FRAME_DIM = V1_FRAME_DIM + GOAL_DIM
FRAME_DIM = V2_FRAME_DIM + AHEAD_DIM
FRAME_DIMS = (V1_FRAME_DIM, V2_FRAME_DIM, FRAME_DIM)
"""Frame widths a checkpoint may have been trained on (each a prefix of the current layout)."""
_EXACT_POS, _EXACT_ROT = 2e-4, 2e-3  # a goal this close to its target is not refined again
_GOAL_FAR = 0.5
_FAR = 1e3  # m: where an absent other arm's points are put for the clearance block  # rad: joint distance that saturates the coarse goal block
_HAND_POINTS = [6, 7, 8]  # LINK_POINTS indices of the flange, hand and grasp frame
_UPPER_POINTS = [0, 1, 2]  # shoulder, upper arm, elbow
_DLS_DAMPING = 0.05
OBS_SHAPE = (HISTORY, FRAME_DIM)
_MID = (JOINT_UPPER + JOINT_LOWER) / 2
_HALF = (JOINT_UPPER - JOINT_LOWER) / 2


@dataclass(frozen=True)
class BranchChoice:
    """How ``GoalTracker`` picks among IK branches when it knows the scene (``GoalScene``).

    A new goal is solved from the arm's joints and ``restarts`` seeds (a fixed table, drawn once per
    tracker); each converged branch is
    scored along the straight joint line the goal step shows (sampled at ``path_steps`` control steps):
    ``joint_weight * max |goal - q| + shortfall_weight * (desk + self + arm shortfalls)``, where a
    shortfall is how far the lowest link point comes below ``desk_clear`` above the desk, the hand comes
    within ``self_clear`` of the upper arm, or any link point within ``arm_clear`` of the other arm's
    link points at the same step (the other arm on its own straight line to its goal). The link points
    are centrelines, so the clearances include the links' radii. The cheapest branch wins.

    Measured on the shipped dual test split with the straight line to the goal as controller (no
    learning, ``evaluate --baseline goal``): the nearest branch 66% success (300 tasks), these scores
    alone 89% (2000), with the ``LineChecker`` verification 97.35% (2000), with via points as well 98.9%
    (2000); 16 / 32 / 64 seeds gave 79% / 95% / 97% (300 tasks, 6 branches verified at 0.15 rad).
    """

    restarts: int = 64
    desk_clear: float = 0.10
    self_clear: float = 0.12
    arm_clear: float = 0.30
    joint_weight: float = 0.3
    shortfall_weight: float = 20.0
    path_steps: tuple[int, ...] = (2, 4, 6, 9, 12, 16, 20, 25, 30, 40, 50, 60)
    verify: int = 16
    """With a ``checker``: how many of the cheapest branches the mesh check may try, per new goal."""
    via: int = 200
    """With a ``checker``: a row none of whose checked branches is clear goes through a via configuration,
    the first two-segment path the mesh check finds clear (the partner keeps going along its line) among
    this many (via, branch) pairs, shortest first (the sum of the segments' largest joint distances);
    the vias are the fixed seeds and the target's own branches. 0: no via points."""
    via_branches: int = 8
    """The cheapest converged branches a via path may end on."""
    via_reached: float = 0.1
    """rad (largest joint) from its via point at which a row's goal becomes the branch behind it."""


@dataclass
class GoalScene:
    """What a branch choice keeps clear of, per row of a ``GoalTracker.update`` call.

    ``base``: (B, 4, 4) each row's base pose in the world (the desk is the plane z = 0).
    ``partner``: (B,) the index, within the same call, of the arm this row must keep clear of, or -1.
    ``other_base``, ``other_q``: (B, 4, 4) and (B, 7), an arm that is not in the call and holds still,
    for rows whose ``partner`` is -1 (NaN rows of ``other_q``: none).
    """

    base: np.ndarray
    partner: np.ndarray
    other_base: np.ndarray | None = None
    other_q: np.ndarray | None = None

    def still_other(self, row: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(base, q) of the still arm row ``row`` keeps clear of, or None."""
        if self.other_q is None or np.isnan(self.other_q[row]).any():
            return None
        return self.other_base[row], self.other_q[row]


class GoalTracker:
    """One IK goal (7 joints) per row, kept across control steps; what the IK goal block shows.

    A row without a goal (new episode, ``reset``, a target that jumped) is solved afresh. Without a
    ``GoalScene`` the solve starts from its current joints — the nearby branch — with random restarts
    when that does not converge (the converged solution nearest the joints wins). With one, every
    branch from the joints and the tracker's ``BranchChoice.restarts`` fixed seeds is scored by the clearance along
    its straight joint line (``BranchChoice``), and rows solved together whose arms are partners are
    scored once more against each other's choice. A row with a goal refines it for a few iterations
    toward the (possibly moving) target and is re-solved only when the refinement stops converging.
    Goals are in each row's base frame, batched; the env and ``ReachPolicy`` use this same class.
    """

    def __init__(
        self,
        rows: int,
        *,
        refine_iters: int = 3,
        solve_iters: int = 30,
        restarts: int = 8,
        pos_tol: float = 2e-3,
        rot_tol: float = 2e-2,
        seed: int = 0,
        choice: BranchChoice | None = None,
        checker=None,
    ) -> None:
        self.refine_iters, self.solve_iters, self.restarts = refine_iters, solve_iters, restarts
        self.pos_tol, self.rot_tol = pos_tol, rot_tol
        self.choice = choice or BranchChoice()
        self.checker = checker  # a ``vlinbt.policy.world.LineChecker``, or None (no mesh check)
        self.goal = np.zeros((rows, 7))
        self.has = np.zeros(rows, dtype=bool)
        self.ok = np.zeros(rows, dtype=bool)
        self.rng = np.random.default_rng(seed)
        self._seeds = np.random.default_rng(seed).uniform(JOINT_LOWER, JOINT_UPPER, (self.choice.restarts, 7))
        # Rows whose goal was exact for the target (p, R flattened) in ``_still``: the same target again
        # needs no forward kinematics to know that (the check would give the same answer).
        self._exact = np.zeros(rows, dtype=bool)
        self._still = np.full((rows, 12), np.nan)
        # Rows on their way to a via point (``BranchChoice.via``; the goal shown is the via) and the
        # branch that follows it.
        self.on_via = np.zeros(rows, dtype=bool)
        self.final = np.zeros((rows, 7))

    def reset(self, rows: np.ndarray | slice | int | None = None) -> None:
        """Forget the goals of some rows (None: all)."""
        sel = slice(None) if rows is None else rows
        self.has[sel] = False
        self._exact[sel] = False
        self.on_via[sel] = False

    @one_blas_thread
    def update(
        self,
        rows: np.ndarray,
        q: np.ndarray,
        p_t: np.ndarray,
        r_t: np.ndarray,
        scene: GoalScene | Callable[[], GoalScene] | None = None,
    ) -> np.ndarray:
        """Goals (len(rows), 7) of ``rows`` for joints q (len(rows), 7) and base-frame targets.

        ``scene`` (or a function making it, called only when some row needs a new goal) turns on the
        branch choice; None: the nearest branch."""
        rows = np.asarray(rows)
        held = self._advance(rows, q)
        goal = self.goal[rows].copy()
        ok = held.copy()  # a row on its way to a via point goes there
        key = np.concatenate([p_t, r_t.reshape(-1, 9)], axis=1)
        same = self._exact[rows] & self.has[rows] & (key == self._still[rows]).all(axis=1) & ~held
        ok[same] = True  # the target of last tick, for which the goal was exact
        old = self.has[rows] & ~same & ~held
        exact_rows = same.copy()
        if old.any():
            i = np.flatnonzero(old)
            p, r = kin.fk(goal[i])
            ep, er = kin.pose_error(p, r, p_t[i], r_t[i])
            exact = (np.linalg.norm(ep, axis=1) < _EXACT_POS) & (np.linalg.norm(er, axis=1) < _EXACT_ROT)
            ok[i[exact]] = True  # a still target: the goal needs no work
            exact_rows[i[exact]] = True
            i = i[~exact]
            if len(i):
                g, ep, er = kin.solve_ik(p_t[i], r_t[i], goal[i], iters=self.refine_iters, null_gain=0.0)
                goal[i], ok[i] = g, (ep < self.pos_tol) & (er < self.rot_tol)
        new = ~ok
        if new.any():
            i = np.flatnonzero(new)
            if scene is None:
                goal[i], ok[i] = self._solve(q[i], p_t[i], r_t[i])
            else:
                goal[i], ok[i], via = self._choose(
                    i, q, p_t, r_t, goal, scene() if callable(scene) else scene
                )
                for j, v in via.items():  # the via point first, then the branch
                    self.final[rows[j]], goal[j], self.on_via[rows[j]] = goal[j], v, True
                    exact_rows[j] = False
        self.goal[rows], self.ok[rows], self.has[rows] = goal, ok, True
        self._exact[rows], self._still[rows] = exact_rows, key
        return goal

    def _advance(self, rows: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Which of ``rows`` keep the goal they hold (bool, len(rows)): those still on the way to their
        via point. A row at its via point takes its branch (refined toward the target as any kept goal)."""
        at_via = self.on_via[rows] & (np.abs(q - self.goal[rows]).max(axis=1) < self.choice.via_reached)
        if at_via.any():
            r = rows[at_via]
            self.goal[r], self.on_via[r], self._exact[r] = self.final[r], False, False
        return self.on_via[rows].copy()

    def _branches(self, q, p_t, r_t, fixed_seeds: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """IK solutions (k, n, 7) from the joints (first) and other seeds, and which converged (k, n).

        The other seeds are fresh random ones, or with ``fixed_seeds`` the tracker's own table of
        ``BranchChoice.restarts`` (the same for every row and call: a row's branches depend on its own
        problem alone, not on which rows are solved with it).
        """
        n = q.shape[0]
        if fixed_seeds:
            others = np.broadcast_to(self._seeds[:, None], (len(self._seeds), n, 7))
        else:
            others = self.rng.uniform(JOINT_LOWER, JOINT_UPPER, (self.restarts, n, 7))
        seeds = np.concatenate([q[None], others])
        k = len(seeds)
        qs, ep, er = kin.solve_ik(
            np.tile(p_t, (k, 1)),
            np.tile(r_t, (k, 1, 1)),
            seeds.reshape(-1, 7),
            iters=self.solve_iters,
            null_gain=0.0,
        )
        return qs.reshape(k, n, 7), ((ep < self.pos_tol) & (er < self.rot_tol)).reshape(k, n)

    def _solve(self, q, p_t, r_t) -> tuple[np.ndarray, np.ndarray]:
        qs, conv = self._branches(q, p_t, r_t)
        n = q.shape[0]
        # The first seed (the current joints) wins when it converges; else the nearest converged one;
        # else the first seed's best effort.
        cost = np.abs(qs - q[None]).sum(axis=2) + np.where(conv, 0.0, 1e6)
        cost[0] = np.where(conv[0], -1.0, cost[0])
        best = np.argmin(cost, axis=0)
        best[~conv.any(axis=0)] = 0
        return qs[best, np.arange(n)], conv[best, np.arange(n)]

    def _choose(self, i, q, p_t, r_t, goal, scene: GoalScene) -> tuple[np.ndarray, np.ndarray, dict]:
        """Goals and convergence for the call's rows ``i`` by ``BranchChoice`` (``goal``: the call's
        goals so far, whose rows outside ``i`` are kept goals; a row on its way to a via point: the via),
        and the rows that go through a via point first ({call position: via joints})."""
        c = self.choice
        qs, conv = self._branches(q[i], p_t[i], r_t[i], fixed_seeds=True)
        k, n = conv.shape
        dq = np.asarray(c.path_steps, float) * MAX_DELTA_Q  # the sampled control steps, in rad
        m = len(dq)
        base = scene.base[i]
        # (m, k, n, 9, 3) world link points along every branch's straight line
        path = _line_q(q[i][None], qs, dq)
        _, _, links = kin.fk_links(path.reshape(-1, 7), np.tile(base, (m * k, 1, 1)))
        links = links.reshape(m, k, n, 9, 3)
        low = links[:, :, :, 1:, 2].min(axis=3)
        sd = links[:, :, :, _UPPER_POINTS][:, :, :, None] - links[:, :, :, _HAND_POINTS][:, :, :, :, None]
        selfd = np.sqrt(np.einsum("...k,...k->...", sd, sd)).reshape(m, k, n, -1).min(axis=3)
        own = np.maximum(0.0, c.desk_clear - low).max(axis=0) + np.maximum(0.0, c.self_clear - selfd).max(
            axis=0
        )  # (k, n)
        fixed = c.joint_weight * np.abs(qs - q[i][None]).max(axis=2) + np.where(conv, 0.0, 1e6)
        partner = scene.partner[i]
        pos_in_i = {int(r): j for j, r in enumerate(i)}
        via: dict[int, np.ndarray] = {}  # call position of a row that goes through a via -> the via

        def other_line(j: int, chosen: np.ndarray | None):
            """(base, q0, goal) of the straight line of the arm row i[j] keeps clear of, or None: a
            kept goal's line, a still arm (goal = q0), or a partner solved in this call, at its joints
            until ``chosen`` (this call's choices, one per row of i) is given, and to its via point
            first when it takes one."""
            pr = int(partner[j])
            if pr < 0:
                still = scene.still_other(int(i[j]))
                return None if still is None else (still[0], still[1], still[1])
            jp = pos_in_i.get(pr)
            if jp is None:
                g = goal[pr]  # a kept goal (a via point while the arm is on its way there)
            elif chosen is None:
                g = q[pr]
            else:
                g = via.get(pr, chosen[jp])
            return scene.base[pr], q[pr], g

        def pick(chosen: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
            cost = fixed + c.shortfall_weight * own
            for j in range(n):
                other = other_line(j, chosen)
                if other is None:
                    continue
                ob, oq, og = other
                ol = kin.fk_links(_line_q(oq[None], og[None], dq)[:, 0], np.tile(ob, (m, 1, 1)))[2]
                diff = links[:, :, j, :, None] - ol[:, None, None]  # (m, k, 9, 9, 3)
                d = np.sqrt(np.einsum("...k,...k->...", diff, diff)).reshape(m, k, -1).min(axis=2)
                cost[:, j] += c.shortfall_weight * np.maximum(0.0, c.arm_clear - d).max(axis=0)
            best = np.argmin(cost, axis=0)
            best[~conv.any(axis=0)] = 0
            return best, cost

        # First every new row against its partner as it stands (a partner solved in the same call: at
        # its joints), then once more against the partner's first choice.
        best, cost = pick(None)
        if any(int(pr) in pos_in_i for pr in partner):
            best, cost = pick(qs[best, np.arange(n)])
        if self.checker is not None:
            best = self._verify(i, q, qs, conv, cost, best, scene, other_line, pos_in_i, via)
        return qs[best, np.arange(n)], conv[best, np.arange(n)], via

    def _verify(self, i, q, qs, conv, cost, best, scene, other_line, pos_in_i, via) -> np.ndarray:
        """Walk each new row's branches cheapest first and keep the first whose straight line the mesh
        check (``checker``) finds clear, against the other arm on its line (``other_line``; a partner
        solved in the same call on its verified choice); at most ``BranchChoice.verify`` branches, else
        the cheapest stays and, when none is clear, the row goes through a via point if one is found
        (``_via``; added to ``via``). A row whose partner in the call changed its line after this row
        was checked is checked again."""
        best = best.copy()
        n = len(i)
        checked_against: dict[int, tuple] = {}  # row j -> the partner line it was verified against

        def line_of(jp: int) -> tuple:
            pr = int(i[jp])
            return ("via", int(best[jp])) if pr in via else (int(best[jp]),)

        def verify(j: int) -> None:
            other = other_line(j, qs[best, np.arange(n)])
            order = [int(b) for b in np.argsort(cost[:, j], kind="stable") if conv[b, j]]
            for b in order[: self.choice.verify]:
                if not self.checker.hits(scene.base[i[j]], q[i[j]], qs[b, j], other):
                    best[j] = b
                    break
            else:
                if (found := self._via(i, j, q, qs, order, scene, other)) is not None:
                    best[j], via[int(i[j])] = found
            jp = pos_in_i.get(int(scene.partner[i[j]]))
            if jp is not None:
                checked_against[j] = line_of(jp)

        for j in range(n):
            verify(j)
        for j, seen in list(checked_against.items()):
            if int(i[j]) not in via and line_of(pos_in_i[int(scene.partner[i[j]])]) != seen:
                verify(j)
        return best

    def _via(self, i, j, q, qs, order, scene, other) -> tuple[int, np.ndarray] | None:
        """(branch, via joints) of the shortest two-segment path for row i[j] that the mesh check finds
        clear: q -> via against the other arm on its line ``other``, then via -> branch against the other
        arm from where it is by then along the rest of its line; None when none of the
        ``BranchChoice.via`` shortest pairs is clear."""
        c = self.choice
        if c.via <= 0 or not order:
            return None
        base, q0 = scene.base[i[j]], q[i[j]]
        ends = order[: c.via_branches]
        vias = np.concatenate([self._seeds, qs[order, j]])
        first = np.abs(vias - q0).max(axis=1)
        cost = first[:, None] + np.abs(qs[ends, j][None] - vias[:, None]).max(axis=2)  # (vias, ends)
        clear_first: dict[int, bool] = {}
        for flat in np.argsort(cost, axis=None, kind="stable")[: c.via]:
            vi, ei = divmod(int(flat), len(ends))
            if vi not in clear_first:
                clear_first[vi] = not self.checker.hits(base, q0, vias[vi], other)
            if not clear_first[vi]:
                continue
            rest = None
            if other is not None:
                ob, oq, og = other
                rest = (ob, _line_q(oq, og, first[vi : vi + 1])[0], og)
            if not self.checker.hits(base, vias[vi], qs[ends[ei], j], rest):
                return ends[ei], vias[vi]
        return None


def _line_q(q: np.ndarray, g: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """(K, ..., 7): the configurations on the straight joint line from q to g where the largest joint
    has moved dq (K,) rad (stopping at g; inf: g). q and g broadcast against each other."""
    d = g - q
    big = np.maximum(np.abs(d).max(axis=-1, keepdims=True), 1e-9)
    return q[None] + d[None] * np.minimum(1.0, dq.reshape((-1,) + (1,) * d.ndim) / big[None])


def _clearances(
    links_b: np.ndarray, world_z: np.ndarray, height: np.ndarray, other_b: np.ndarray | None
) -> np.ndarray:
    """(B, 3): lowest link height above the desk, nearest other-arm distance (capped at 1 m; 1 when
    alone), nearest hand-to-upper-arm distance; links_b (B, 9, 3) and other_b (B, 9, 3) in the base
    frame (an absent other arm: points far away)."""
    b = links_b.shape[0]
    low = np.einsum("bkj,bj->bk", links_b[:, 1:], world_z).min(axis=1) + height[:, 0]
    if other_b is None:
        near = np.ones(b)
    else:
        diff = other_b[:, None] - links_b[:, :, None]
        near = np.sqrt(np.einsum("bijk,bijk->bij", diff, diff).reshape(b, -1).min(axis=1))
    sd = links_b[:, _UPPER_POINTS][:, None] - links_b[:, _HAND_POINTS][:, :, None]
    selfd = np.sqrt(np.einsum("bijk,bijk->bij", sd, sd).reshape(b, -1).min(axis=1))
    return np.stack([low, np.minimum(near, 1.0), selfd], axis=1)


def _ahead_q(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(m, B, 7): the lookahead configurations on the straight joint line from q to g (last: g)."""
    return _line_q(q, g, _LOOK_DQ)


def links_ahead(q: np.ndarray, goal_q: np.ndarray, base_mat: np.ndarray | None = None) -> np.ndarray:
    """(B, m, 9, 3) link points at the lookahead configurations toward goal_q (world frame with
    ``base_mat`` (B, 4, 4), else base frame): what ``arm_frames`` takes as ``other_ahead``."""
    m, b = len(_LOOK_DQ), q.shape[0]
    qs = _ahead_q(q, goal_q).reshape(-1, 7)
    _, _, links = kin.fk_links(qs, None if base_mat is None else np.tile(base_mat, (m, 1, 1)))
    return links.reshape(m, b, 9, 3).transpose(1, 0, 2, 3)


def ahead_in_both_frames(
    q: np.ndarray, goal_q: np.ndarray, base_rot: np.ndarray, base_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``links_ahead`` in the base frame and in the world frame (both (B, m, 9, 3)), from one FK.

    An arm's own lookahead (``arm_frames``' ``own_ahead``) is in its base frame; the other arm reads it
    in the world frame (``other_ahead``). One FK and a rigid transform give both.
    """
    own = links_ahead(q, goal_q)
    b = own.shape[0]
    world = own.reshape(b, -1, 3) @ base_rot.transpose(0, 2, 1) + base_pos[:, None]
    return own, world.reshape(own.shape)


def _goal_block(
    q: np.ndarray,
    goal: tuple[np.ndarray, np.ndarray],
    world_z: np.ndarray,
    height: np.ndarray,
    other_b: np.ndarray | None,
    other_ahead_b: np.ndarray | None,
    own_ahead: np.ndarray | None = None,
) -> np.ndarray:
    """The IK goal block, the clearance lookahead along the straight joint line to the goal, and the
    distance to the other arm moving along its own line (other_ahead_b (B, m, 9, 3), base frame).
    ``own_ahead``: this arm's ``links_ahead`` toward ``goal`` in its base frame, when already computed."""
    b = q.shape[0]
    g, ok = goal
    d = g - q
    step = d / np.maximum(np.abs(d).max(axis=1, keepdims=True), MAX_DELTA_Q)
    m = len(_LOOK_DQ)
    if own_ahead is None:
        own_ahead = links_ahead(q, g)
    links = own_ahead.transpose(1, 0, 2, 3).reshape(m * b, 9, 3)  # base frame, lookahead-major
    clear = _clearances(
        links,
        np.tile(world_z, (m, 1)),
        np.tile(height, (m, 1)),
        None if other_b is None else np.tile(other_b, (m, 1, 1)),
    ).reshape(m, b, 3)
    if other_ahead_b is None:
        both = np.ones((b, m))
    else:
        diff = other_ahead_b[:, :, None] - own_ahead[:, :, :, None]  # (B, m, 9, 9, 3)
        both = np.sqrt(np.einsum("bmijk,bmijk->bmij", diff, diff).reshape(b, m, -1).min(axis=2))
    return np.concatenate(
        [step, np.clip(d / _GOAL_FAR, -1.0, 1.0), ok[:, None].astype(float), *clear, np.minimum(both, 1.0)],
        axis=1,
    )


def to_base(r_b: np.ndarray, p_b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Points x (B, ..., 3) in world -> base frames (rotations r_b (B, 3, 3), origins p_b (B, 3))."""
    shape = x.shape
    xb = x.reshape(shape[0], -1, 3) - p_b[:, None]
    return (xb @ r_b).reshape(shape)  # row vectors: x @ R == (R^T x^T)^T


def pose_errors(
    ee_pos: np.ndarray, ee_rot: np.ndarray, t_pos: np.ndarray, t_rot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Position error norms (B,) and orientation error angles (B,) between grasp frames and targets."""
    ep, er = kin.pose_error(ee_pos, ee_rot, t_pos, t_rot)
    return np.linalg.norm(ep, axis=1), np.linalg.norm(er, axis=1)


def arm_frames(
    base_pos: np.ndarray,
    base_rot: np.ndarray,
    q: np.ndarray,
    ee_pos: np.ndarray,
    ee_rot: np.ndarray,
    links: np.ndarray,
    t_pos: np.ndarray,
    t_rot: np.ndarray,
    other_links: np.ndarray | None,
    goal: tuple[np.ndarray, np.ndarray] | None = None,
    other_ahead: np.ndarray | None = None,
    own_ahead: np.ndarray | None = None,
) -> np.ndarray:
    """One observation frame per row (B, FRAME_DIM); every pose input is world-frame.

    Shapes: base_pos (B, 3), base_rot (B, 3, 3), q (B, 7), ee_pos (B, 3), ee_rot (B, 3, 3),
    links (B, 9, 3), t_pos (B, 3), t_rot (B, 3, 3), other_links (B, 9, 3) or None (arm alone; rows of
    NaN also count as absent), goal = (joints (B, 7), converged (B,)) from a ``GoalTracker``, or None
    (the block is zeros: for actors trained on the V1 frame, which do not read it), other_ahead
    (B, m, 9, 3) the other arm's ``links_ahead`` in the world frame, or None (arm alone; NaN rows also
    count as absent), own_ahead (B, m, 9, 3) this arm's ``links_ahead`` toward the goal in its base
    frame, or None (computed here; ``ahead_in_both_frames`` gives it with the world-frame copy the other
    arm reads, from one FK).
    """
    b = q.shape[0]
    rt = base_rot.transpose(0, 2, 1)
    world_z = rt[:, :, 2]  # the desk normal in the base frame
    height = base_pos[:, 2:3]  # base height above the desk plane z = 0
    ee_b = to_base(base_rot, base_pos, ee_pos)
    ee_rb = rt @ ee_rot
    t_b = to_base(base_rot, base_pos, t_pos)
    t_rb = rt @ t_rot
    links_b = to_base(base_rot, base_pos, links)
    ep, er = kin.pose_error(ee_b, ee_rb, t_b, t_rb)
    err = np.concatenate([ep, er], axis=1)
    jac, _, _ = kin.jacobian(q)  # base frame, from the joints alone
    jjt = jac @ jac.transpose(0, 2, 1) + np.eye(6) * _DLS_DAMPING**2
    dls = (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, err[..., None]))[..., 0]
    dls_dir = dls / np.maximum(np.abs(dls).max(axis=1, keepdims=True), 1e-6)
    if other_links is None:
        other = np.zeros((b, 27))
        flag = np.zeros((b, 1))
    else:
        absent = np.isnan(other_links).any(axis=(1, 2))
        other = to_base(base_rot, base_pos, np.nan_to_num(other_links) if absent.any() else other_links)
        other = other.reshape(b, 27)
        other[absent] = 0.0
        flag = (~absent).astype(float)[:, None]
    # Proximity blocks (base frame vectors, world heights).
    ob_or_none = None
    if other_links is None:
        near_d, near_v = np.ones((b, 1)), np.zeros((b, 3))
    else:
        ob = other.reshape(b, 9, 3)
        ob_or_none = np.where(flag[:, :, None] > 0, ob, _FAR)
        diff = ob[:, None, :, :] - links_b[:, :, None, :]  # (B, 9 own, 9 other, 3)
        dist = np.linalg.norm(diff, axis=-1).reshape(b, -1)
        k = np.argmin(dist, axis=1)
        near_d = np.where(flag > 0, dist[np.arange(b), k][:, None], 1.0)
        near_v = np.where(flag > 0, diff.reshape(b, -1, 3)[np.arange(b), k], 0.0)
    ahead_b = None
    if other_ahead is not None and other_links is not None:
        nan = np.isnan(other_ahead).any(axis=(1, 2, 3))
        gone = nan | (flag[:, 0] == 0)
        ahead_b = to_base(base_rot, base_pos, np.nan_to_num(other_ahead) if nan.any() else other_ahead)
        ahead_b[gone] = _FAR
    low = links[:, 1:, 2].min(axis=1, keepdims=True)  # lowest link above the desk (world z)
    sd = links_b[:, _UPPER_POINTS][:, None] - links_b[:, _HAND_POINTS][:, :, None]  # (B, 3, 3, 3)
    sdist = np.linalg.norm(sd, axis=-1).reshape(b, -1)
    ks = np.argmin(sdist, axis=1)
    self_d = sdist[np.arange(b), ks][:, None]
    self_v = sd.reshape(b, -1, 3)[np.arange(b), ks]
    out = np.concatenate(
        [
            world_z,
            height,
            (q - _MID) / _HALF,
            ee_b,
            ee_rb[:, :, 0],
            ee_rb[:, :, 1],
            t_b,
            t_rb[:, :, 0],
            t_rb[:, :, 1],
            err * 10.0,
            np.clip(err * 100.0, -1.0, 1.0),
            links_b.reshape(b, 27),
            (links_b - t_b[:, None]).reshape(b, 27),
            other,
            flag,
            dls_dir,
            np.clip(dls * 10.0, -1.0, 1.0),
            np.minimum(near_d, 1.0),
            near_v,
            low,
            self_d,
            self_v,
            np.zeros((b, GOAL_DIM + AHEAD_DIM))
            if goal is None
            else _goal_block(q, goal, world_z, height, ob_or_none, ahead_b, own_ahead),
        ],
        axis=1,
    )
    return out.astype(np.float32)

"""The IK goal each arm's observation shows: ``GoalTracker`` keeps one per arm and picks its branch.

A new goal is an IK solution for the target, chosen among the branches from the arm's joints and a
fixed table of seeds so that the straight joint line to it stays clear of the desk, the arm itself and
the other arm (``BranchChoice``), verified with the collision meshes when a ``LineChecker``
(``vlinbt.policy.collision_checks``) is given; where no verified branch has a clear straight line, the
row goes through a via configuration first (``BranchChoice.via``). A kept goal is refined as the target
moves. The env and ``ReachPolicy`` use this same class.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.threads import one_blas_thread
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = [
    "BranchChoice",
    "GoalScene",
    "GoalTracker",
    "joint_line",
    "pair_dist2",
    "EINSUM_ORDER",
    "HAND_POINTS",
    "UPPER_POINTS",
]

_EXACT_POS, _EXACT_ROT = 2e-4, 2e-3  # a goal this close to its target is not refined again
HAND_POINTS = [6, 7, 8]  # LINK_POINTS indices of the flange, hand and grasp frame
UPPER_POINTS = [0, 1, 2]  # shoulder, upper arm, elbow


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
        self.checker = checker  # a ``vlinbt.policy.collision_checks.LineChecker``, or None (no mesh check)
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
        # The last call's (rows, p_t, r_t) as bytes when it left every one of its rows exact for that
        # target and off any via point: the same call again is answered from ``goal`` alone (the checks
        # below would all pass and change nothing). Any other call or a reset clears it.
        self._same_call: tuple | None = None

    def reset(self, rows: np.ndarray | slice | int | None = None) -> None:
        """Forget the goals of some rows (None: all)."""
        sel = slice(None) if rows is None else rows
        self._same_call = None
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
        problem_rows: int | None = None,
    ) -> np.ndarray:
        """Goals (len(rows), 7) of ``rows`` for joints q (len(rows), 7) and base-frame targets.

        ``scene`` (or a function making it, called only when some row needs a new goal) turns on the
        branch choice; None: the nearest branch. ``problem_rows``: a call that batches several
        independent problems of this many new rows each (an episode's arms, partners of each other):
        each problem's branch search gives the numbers its own call would."""
        rows = np.asarray(rows)
        p_t, r_t = np.asarray(p_t), np.asarray(r_t)
        call = (rows.tobytes(), p_t.dtype.str, p_t.tobytes(), r_t.dtype.str, r_t.tobytes())
        if call == self._same_call:  # most ticks: the last call's very target, every goal exact for it
            return self.goal[rows]  # fancy indexing: a copy
        self._same_call = None
        held = self._advance(rows, q)
        goal = self.goal[rows]  # fancy indexing: a copy
        has = self.has[rows]
        key = np.concatenate([p_t, r_t.reshape(-1, 9)], axis=1)
        same = self._exact[rows] & has & (key == self._still[rows]).all(axis=1) & ~held
        if same.all():  # every goal was exact for this very target (has, _exact stand)
            self.ok[rows], self._still[rows] = True, key
            self._remember(call, rows, key)
            return goal
        # a row on its way to a via point goes there; the target of last tick, for which the goal
        # was exact, needs no work
        ok = held | same
        old = has & ~ok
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
                    i, q, p_t, r_t, goal, scene() if callable(scene) else scene, problem_rows
                )
                for j, v in via.items():  # the via point first, then the branch
                    self.final[rows[j]], goal[j], self.on_via[rows[j]] = goal[j], v, True
                    exact_rows[j] = False
        self.goal[rows], self.ok[rows], self.has[rows] = goal, ok, True
        self._exact[rows], self._still[rows] = exact_rows, key
        if exact_rows.all():
            self._remember(call, rows, key)
        return goal

    def _remember(self, call: tuple, rows: np.ndarray, key: np.ndarray) -> None:
        """Keep ``call`` as ``_same_call`` when a repeat of it would take ``update``'s all-exact return
        with nothing to change: every row has an exact goal (ok), none is on its way to a via point,
        and the target compares equal to itself (no NaN)."""
        if (
            self.has[rows].all()
            and self._exact[rows].all()
            and not self.on_via[rows].any()
            and (key == key).all()
        ):
            self._same_call = call

    def _advance(self, rows: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Which of ``rows`` keep the goal they hold (bool, len(rows)): those still on the way to their
        via point. A row at its via point takes its branch (refined toward the target as any kept goal)."""
        on_via = self.on_via[rows]  # fancy indexing: a copy
        if not on_via.any():
            return on_via
        at_via = on_via & (np.abs(q - self.goal[rows]).max(axis=1) < self.choice.via_reached)
        if at_via.any():
            r = rows[at_via]
            self.goal[r], self.on_via[r], self._exact[r] = self.final[r], False, False
        return self.on_via[rows].copy()

    def _branches(
        self, q, p_t, r_t, fixed_seeds: bool = False, problem_rows: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """IK solutions (k, n, 7) from the joints (first) and other seeds, and which converged (k, n).

        The other seeds are fresh random ones, or with ``fixed_seeds`` the tracker's own table of
        ``BranchChoice.restarts`` (the same for every row and call: a row's branches depend on its own
        problem alone, and on the row count of its call (the kinematics' path), which ``problem_rows``
        fixes to that of a call of so many rows).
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
            path_rows=None if problem_rows is None else k * problem_rows,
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

    def _choose(
        self, i, q, p_t, r_t, goal, scene: GoalScene, problem_rows: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, dict]:
        """Goals and convergence for the call's rows ``i`` by ``BranchChoice`` (``goal``: the call's
        goals so far, whose rows outside ``i`` are kept goals; a row on its way to a via point: the via),
        and the rows that go through a via point first ({call position: via joints})."""
        c = self.choice
        qs, conv = self._branches(q[i], p_t[i], r_t[i], fixed_seeds=True, problem_rows=problem_rows)
        k, n = conv.shape
        dq = np.asarray(c.path_steps, float) * MAX_DELTA_Q  # the sampled control steps, in rad
        m = len(dq)
        base = scene.base[i]
        # (m, k, n, 9, 3) world link points along every branch's straight line
        path = joint_line(q[i][None], qs, dq)
        _, _, links = kin.fk_links(path.reshape(-1, 7), np.tile(base, (m * k, 1, 1)))
        links = links.reshape(m, k, n, 9, 3)
        low = links[:, :, :, 1:, 2].min(axis=3)
        sd2 = pair_dist2(links[:, :, :, UPPER_POINTS], links[:, :, :, HAND_POINTS], EINSUM_ORDER)
        selfd = np.sqrt(sd2).reshape(m, k, n, -1).min(axis=3)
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
                ol = kin.fk_links(joint_line(oq[None], og[None], dq)[:, 0], np.tile(ob, (m, 1, 1)))[2]
                d2 = pair_dist2(ol[:, None], links[:, :, j], EINSUM_ORDER)  # (m, k, 9, 9)
                d = np.sqrt(d2).reshape(m, k, -1).min(axis=2)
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
                rest = (ob, joint_line(oq, og, first[vi : vi + 1])[0], og)
            if not self.checker.hits(base, vias[vi], qs[ends[ei], j], rest):
                return ends[ei], vias[vi]
        return None


def joint_line(q: np.ndarray, g: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """(K, ..., 7): the configurations on the straight joint line from q to g where the largest joint
    has moved dq (K,) rad (stopping at g; inf: g). q and g broadcast against each other."""
    d = g - q
    big = np.maximum(np.abs(d).max(axis=-1, keepdims=True), 1e-9)
    return q[None] + d[None] * np.minimum(1.0, dq.reshape((-1,) + (1,) * d.ndim) / big[None])


def pair_dist2(other: np.ndarray, own: np.ndarray, order: tuple[int, int, int] = (0, 1, 2)) -> np.ndarray:
    """(..., N own, M other): squared distances between points own (..., N, 3) and other (..., M, 3),
    one coordinate at a time (numpy's broadcast over a trailing axis of 3 is several times slower), the
    squares summed in ``order``: (0, 1, 2) is what ``np.linalg.norm`` sums, (0, 2, 1) what ``np.einsum``
    sums over a contiguous axis of 3 (numpy 2), so each block keeps the numbers it was trained on
    (``tests/policy/test_policy_equivalence.py`` checks them against the code they replaced)."""
    d = other[..., None, :, order[0]] - own[..., :, None, order[0]]
    out = d * d
    for c in order[1:]:
        np.subtract(other[..., None, :, c], own[..., :, None, c], out=d)
        d *= d
        out += d
    return out


EINSUM_ORDER = (0, 2, 1)
"""``pair_dist2``'s order that gives ``np.einsum('...k,...k->...', d, d)``'s numbers."""

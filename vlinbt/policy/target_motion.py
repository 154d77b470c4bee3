"""Targets that move during a WsReach episode: per-arm schedules, where the target is at a step, and drawing them.

A schedule gives each arm up to ``MAX_MOVES`` moves. Move ``j`` of an arm starts at step ``start[j]`` and
ends at step ``end[j]`` with the target at pose ``(pos[j], quat[j])`` (world frame, quaternion xyzw), which
the joint configuration ``q[j]`` reaches. A jump has ``end == start``: from that step on the target is at
the new pose. A glide has ``end > start``: between the two steps the target moves at constant speed along
the straight line from the previous pose (and turns about one axis), reaching the new pose at ``end``.
Unused moves have ``start == -1``. Step ``t`` is the episode's step count after ``t`` control steps, 0 at
``set_task``; a control step is ``DT`` seconds.

``draw_schedules`` draws schedules for a batch of static tasks. Every new pose is checked the way the
static sampler checks its targets: an IK solution exists, it does not certainly hit the desk
(``certainly_hits_desk``) and PyBullet finds it free of self, desk and partner contact with every pose the
partner arm's target takes in that task. In a ``crossing`` task one arm's target glides (or jumps) to a
pose such that the straight line from its previous pose to the new one passes through the partner's path
(the segment from the partner's start grasp position to its final target).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.task_sampler import certainly_hits_desk, solve_ik_until_converged
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER

__all__ = [
    "DT",
    "MAX_MOVES",
    "SCHEDULE_FIELDS",
    "TargetMotionConfig",
    "TargetSchedule",
    "scheduled_poses",
    "draw_schedules",
]

DT = 1.0 / 30.0
"""Seconds per control step (``ReachConfig.max_steps`` = 300 steps is 10 s)."""
MAX_MOVES = 2
SCHEDULE_FIELDS = ("move_start", "move_end", "move_pos", "move_quat", "move_q", "crossing")


@dataclass
class TargetMotionConfig:
    """How target motions are drawn."""

    move_counts: tuple[float, float, float] = (0.3, 0.4, 0.3)
    """Probabilities of 0, 1 and 2 moves per arm (a task with no move at all is drawn again)."""
    glide_frac: float = 0.5
    """Fraction of moves that are glides; the rest are jumps."""
    jump_dist: tuple[float, float] = (0.03, 0.15)
    """Range of a jump's (or a non-crossing glide's) position change (m)."""
    max_turn: float = 0.5
    """Largest orientation change of one move (rad)."""
    glide_speed: tuple[float, float] = (0.05, 0.2)
    """Range of a glide's speed (m/s)."""
    first_move: tuple[int, int] = (10, 90)
    """Range of the step at which an arm's first move starts."""
    gap: tuple[int, int] = (15, 60)
    """Range of steps between the end of one move and the start of the next."""
    last_end: int = 220
    """Latest step at which a move may end (leaving time to reach the final target by step 300)."""
    crossing_frac: float = 0.6
    """Fraction of tasks (with two or more arms) in which a crossing move is tried (by one arm, then by
    the other when it has no move of its own); not every try finds a reachable, collision-free crossing
    pose, so fewer tasks cross (``TargetSchedule.crossing`` says which)."""
    crossing_start: tuple[int, int] = (5, 60)
    """Range of the step at which the crossing move starts (while the partner is on its way)."""
    crossing_beyond: tuple[float, float] = (0.05, 0.25)
    """The crossing target lies past the crossing point by this fraction of the way to it."""
    max_crossing_dist: float = 0.6
    """Longest crossing move (m)."""
    candidates: int = 16
    """Poses IK-solved together per attempt (four times as many for a crossing move)."""
    attempts: int = 8
    """Attempts per move before the move (or the crossing) is given up."""


@dataclass
class TargetSchedule:
    """Target-motion schedules of N tasks of n arms (see the module docstring)."""

    move_start: np.ndarray  # (N, n, MAX_MOVES) int32, -1 unused
    move_end: np.ndarray  # (N, n, MAX_MOVES) int32
    move_pos: np.ndarray  # (N, n, MAX_MOVES, 3)
    move_quat: np.ndarray  # (N, n, MAX_MOVES, 4)
    move_q: np.ndarray  # (N, n, MAX_MOVES, 7)
    crossing: np.ndarray  # (N,) bool

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def subset(self, idx) -> TargetSchedule:
        return TargetSchedule(**{k: v[idx] for k, v in self.arrays().items()})

    def arms(self, n: int) -> TargetSchedule:
        """The schedules of the first ``n`` arms (a crossing needs two arms, so one arm never crosses)."""
        out = {k: (v if k == "crossing" else v[:, :n]) for k, v in self.arrays().items()}
        if n < 2:
            out["crossing"] = np.zeros_like(self.crossing)
        return TargetSchedule(**out)


def _axis_angle(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues)."""
    ang = np.linalg.norm(v, axis=-1, keepdims=True)
    k = v / np.maximum(ang, 1e-12)
    kx = np.zeros(v.shape[:-1] + (3, 3))
    kx[..., 0, 1], kx[..., 0, 2], kx[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    kx[..., 1, 0], kx[..., 2, 0], kx[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    s, c = np.sin(ang)[..., None], np.cos(ang)[..., None]
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def scheduled_poses(
    t: np.ndarray,
    pos0: np.ndarray,
    rot0: np.ndarray,
    start: np.ndarray,
    end: np.ndarray,
    pos: np.ndarray,
    rot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Targets (R, 3), (R, 3, 3) at steps t (R,) of R arms whose episode began at (pos0, rot0) and whose
    moves are ``start``/``end`` (R, MAX_MOVES), ``pos`` (R, MAX_MOVES, 3), ``rot`` (R, MAX_MOVES, 3, 3)."""
    p, r = np.array(pos0, dtype=float), np.array(rot0, dtype=float)
    for j in range(start.shape[1]):
        s, e = start[:, j], end[:, j]
        done = (s >= 0) & (t >= e)
        gliding = (s >= 0) & (t >= s) & (t < e)
        if gliding.any():
            g = np.flatnonzero(gliding)
            f = ((t[g] - s[g]) / (e[g] - s[g]))[:, None]
            _, turn = kin.pose_error(p[g], r[g], pos[g, j], rot[g, j])  # rotvec of rot_j @ r^T
            p[g] = p[g] + f * (pos[g, j] - p[g])
            r[g] = _axis_angle(f * turn) @ r[g]
        p[done], r[done] = pos[done, j], rot[done, j]
    return p, r


class _Drawer:
    """Draws one task's schedule at a time with one PyBullet client (``world``, one copy)."""

    def __init__(self, cfg: TargetMotionConfig, rng: np.random.Generator, world: CollisionWorld) -> None:
        self.cfg, self.rng, self.world = cfg, rng, world

    def _free(self, a: int, q: np.ndarray, partner_qs: dict[int, list[np.ndarray]]) -> bool:
        """Arm a at q clear of the desk, itself and every listed configuration of every other arm."""
        others = [(b, qs) for b, qs in partner_qs.items() if b != a]
        combos = [[]]
        for b, qs in others:
            combos = [c + [(b, qb)] for c in combos for qb in qs]
        self.world.set_q(0, a, q)
        for c in combos:
            for b, qb in c:
                self.world.set_q(0, b, qb)
            if self.world.collisions()[0].any():
                return False
        return True

    def _pose(self, a, bm, q0, cand_p, cand_r, partner_qs):
        """The first candidate world pose (p (C, 3), R (C, 3, 3)) arm a reaches clear: (p, R, q) or None."""
        rb, ob = bm[:3, :3], bm[:3, 3]
        pb = (cand_p - ob) @ rb  # world to base frame
        r_b = rb.T @ cand_r
        seeds = np.clip(q0 + self.rng.normal(0, 0.1, (len(pb), 7)), JOINT_LOWER, JOINT_UPPER)
        seeds[0] = q0
        q, ep, er = solve_ik_until_converged(pb, r_b, seeds)
        ok = (ep < 1e-3) & (er < 1e-2) & (cand_p[:, 2] > 0.0) & ~certainly_hits_desk(q)
        for i in np.flatnonzero(ok):
            if self._free(a, q[i], partner_qs):
                return cand_p[i], cand_r[i], q[i]
        return None

    def _turns(self, r0: np.ndarray, m: int) -> np.ndarray:
        axis = self.rng.normal(size=(m, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        return _axis_angle(axis * self.rng.uniform(0, self.cfg.max_turn, (m, 1))) @ r0

    def _duration(self, dist: float) -> int:
        speed = self.rng.uniform(*self.cfg.glide_speed)
        return max(1, int(np.ceil(dist / (speed * DT))))

    def task(self, base_pos, base_quat, q_start, q_target, t_pos, t_rot):
        """One task's schedule arrays (n, MAX_MOVES, ...) and whether it crosses; None to draw again."""
        c, rng, n = self.cfg, self.rng, len(base_pos)
        self.world.set_bases(0, base_pos, base_quat)
        bm = kin.base_matrix(base_pos, base_quat)
        start = np.full((n, MAX_MOVES), -1, np.int32)
        end = np.full((n, MAX_MOVES), -1, np.int32)
        pos = np.zeros((n, MAX_MOVES, 3))
        rot = np.tile(np.eye(3), (n, MAX_MOVES, 1, 1))
        qs = np.zeros((n, MAX_MOVES, 7))
        counts = rng.choice(3, size=n, p=c.move_counts)
        crossing = n > 1 and rng.uniform() < c.crossing_frac
        if counts.sum() == 0 and not crossing:
            return None
        cross_arm = int(rng.integers(n)) if crossing else -1
        if crossing:
            counts[cross_arm] = 0  # its one move is the crossing one
        order = [a for a in range(n) if a != cross_arm] + ([cross_arm] if crossing else [])
        partner_qs = {a: [q_target[a]] for a in range(n)}
        for a in order:
            p0, r0, q0, t = t_pos[a], t_rot[a], q_target[a], int(rng.integers(*c.first_move))
            for j in range(int(counts[a])):
                glide = rng.uniform() < c.glide_frac
                found = None
                for _ in range(c.attempts):
                    d = rng.normal(size=(c.candidates, 3))
                    d *= (rng.uniform(*c.jump_dist, c.candidates) / np.linalg.norm(d, axis=1))[:, None]
                    found = self._pose(a, bm[a], q0, p0 + d, self._turns(r0, c.candidates), partner_qs)
                    if found is not None:
                        break
                if found is None:
                    break
                dur = self._duration(float(np.linalg.norm(found[0] - p0))) if glide else 0
                if t + dur > c.last_end:
                    break
                start[a, j], end[a, j] = t, t + dur
                pos[a, j], rot[a, j], qs[a, j] = found
                partner_qs[a].append(found[2])
                p0, r0, q0 = found
                t = t + dur + int(rng.integers(*c.gap))
        if crossing:
            crossing = self._cross(
                cross_arm, bm, q_start, q_target, t_pos, t_rot, start, end, pos, rot, qs, partner_qs
            )
            if not crossing and counts[1 - cross_arm] == 0 and n == 2:
                # The other arm has no move of its own yet: let it cross instead.
                crossing = self._cross(
                    1 - cross_arm, bm, q_start, q_target, t_pos, t_rot, start, end, pos, rot, qs, partner_qs
                )
        if (start < 0).all():
            return None
        quat = kin.matrix_to_quat(rot.reshape(-1, 3, 3)).reshape(n, MAX_MOVES, 4)
        return start, end, pos, quat, qs, crossing

    def _cross(self, b, bm, q_start, q_target, t_pos, t_rot, start, end, pos, rot, qs, partner_qs) -> bool:
        """Give arm b one move whose straight line crosses its partner's path; False when none is found."""
        c, rng = self.cfg, self.rng
        a = 0 if b != 0 else 1
        a_start, _ = kin.fk(q_start[a][None], bm[a][None])
        used = np.flatnonzero(start[a] >= 0)
        a_end = pos[a, used[-1]] if len(used) else t_pos[a]
        p0, r0 = t_pos[b], t_rot[b]
        for _ in range(c.attempts):
            m = 4 * c.candidates
            u = rng.uniform(0.05, 0.95, (m, 1))
            cross = a_start[0] + u * (a_end - a_start[0])
            cand = cross + rng.uniform(*c.crossing_beyond, (m, 1)) * (cross - p0)
            # Within the Panda's reach: at most 0.8 m from its shoulder (0.333 m above the base).
            shoulder = bm[b][:3, 3] + bm[b][:3, 2] * 0.333
            near = (np.linalg.norm(cand - p0, axis=1) <= c.max_crossing_dist) & (
                np.linalg.norm(cand - shoulder, axis=1) <= 0.8
            )
            if not near.any():
                continue
            found = self._pose(
                b, bm[b], q_target[b], cand[near], self._turns(r0, int(near.sum())), partner_qs
            )
            if found is None:
                continue
            dist = float(np.linalg.norm(found[0] - p0))
            glide = dist > c.jump_dist[1] or rng.uniform() < c.glide_frac
            t = int(rng.integers(*c.crossing_start))
            dur = self._duration(dist) if glide else 0
            if t + dur > c.last_end:
                continue
            start[b, 0], end[b, 0] = t, t + dur
            pos[b, 0], rot[b, 0], qs[b, 0] = found
            return True
        return False


def draw_schedules(
    base_pos: np.ndarray,
    base_quat: np.ndarray,
    q_start: np.ndarray,
    q_target: np.ndarray,
    target_pos: np.ndarray,
    target_quat: np.ndarray,
    rng: np.random.Generator,
    cfg: TargetMotionConfig | None = None,
    world: CollisionWorld | None = None,
) -> TargetSchedule:
    """Schedules for N static tasks (their arrays (N, n, ...)); deterministic given ``rng``'s state.

    A task whose draw gives no move at all is drawn again. The arm chosen to cross moves once, the
    crossing move; when no crossing pose is found in ``cfg.attempts`` tries, the other arm tries instead
    if it has no move of its own, and otherwise the task keeps its other moves and is not ``crossing``."""
    cfg = cfg or TargetMotionConfig()
    n_tasks, n = base_pos.shape[:2]
    own = world is None
    world = CollisionWorld(n, 1) if own else world
    drawer = _Drawer(cfg, rng, world)
    out = {k: [] for k in SCHEDULE_FIELDS}
    try:
        for k in range(n_tasks):
            t_rot = kin.quat_to_matrix(np.asarray(target_quat[k], float))
            while True:
                got = drawer.task(
                    np.asarray(base_pos[k], float),
                    np.asarray(base_quat[k], float),
                    np.asarray(q_start[k], float),
                    np.asarray(q_target[k], float),
                    np.asarray(target_pos[k], float),
                    t_rot,
                )
                if got is not None:
                    break
            for key, v in zip(SCHEDULE_FIELDS, got):
                out[key].append(v)
    finally:
        if own:
            world.close()
    arr = {k: np.stack(v) for k, v in out.items()}
    for k in ("move_pos", "move_quat", "move_q"):
        arr[k] = arr[k].astype(np.float32)
    arr["crossing"] = arr["crossing"].astype(bool)
    return TargetSchedule(**arr)

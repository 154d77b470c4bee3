"""Drawing WsReach tasks (paper section V-A): ``WsReachConfig`` says how, ``TaskGenerator`` draws them.

Target mix (per arm, ``WsReachConfig``): ``uniform_frac`` of targets are uniform over the joint limits (the
paper's whole-workspace coverage); ``topdown_frac`` are top-down grasp poses (gripper z down, random yaw,
tilt <= ``topdown_tilt``) over the office working region in front of the base at desk/drawer heights
(z 0.02-0.30 m); the rest are horizontal "handle" poses (gripper pointing along the base's +x, as for
drawer handles) at z 0.04-0.22 m. Start configurations use the same mix, so episodes also begin from
office-like poses. Base poses cover the office layout: two bases 0.5-0.9 m apart along y, facing +x within
+-``base_yaw`` rad.

Office configurations are IK-solved in batches of 1024, and sampled configurations whose probe links
certainly penetrate the desk count as collisions without a PyBullet call (every accepted configuration
was checked by PyBullet).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlinbt.errors import ConfigError
from vlinbt.policy import kinematics as kin
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.sim.panda import HOME_Q, JOINT_LOWER, JOINT_UPPER, LINK_POINTS

__all__ = [
    "WsReachConfig",
    "TaskGenerator",
    "TARGET_KINDS",
    "TASK_FIELDS",
    "certainly_hits_desk",
    "DESK_PROBE_LINKS",
    "solve_ik_until_converged",
]

TARGET_KINDS = ("uniform", "topdown", "handle")
TASK_FIELDS = ("base_pos", "base_quat", "q_start", "q_target", "target_pos", "target_quat", "kind")


@dataclass
class WsReachConfig:
    """How WsReach tasks are drawn."""

    n_arms: int = 2
    """Arms per task (bases along y, index 0 at +y = "left")."""
    base_sep: tuple[float, float] = (0.5, 0.9)
    """Range of the distance between neighbouring bases (m)."""
    base_jitter: float = 0.05
    """Uniform +- jitter of each base's x and y (m)."""
    base_yaw: float = 0.26
    """Uniform +- yaw of each base about +x facing (rad, about 15 deg)."""
    uniform_frac: float = 0.5
    """Fraction of targets/starts uniform over the joint limits."""
    topdown_frac: float = 0.35
    """Fraction of top-down grasp poses over the working region; the rest are horizontal handle poses."""
    topdown_tilt: float = 0.15
    """Largest tilt of a top-down target from straight down (rad)."""
    region_x: tuple[float, float] = (0.25, 0.75)
    """Working region in the arm's base frame: x range (m)."""
    region_y: tuple[float, float] = (-0.45, 0.45)
    """Working region y range in the base frame (m)."""
    topdown_z: tuple[float, float] = (0.02, 0.30)
    """Heights of top-down targets above the desk (m)."""
    handle_z: tuple[float, float] = (0.04, 0.22)
    """Heights of handle targets (m)."""
    min_start_target_dist: float = 0.05
    """Resample a task whose start grasp pose is already this close to the target (m), for every arm."""
    max_tries: int = 200
    """Attempts per arm configuration before giving up on a task's base layout."""


def _rot(axis: int, a: np.ndarray) -> np.ndarray:
    """(n,) angles to (n, 3, 3) rotations about coordinate axis 0 (x), 1 (y) or 2 (z)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.zeros(a.shape + (3, 3))
    m[..., axis, axis] = 1.0
    m[..., i, i], m[..., i, j], m[..., j, i], m[..., j, j] = c, -s, s, c
    return m


# Exact-rejection pre-filter against the desk. These PyBullet links' frame origins lie inside their own
# convex collision hulls (depth to the hull surface, measured with a 0.1 mm probe sphere: link 1 1.7 cm,
# 2 0.4 cm, 3 1.8 cm, 5 2.6 cm, hand 8 2.0 cm; tests/policy/test_dataset.py re-measures it), so an origin
# more than _DESK_MARGIN below z = 0 means that link penetrates the desk: such a configuration is certainly
# in collision and is rejected without asking PyBullet. Every accepted configuration is checked by PyBullet. Bases
# stand on the desk (z = 0) and only yaw, so base-frame heights are world heights.
DESK_PROBE_LINKS = (1, 2, 3, 5, 8)
_DESK_PROBE_IDX = [LINK_POINTS.index(link) for link in DESK_PROBE_LINKS]
_DESK_MARGIN = 0.005
_POOL_BATCH = 1024  # configurations solved / drawn per pool refill


def certainly_hits_desk(q: np.ndarray) -> np.ndarray:
    """(B,) bool for joint rows q (B, 7) of an arm standing on the desk: True only where a link surely
    penetrates the desk plane (a probe-link origin lies more than 5 mm below it)."""
    _, _, links = kin.fk_links(np.asarray(q, dtype=float))
    return (links[:, _DESK_PROBE_IDX, 2] < -_DESK_MARGIN).any(axis=1)


def solve_ik_until_converged(
    p_t: np.ndarray,
    r_t: np.ndarray,
    q0: np.ndarray,
    iters: int = 60,
    damping: float = 0.02,
    step: float = 0.4,
    tol_pos: float = 1e-4,
    tol_rot: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``kin.solve_ik(..., null_gain=0)`` that stops iterating a row once it is within (tol_pos, tol_rot).

    Most office poses converge in under 10 of the 60 iterations; iterating only the rest is 2-3x cheaper.
    Returns (q, position error norm, rotation error angle) per row, like ``kin.solve_ik``.
    """
    q = np.array(q0, dtype=float)
    act = np.arange(q.shape[0])
    eye6 = np.eye(6) * damping**2
    for _ in range(iters):
        jac, p, r = kin.jacobian(q[act])
        ep, er = kin.pose_error(p, r, p_t[act], r_t[act])
        keep = (np.einsum("ij,ij->i", ep, ep) >= tol_pos**2) | (np.einsum("ij,ij->i", er, er) >= tol_rot**2)
        if not keep.all():
            act, jac, ep, er = act[keep], jac[keep], ep[keep], er[keep]
            if act.size == 0:
                break
        e = np.concatenate([ep, er], axis=1)
        jt = jac.transpose(0, 2, 1)
        x = np.linalg.solve(jac @ jt + eye6, e[..., None])
        dq = (jt @ x)[..., 0]
        n = np.abs(dq).max(axis=1, keepdims=True)
        dq *= np.minimum(1.0, step / np.maximum(n, 1e-12))
        q[act] = np.clip(q[act] + dq, JOINT_LOWER, JOINT_UPPER)
    p, r = kin.fk(q)
    ep, er = kin.pose_error(p, r, p_t, r_t)
    return q, np.linalg.norm(ep, axis=1), np.linalg.norm(er, axis=1)


class TaskGenerator:
    """Draws tasks with one PyBullet client; keeps pools of pre-drawn per-kind arm configurations.

    ``world`` (a ``CollisionWorld`` with ``cfg.n_arms`` arms) is borrowed when given, so one process can
    reuse its client across many seeded chunks; otherwise the generator makes and closes its own.
    """

    def __init__(
        self, cfg: WsReachConfig, rng: np.random.Generator, world: CollisionWorld | None = None
    ) -> None:
        self.cfg = cfg
        self.rng = rng
        self._own_world = world is None
        self.world = CollisionWorld(cfg.n_arms, 1) if world is None else world
        if self.world.n_arms != cfg.n_arms:
            raise ConfigError(f"TaskGenerator: world has {self.world.n_arms} arms, config {cfg.n_arms}")
        self._pool: dict[str, list[tuple[np.ndarray, bool]]] = {k: [] for k in TARGET_KINDS}

    def close(self) -> None:
        if self._own_world:
            self.world.close()

    def _office_poses(self, kind: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n target poses of one office kind in the base frame, plus IK seeds near them."""
        c, rng = self.cfg, self.rng
        pos = np.stack(
            [
                rng.uniform(*c.region_x, n),
                rng.uniform(*c.region_y, n),
                rng.uniform(*(c.topdown_z if kind == "topdown" else c.handle_z), n),
            ],
            axis=1,
        )
        if kind == "topdown":
            yaw = rng.uniform(-np.pi, np.pi, n)
            tilt_dir = rng.uniform(-np.pi, np.pi, n)
            tilt = rng.uniform(0, c.topdown_tilt, n)
            # Straight down is a pi rotation about x; tilt about a random horizontal axis.
            rots = _rot(2, tilt_dir) @ _rot(0, tilt) @ _rot(2, yaw - tilt_dir) @ _rot(0, np.full(n, np.pi))
            seeds = np.tile(HOME_Q, (n, 1))
            seeds[:, 6] = np.clip(HOME_Q[6] - yaw + np.arctan2(pos[:, 1], pos[:, 0]), -2.9, 2.9)
        else:
            roll = rng.choice([0.0, np.pi / 2, -np.pi / 2], n) + rng.uniform(-0.2, 0.2, n)
            heading = rng.uniform(-0.5, 0.5, n)
            rots = _rot(2, heading) @ _rot(1, np.full(n, np.pi / 2)) @ _rot(2, roll)
            seeds = np.tile([0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.785], (n, 1))
        seeds[:, 0] = np.arctan2(pos[:, 1], pos[:, 0])
        return pos, rots, seeds

    def _refill(self, kind: str) -> None:
        """Draw a batch of one kind at once (batched IK is ~50x cheaper per pose than one by one) and
        queue it in draw order, each configuration marked with ``certainly_hits_desk``."""
        n = _POOL_BATCH
        if kind == "uniform":
            q = self.rng.uniform(JOINT_LOWER, JOINT_UPPER, (n, 7))
        else:
            pos, rots, seeds = self._office_poses(kind, n)
            seeds = seeds + self.rng.normal(0, 0.2, seeds.shape)
            q, ep, er = solve_ik_until_converged(pos, rots, np.clip(seeds, JOINT_LOWER, JOINT_UPPER))
            q = q[(ep < 1e-3) & (er < 1e-2)]
        self._pool[kind].extend(zip(q[::-1], certainly_hits_desk(q)[::-1]))  # pop() takes draw order

    def _draw_q(self, kind: str) -> tuple[np.ndarray, bool]:
        """The next configuration of a kind, and whether it certainly hits the desk."""
        pool = self._pool[kind]
        while not pool:
            self._refill(kind)
        return pool.pop()

    def _kinds(self, n: int) -> np.ndarray:
        u = self.rng.uniform(size=n)
        c = self.cfg
        return np.where(u < c.uniform_frac, 0, np.where(u < c.uniform_frac + c.topdown_frac, 1, 2)).astype(
            np.int8
        )

    def _bases(self) -> tuple[np.ndarray, np.ndarray]:
        c, rng, n = self.cfg, self.rng, self.cfg.n_arms
        pos = np.zeros((n, 3))
        pos[:, 1] = -np.concatenate([[0.0], np.cumsum(rng.uniform(*c.base_sep, n - 1))])
        pos[:, 1] -= pos[:, 1].mean()
        pos[:, :2] += rng.uniform(-c.base_jitter, c.base_jitter, (n, 2))
        yaw = rng.uniform(-c.base_yaw, c.base_yaw, n)
        quat = np.zeros((n, 4))
        quat[:, 2], quat[:, 3] = np.sin(yaw / 2), np.cos(yaw / 2)
        return pos, quat

    def _joint_config(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Jointly collision-free configurations of all arms: resample only the arms that collide.

        An arm whose configuration certainly hits the desk counts as colliding without a PyBullet call
        (its kind is redrawn, exactly as if PyBullet had reported it); the other arms wait for the next
        PyBullet check. Only a check with every arm's current configuration can accept.
        """
        n = self.cfg.n_arms
        kinds = self._kinds(n)
        q = np.empty((n, 7))
        desk = np.zeros(n, dtype=bool)
        for a, k in enumerate(kinds):
            q[a], desk[a] = self._draw_q(TARGET_KINDS[k])
        dirty = np.ones(n, dtype=bool)  # joints not yet sent to the CollisionWorld
        for _ in range(self.cfg.max_tries):
            if desk.any():
                hit = desk
            else:
                for a in np.flatnonzero(dirty):
                    self.world.set_q(0, a, q[a])
                dirty[:] = False
                hit = self.world.collisions()[0]
                if not hit.any():
                    return q, kinds
            redo = np.flatnonzero(hit)
            for a, k in zip(redo, self._kinds(len(redo))):
                kinds[a] = k
                q[a], desk[a] = self._draw_q(TARGET_KINDS[k])
            dirty[redo] = True
        return None

    def task(self) -> dict[str, np.ndarray]:
        """One task as a dict of per-arm arrays."""
        return {k: v[0] for k, v in self.batch(1).items()}

    def batch(self, n: int) -> dict[str, np.ndarray]:
        """n tasks as a dict of (n, n_arms, ...) arrays.

        Collision sampling is per task (PyBullet); forward kinematics, quaternions and the start-target
        distance filter run once for the whole batch, which is what makes generation fast in numpy.
        Candidates are consumed in draw order, so ``batch(m)`` is a prefix of ``batch(n)`` for m < n.
        """
        out: dict[str, list[np.ndarray]] = {k: [] for k in TASK_FIELDS}
        have = 0
        while have < n:
            cand: dict[str, list[np.ndarray]] = {
                k: [] for k in ("base_pos", "base_quat", "q_start", "q_target", "kind")
            }
            while len(cand["kind"]) < n - have:
                base_pos, base_quat = self._bases()
                self.world.set_bases(0, base_pos, base_quat)
                start = self._joint_config()
                target = self._joint_config() if start is not None else None
                if start is None or target is None:
                    continue
                for k, v in zip(cand, (base_pos, base_quat, start[0], target[0], target[1])):
                    cand[k].append(v)
            arr = {k: np.stack(v) for k, v in cand.items()}
            m, na = arr["kind"].shape
            bm = kin.base_matrix(arr["base_pos"].reshape(-1, 3), arr["base_quat"].reshape(-1, 4))
            tp, tr = kin.fk(arr["q_target"].reshape(-1, 7), bm)
            sp, _ = kin.fk(arr["q_start"].reshape(-1, 7), bm)
            far = (
                (np.linalg.norm(tp - sp, axis=1) >= self.cfg.min_start_target_dist).reshape(m, na).any(axis=1)
            )
            arr["target_pos"] = tp.reshape(m, na, 3)
            arr["target_quat"] = kin.matrix_to_quat(tr).reshape(m, na, 4)
            for k in TASK_FIELDS:
                out[k].append(arr[k][far])
            have += int(far.sum())
        return {k: np.concatenate(v)[:n] for k, v in out.items()}

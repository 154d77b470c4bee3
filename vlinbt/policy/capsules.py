"""Batched collision checks with capsules fitted to the Panda's collision meshes (training only).

The mesh checks (``vlinbt.policy.collision_checks``) cost one PyBullet query per scene; training steps
hundreds of scenes at once, so it uses this stand-in: every link's convex collision mesh
(``vlinbt/sim/assets/panda/meshes/collision``, the hulls PyBullet checks) is bounded by a capsule in
its link frame (the hand by two: palm and open fingers), fitted once at import from the mesh vertices
along their principal axis. A scene collides when a capsule dips below the desk (z = 0; link0 stands on
it), two capsules of one arm that PyBullet would check (not parent and child, not link7 and hand, see
``SELF_PAIRS``) overlap, or capsules of two arms overlap. ``radius_scale`` shrinks every radius (the
bounding capsules are fatter than the meshes: 1.0 never misses a contact the fit covers, smaller trades
missed contacts for fewer false ones); ``python -m vlinbt.bench policy-env`` measures both rates against
the mesh checks on the test split's states. Evaluation always uses the meshes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.sim.panda import STRUCTURAL_SELF_PAIRS

__all__ = [
    "CAPSULES",
    "SELF_PAIRS",
    "CapsuleChecker",
    "CapsuleLineChecker",
    "capsule_segments",
    "fit_capsule",
    "link_frames",
]

_MESHES = Path(__file__).resolve().parents[1] / "sim" / "assets" / "panda" / "meshes" / "collision"
_FINGER_Z = 0.0584  # panda_finger_joint origin in the hand frame
_FINGER_OPEN = 0.04


def _vertices(name: str) -> np.ndarray:
    rows = [
        line.split()[1:4]
        for line in (_MESHES / f"{name}.obj").read_text().splitlines()
        if line.startswith("v ")
    ]
    return np.array(rows, dtype=float)


def fit_capsule(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(a, b, radius) of a capsule bounding points v (N, 3): axis along the points' principal direction
    through their centroid, radius the largest distance from that axis, ends as close as covering allows."""
    c = v.mean(axis=0)
    _, _, vt = np.linalg.svd(v - c, full_matrices=False)
    axis = vt[0]
    t = (v - c) @ axis
    perp = (v - c) - t[:, None] * axis
    # centre the axis in the perpendicular plane (midpoint of the extremes in the two minor directions)
    off = 0.5 * (np.array([(perp @ vt[k]).max() + (perp @ vt[k]).min() for k in (1, 2)]) @ vt[1:])
    c = c + off
    perp = perp - off
    d = np.linalg.norm(perp, axis=1)
    r = float(d.max())
    h = np.sqrt(np.maximum(r * r - d * d, 0.0))
    lo, hi = float((t + h).min()), float((t - h).max())
    if lo > hi:
        lo = hi = 0.5 * (lo + hi)
    return c + lo * axis, c + hi * axis, r


def _hand_parts() -> tuple[np.ndarray, np.ndarray]:
    finger = _vertices("finger")
    left = finger + [0.0, _FINGER_OPEN, _FINGER_Z]
    right = finger * [-1.0, -1.0, 1.0] + [0.0, -_FINGER_OPEN, _FINGER_Z]  # rpy (0, 0, pi)
    return _vertices("hand"), np.concatenate([left, right])


def _split(v: np.ndarray, k: int) -> list[np.ndarray]:
    """v cut into k slabs of equal count along its principal axis (each slab gets its own capsule)."""
    if k == 1:
        return [v]
    _, _, vt = np.linalg.svd(v - v.mean(axis=0), full_matrices=False)
    t = (v - v.mean(axis=0)) @ vt[0]
    cuts = np.quantile(t, np.linspace(0, 1, k + 1))
    return [v[(t >= lo) & (t <= hi)] for lo, hi in zip(cuts[:-1], cuts[1:])]


_PIECES = {
    0: 1,
    1: 1,
    2: 1,
    3: 1,
    4: 1,
    5: 2,
    6: 2,
    7: 1,
}  # capsules per link mesh (the L-shaped wrist links: two)


def _fit_all() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Capsules (K, 2, 3) in their frames, radii (K,), frame index (K,) of 0..8 = link0..link7, hand,
    and the body index (K,) in PyBullet's link numbering (-1 link0, 0..6 link1..7, 8 hand, 9 fingers)."""
    parts = [(piece, i, i - 1) for i in range(8) for piece in _split(_vertices(f"link{i}"), _PIECES[i])]
    palm, fingers = _hand_parts()
    parts += [(palm, 8, 8), (fingers, 8, 9)]
    seg, rad = [], []
    for v, _, _ in parts:
        a, b, r = fit_capsule(v)
        seg.append([a, b])
        rad.append(r)
    return np.array(seg), np.array(rad), np.array([p[1] for p in parts]), np.array([p[2] for p in parts])


CAPSULES, _RADII, _FRAME, _BODY = _fit_all()
_PARENT = {0: -1, 1: 0, 2: 1, 3: 2, 4: 3, 5: 4, 6: 5, 8: 6, 9: 8}  # PyBullet link -> collision parent
_WRIST_PAIRS = ({4, 6}, {4, 8}, {5, 8}, {4, 9}, {4, 10}, {5, 9}, {5, 10})  # PyBullet link numbers


def _self_pairs() -> np.ndarray:
    """Capsule pairs of one arm that are checked: the pairs PyBullet checks, less link7 / hand and the
    wrist pairs (``_WRIST_PAIRS``, whose bounding capsules overlap in most configurations)."""
    out = []
    for i in range(len(_BODY)):
        for j in range(i + 1, len(_BODY)):
            bi, bj = int(_BODY[i]), int(_BODY[j])
            near = abs(int(_FRAME[i]) - int(_FRAME[j])) <= 1
            if bi == bj or _PARENT.get(bj) == bi or _PARENT.get(bi) == bj or near:
                continue
            if (bi, bj) in STRUCTURAL_SELF_PAIRS:  # link7 / hand: never a contact (vlinbt.sim.panda)
                continue
            if {bi, bj} in _WRIST_PAIRS:  # decided by the wrist table (``wrist_maybe``)
                continue
            out.append((i, j))
    return np.array(out)


SELF_PAIRS = _self_pairs()
_DESK = np.flatnonzero(_BODY >= 1)  # link0 stands on the desk, link1 cannot reach it


# Wrist contacts (link5 / link7, link5 / hand and fingers, link6 / hand and fingers): their relative pose
# depends on joints 6 and 7 alone, so the meshes were checked once on a grid of those two joints
# (``wrist_contact_table``, shipped in data/); a lookup, dilated by one cell, is their broad phase.
WRIST_TABLE_PATH = Path(__file__).resolve().parent / "data" / "wrist_contacts.npz"


def wrist_contact_table(step: float = 0.06) -> tuple[np.ndarray, np.ndarray, float]:
    """(table (n6, n7) bool, lower corner (2,), step): whether the meshes of the wrist pairs touch at
    joints 6 and 7 on a grid (PyBullet, one arm at HOME_Q otherwise)."""
    import pybullet as pb

    from vlinbt.sim.panda import ARM_JOINTS, HOME_Q, JOINT_LOWER, JOINT_UPPER, load_panda

    client = pb.connect(pb.DIRECT)
    try:
        body = load_panda(client, [0, 0, 0], [0, 0, 0, 1])
        g6 = np.arange(JOINT_LOWER[5], JOINT_UPPER[5] + step, step)
        g7 = np.arange(JOINT_LOWER[6], JOINT_UPPER[6] + step, step)
        tab = np.zeros((len(g6), len(g7)), bool)
        q = HOME_Q.copy()
        for i, a in enumerate(g6):
            for j, b in enumerate(g7):
                q[5], q[6] = min(a, JOINT_UPPER[5]), min(b, JOINT_UPPER[6])
                pb.resetJointStatesMultiDof(
                    body, list(ARM_JOINTS), [[float(v)] for v in q], physicsClientId=client
                )
                pb.performCollisionDetection(physicsClientId=client)
                for cp in pb.getContactPoints(bodyA=body, bodyB=body, physicsClientId=client):
                    if cp[8] < 0 and {cp[3], cp[4]} in _WRIST_PAIRS:
                        tab[i, j] = True
    finally:
        pb.disconnect(client)
    return tab, np.array([JOINT_LOWER[5], JOINT_LOWER[6]]), step


def _load_wrist_table() -> tuple[np.ndarray, np.ndarray, float]:
    with np.load(WRIST_TABLE_PATH) as z:
        tab, lo, step = z["table"], z["lower"], float(z["step"])
    d = tab.copy()  # dilate by one cell: a contact between grid points is flagged too
    d[1:] |= tab[:-1]
    d[:-1] |= tab[1:]
    e = d.copy()
    e[:, 1:] |= d[:, :-1]
    e[:, :-1] |= d[:, 1:]
    return e, lo, step


_WRIST, _WRIST_LO, _WRIST_STEP = _load_wrist_table() if WRIST_TABLE_PATH.is_file() else (None, None, None)


def wrist_maybe(q: np.ndarray) -> np.ndarray:
    """(...) bool: whether joints 6 and 7 of q (..., 7) are near a grid cell where the wrist touches."""
    if _WRIST is None:
        raise FileNotFoundError(
            f"{WRIST_TABLE_PATH}: the wrist contact table (python -m vlinbt.policy.capsules)"
        )
    i = np.clip(np.rint((q[..., 5] - _WRIST_LO[0]) / _WRIST_STEP).astype(int), 0, _WRIST.shape[0] - 1)
    j = np.clip(np.rint((q[..., 6] - _WRIST_LO[1]) / _WRIST_STEP).astype(int), 0, _WRIST.shape[1] - 1)
    return _WRIST[i, j]


def link_frames(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(B, 9, 4, 4) world frames of link0..link7 and the hand for joints q (B, 7) on bases (B, 4, 4)."""
    chain = kin._chain(q, base)
    hand = chain[:, 6] @ kin._T_HAND
    return np.concatenate([base[:, None], chain, hand[:, None]], axis=1)


def capsule_segments(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(3, B, K, 2) world capsule end points of every arm row, coordinate first (x, y, z arrays are
    contiguous, which is what makes the distance arithmetic fast)."""
    f = link_frames(q, base)[:, _FRAME]  # (B, K, 4, 4)
    rot = np.moveaxis(f[..., :3, :3], (-2, -1), (0, 1))  # (3, 3, B, K)
    p = np.moveaxis(CAPSULES, -1, 0)  # (3, K, 2)
    out = np.empty((3,) + f.shape[:2] + (2,))
    for i in range(3):
        out[i] = rot[i, 0][..., None] * p[0] + rot[i, 1][..., None] * p[1] + rot[i, 2][..., None] * p[2]
        out[i] += f[..., i, 3][..., None]
    return out


def _segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Distances between segments p1-q1 and p2-q2, each (3, ...) coordinate first (broadcasting over
    the rest); Ericson's closest points."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2

    def dot(u, v):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    a, e, f, c, b = dot(d1, d1), dot(d2, d2), dot(d2, r), dot(d1, r), dot(d1, d2)
    eps = 1e-12
    a_, e_ = np.maximum(a, eps), np.maximum(e, eps)
    s = np.clip((b * f - c * e) / np.maximum(a * e - b * b, eps), 0.0, 1.0)
    t = (b * s + f) / e_
    s = np.where(t < 0, np.clip(-c / a_, 0.0, 1.0), np.where(t > 1, np.clip((b - c) / a_, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    w = r + d1 * s - d2 * t
    return np.sqrt(dot(w, w))


class CapsuleChecker:
    """Per-arm collision flags and clearances of batches of scenes of ``n_arms`` arms each."""

    def __init__(self, radius_scale: float = 1.0) -> None:
        self.radius_scale = radius_scale
        self.radii = _RADII * radius_scale
        self._rr = self.radii[:, None] + self.radii[None]
        self._i, self._j = SELF_PAIRS[:, 0], SELF_PAIRS[:, 1]
        self._rij = self.radii[self._i] + self.radii[self._j]

    def check(
        self, q: np.ndarray, base: np.ndarray, present: np.ndarray | None = None, margin: float = 0.05
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (E, n, 7), base (E, n, 4, 4) -> (hit (E, n) bool, clearance (E, n) m, maybe (E, n) bool):
        clearance is the smallest gap (negative: overlap) of any of the arm's capsules to the desk,
        itself or another present arm; arm pairs whose bounding boxes are more than ``margin`` apart
        are not measured (clearance then reads at least ``margin``). ``maybe`` adds the wrist pairs
        the capsules leave out (``wrist_maybe``): with radius_scale 1 an arm that is not ``maybe``
        touches nothing (the capsules bound the hulls), the broad phase of ``VecReach``'s capsule mode.
        ``present`` (E, n) masks absent arms."""
        e, n = q.shape[:2]
        seg = capsule_segments(q.reshape(-1, 7), base.reshape(-1, 4, 4))  # (3, E*n, K, 2)
        r = self.radii
        gap = (seg[2][:, _DESK].min(axis=2) - r[_DESK]).min(axis=1)
        i, j = self._i, self._j
        d = _segment_distance(seg[:, :, i, 0], seg[:, :, i, 1], seg[:, :, j, 0], seg[:, :, j, 1]) - self._rij
        gap = np.minimum(gap, d.min(axis=1)).reshape(e, n)
        loose = wrist_maybe(q)  # the wrist pairs the capsules leave out
        if present is not None:
            gap = np.where(present, gap, np.inf)
            loose &= present
        if n > 1:
            seg = seg.reshape(3, e, n, -1, 2)
            rmax = float(r.max())
            lo = seg.min(axis=(3, 4)) - rmax  # (3, E, n) bounding boxes
            hi = seg.max(axis=(3, 4)) + rmax
            k = seg.shape[3]
            for a in range(n):
                for b in range(a + 1, n):
                    near = (lo[:, :, a] <= hi[:, :, b] + margin).all(0) & (
                        lo[:, :, b] <= hi[:, :, a] + margin
                    ).all(0)
                    if present is not None:
                        near &= present[:, a] & present[:, b]
                    g = np.full(e, margin)
                    w = np.flatnonzero(near)
                    if w.size:
                        sa = seg[:, w, a][:, :, :, None]  # (3, W, K, 1, 2)
                        sb = seg[:, w, b][:, :, None]  # (3, W, 1, K, 2)
                        dd = _segment_distance(sa[..., 0], sa[..., 1], sb[..., 0], sb[..., 1])
                        g[w] = (dd - self._rr).reshape(len(w), k * k).min(axis=1)
                    gap[:, a] = np.minimum(gap[:, a], g)
                    gap[:, b] = np.minimum(gap[:, b], g)
        return gap < 0.0, gap, (gap < 0.0) | loose


class CapsuleLineChecker:
    """``LineChecker``'s interface (straight joint lines, the other arm on its own line): every sample
    of a line through the capsule broad phase at once, and only the samples it flags through the mesh
    check (``mesh=True``, the same answer as ``LineChecker``), or none (``mesh=False``: capsules only)."""

    def __init__(self, spacing: float = 0.1, max_samples: int = 40, mesh: bool = True) -> None:
        self.spacing, self.max_samples = spacing, max_samples
        self.checker = CapsuleChecker()
        self.mesh = mesh
        self.checks = 0
        self.mesh_checks = 0

    def close(self) -> None:
        """Nothing of its own to release (the mesh world is the process's shared one)."""

    def hits(self, base, q0, g, other=None) -> bool:
        """True if the line q0 -> g of the arm at ``base`` (4, 4) collides (as ``LineChecker.hits``)."""
        d = g - q0
        span = float(np.abs(d).max())
        m = int(np.clip(np.ceil(span / self.spacing), 1, self.max_samples))
        f = np.linspace(0.0, 1.0, m + 1)[1:]
        qs = q0[None] + d[None] * f[:, None]
        self.checks += m
        if other is None:
            hit, _, maybe = self.checker.check(qs[:, None], np.broadcast_to(base, (m, 1, 4, 4)))
            qo = None
        else:
            do = other[2] - other[1]
            span_o = max(float(np.abs(do).max()), 1e-9)
            qo = other[1][None] + do[None] * np.minimum(1.0, f * span / span_o)[:, None]
            bases = np.broadcast_to(np.stack([base, other[0]]), (m, 2, 4, 4))
            hit, _, maybe = self.checker.check(np.stack([qs, qo], axis=1), bases)
        if not self.mesh:
            return bool(hit[:, 0].any())
        cand = np.flatnonzero(maybe[:, 0])
        if cand.size == 0:
            return False
        from vlinbt.policy.collision_checks import shared_line_checker

        world = shared_line_checker().world
        bases = [base] if other is None else [base, other[0]]
        pos = np.array([b[:3, 3] for b in bases] + [[0.0, 0.0, -50.0]] * (2 - len(bases)))
        quat = np.array(
            [kin.matrix_to_quat(b[:3, :3]) for b in bases] + [[0.0, 0.0, 0.0, 1.0]] * (2 - len(bases))
        )
        world.set_bases(0, pos, quat, n_active=len(bases))
        for k in cand:
            world.set_q(0, 0, qs[k])
            if qo is not None:
                world.set_q(0, 1, qo[k])
            self.mesh_checks += 1
            if world.collisions()[0, 0]:
                return True
        return False


def main() -> int:
    """Regenerate the shipped wrist contact table (``python -m vlinbt.policy.capsules``)."""
    tab, lo, step = wrist_contact_table()
    np.savez_compressed(WRIST_TABLE_PATH, table=tab, lower=lo, step=np.array(step))
    print(f"{WRIST_TABLE_PATH}: {tab.shape} cells, {tab.mean():.3f} in contact")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

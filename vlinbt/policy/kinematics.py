"""Batched Panda forward kinematics, Jacobians and inverse kinematics in numpy.

The policy room steps arms kinematically (set joints, read poses) millions of times, and the expert
re-solves IK every control tick; PyBullet's ``calculateInverseKinematics`` costs ~0.3 ms per call and
cannot be batched, so the chain is re-implemented here from the joint origins of pybullet_data's
``franka_panda/panda.urdf``. Frames match PyBullet's ``getLinkState(...)[4:6]`` (URDF link frames); the
test suite checks this against PyBullet. ``solve_ik`` runs with one BLAS thread (``vlinbt.policy.threads``).
"""

from __future__ import annotations

import math

import numpy as np

from vlinbt.geometry import matrix_to_quat, quat_to_matrix
from vlinbt.policy.threads import one_blas_thread
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, LINK_POINTS

__all__ = [
    "fk",
    "fk_links",
    "jacobian",
    "solve_ik",
    "pose_error",
    "matrix_to_quat",
    "quat_to_matrix",
    "quat_matrices_small",
    "base_matrix",
]

# (xyz, rpy) of panda_joint1..7 origins, then panda_joint8 and panda_hand_joint (fixed) and the grasp target.
_JOINT_ORIGINS = [
    ((0.0, 0.0, 0.333), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (-np.pi / 2, 0.0, 0.0)),
    ((0.0, -0.316, 0.0), (np.pi / 2, 0.0, 0.0)),
    ((0.0825, 0.0, 0.0), (np.pi / 2, 0.0, 0.0)),
    ((-0.0825, 0.384, 0.0), (-np.pi / 2, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (np.pi / 2, 0.0, 0.0)),
    ((0.088, 0.0, 0.0), (np.pi / 2, 0.0, 0.0)),
]
_FLANGE = ((0.0, 0.0, 0.107), (0.0, 0.0, 0.0))  # panda_link8 (PyBullet link 7)
_HAND = ((0.0, 0.0, 0.0), (0.0, 0.0, -np.pi / 4))  # panda_hand (link 8)
_GRASP = ((0.0, 0.0, 0.105), (0.0, 0.0, 0.0))  # panda_grasptarget (link 11)


def _origin(xyz, rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    t = np.eye(4)
    t[:3, :3] = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    t[:3, 3] = xyz
    return t


_T_JOINT = np.stack([_origin(*o) for o in _JOINT_ORIGINS])
_T_FLANGE = _origin(*_FLANGE)
_T_HAND = _T_FLANGE @ _origin(*_HAND)
_T_GRASP = _T_HAND @ _origin(*_GRASP)
if not np.array_equal(_T_HAND[:, 3], _T_FLANGE[:, 3]):  # links_of_chain relies on it
    raise AssertionError("panda_hand's origin is expected at panda_link8's")
_LINKS_IN_ORDER = tuple(LINK_POINTS) == (1, 2, 3, 4, 5, 6, 7, 8, 11)


def quat_matrices_small(quats) -> np.ndarray:
    """``quat_to_matrix`` of a few xyzw quaternions (a sequence of (4,)), (k, 3, 3): its expressions on
    Python floats (IEEE doubles, each + - * rounded as numpy rounds it), which for a control tick's
    two arms cost a fraction of numpy's per-call overhead."""
    out = []
    for quat in quats:
        x, y, z, w = (float(v) for v in quat)
        out.append(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
    return np.array(out, dtype=float).reshape(-1, 3, 3)


def base_matrix(base_pos: np.ndarray, base_quat: np.ndarray) -> np.ndarray:
    """(..., 4, 4) homogeneous transforms from base positions (..., 3) and xyzw quaternions (..., 4)."""
    base_pos = np.asarray(base_pos, dtype=float)
    t = np.zeros(base_pos.shape[:-1] + (4, 4))
    t[..., :3, :3] = quat_to_matrix(base_quat)
    t[..., :3, 3] = base_pos
    t[..., 3, 3] = 1.0
    return t


def _signed_permutation(r: np.ndarray) -> list[tuple[int, float]]:
    """For each column j of a signed permutation matrix r: (row m, sign) with r[m, j] = sign."""
    out = []
    for j in range(3):
        m = int(np.argmax(np.abs(r[:, j])))
        if abs(abs(r[m, j]) - 1.0) > 1e-9 or np.abs(r[:, j]).sum() - 1.0 > 1e-9:
            raise ValueError("joint origin rotation is not a signed permutation")
        out.append((m, float(np.sign(r[m, j]))))
    return out


_JOINT_PERM = [_signed_permutation(t[:3, :3]) for t in _T_JOINT]


def clip(x: np.ndarray, lo, hi) -> np.ndarray:
    """``np.clip(x, lo, hi)`` for lo <= hi (the same numbers: each is x, lo or hi) without its wrapper's
    per-call cost, which at a control tick's two rows is most of the call."""
    return np.minimum(np.maximum(x, lo), hi)


try:  # np.linalg.solve's own kernel, without the wrapper's checks (a few microseconds a call)
    from numpy.linalg._umath_linalg import solve as _solve_kernel
except ImportError:  # pragma: no cover - another numpy layout
    _solve_kernel = None


def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for stacks of float64 a (..., n, n) that are never singular (damped
    J J^T + lambda^2 I) and b (..., n, k): the same LAPACK kernel and numbers."""
    if _solve_kernel is None:
        return np.linalg.solve(a, b)
    return _solve_kernel(a, b, signature="dd->d")


_RV_A, _RV_B = np.array([7, 2, 3]), np.array([5, 6, 1])  # _rotvec's antisymmetric entries, flat (r21 ...)
_ENTRYWISE_FROM = 96  # rows from which the entry-by-entry chain beats stacked 4x4 products


_EYE4 = np.broadcast_to(np.eye(4), (_ENTRYWISE_FROM, 4, 4))
_RZ = np.zeros((_ENTRYWISE_FROM, 7, 4, 4))  # Rz(q) with the joint entries still to fill
_RZ[..., 2, 2] = _RZ[..., 3, 3] = 1.0


def _chain_stacked(q: np.ndarray, base: np.ndarray | None) -> np.ndarray:
    """``_chain`` by stacked 4x4 products: cheapest for a few rows (a policy step, an IK refinement)."""
    b = q.shape[0]
    c, s = np.cos(q), np.sin(q)
    rz = _RZ[:b].copy() if b <= len(_RZ) else np.broadcast_to(_RZ[0], (b, 7, 4, 4)).copy()
    rz[..., 0, 0], rz[..., 0, 1], rz[..., 1, 0], rz[..., 1, 1] = c, -s, s, c
    local = _T_JOINT[None] @ rz  # (B, 7, 4, 4)
    frames = np.empty_like(local)
    t, start = base, 0
    if t is None and _IDENTITY_EXACT:  # the identity's product is the first joint's frame itself
        frames[:, 0] = local[:, 0]
        t, start = frames[:, 0], 1
    elif t is None:  # the identity, as a read-only broadcast (the same product, without building it)
        t = _EYE4[:b] if b <= len(_EYE4) else np.broadcast_to(np.eye(4), (b, 4, 4))
    for i in range(start, 7):
        np.matmul(t, local[:, i], out=frames[:, i])  # each frame into its place (the same products)
        t = frames[:, i]
    return frames


def _identity_exact() -> bool:
    """Whether this BLAS's product of the identity with a first joint frame gives that frame's bytes
    (zeros' signs too), on a fixed sample of joints with exact zeros of both signs."""
    q = np.random.default_rng(0).uniform(-3.0, 3.0, (16, 7))
    q[::3, ::2], q[1::4, 1::3] = 0.0, -0.0
    c, s = np.cos(q), np.sin(q)
    rz = _RZ[:16].copy()
    rz[..., 0, 0], rz[..., 0, 1], rz[..., 1, 0], rz[..., 1, 1] = c, -s, s, c
    local = _T_JOINT[None] @ rz
    return (_EYE4[:16] @ local[:, 0]).tobytes() == local[:, 0].tobytes()


_IDENTITY_EXACT = _identity_exact()


def _chain(q: np.ndarray, base: np.ndarray | None, path_rows: int | None = None) -> np.ndarray:
    """Frames of panda_link1..7 (B, 7, 4, 4), in the base frame unless ``base`` (B, 4, 4) is given.

    Below ``_ENTRYWISE_FROM`` rows (``path_rows``: the path a call of that many rows takes, so that a
    batch of such calls gives each row its own call's numbers) by stacked 4x4 products
    (``_chain_stacked``); from there each step is R_i = R_{i-1} R_joint Rz(q_i), p_i = p_{i-1} + R_{i-1} t_joint, computed entry by entry
    on (B,) arrays (the joint origins' rotations are signed permutations, ``_JOINT_PERM``): several times
    cheaper than stacked 4x4 products, which numpy loops over matrix by matrix."""
    q = np.asarray(q, dtype=float)
    b = q.shape[0]
    if (b if path_rows is None else path_rows) < _ENTRYWISE_FROM:
        return _chain_stacked(q, base)
    c, s = np.cos(q).T, np.sin(q).T
    frames = np.zeros((7, 4, 4, b))
    frames[:, 3, 3] = 1.0
    # rot[i, j] and pos[i] as (B,) rows; each column update below is elementwise over all three rows
    if base is None:
        rot = np.zeros((3, 3, b))
        rot[[0, 1, 2], [0, 1, 2]] = 1.0
        pos = np.zeros((3, b))
    else:
        rot = base[:, :3, :3].transpose(1, 2, 0).copy()
        pos = base[:, :3, 3].T.copy()
    for k in range(7):
        tj = _T_JOINT[k, :3, 3]
        for j in range(3):
            if tj[j] != 0.0:
                pos = pos + rot[:, j] * tj[j]
        ck, sk = c[k], s[k]
        a0, a1, a2 = (rot[:, m] if sg > 0 else -rot[:, m] for m, sg in _JOINT_PERM[k])
        out = frames[k]
        out[:3, 0] = a0 * ck + a1 * sk
        out[:3, 1] = a1 * ck - a0 * sk
        out[:3, 2] = a2
        out[:3, 3] = pos
        rot = out[:3, :3]
    return frames.transpose(3, 0, 1, 2)


def fk(
    q: np.ndarray, base: np.ndarray | None = None, path_rows: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Grasp-frame (link 11) pose for joint rows q (B, 7): positions (B, 3) and rotation matrices (B, 3, 3)
    (``path_rows``: see ``_chain``)."""
    t = _chain(q, base, path_rows)[:, 6] @ _T_GRASP
    return t[:, :3, 3], t[:, :3, :3]


def fk_links(q: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp position (B, 3), grasp rotation (B, 3, 3) and LINK_POINTS positions (B, 9, 3)."""
    return links_of_chain(_chain(q, base))


def line_rows_small(q: np.ndarray, g: np.ndarray, dq: list[float]) -> list | None:
    """``goal_tracker.joint_line(q, g, np.array(dq))`` (K, B, 7) for a few rows as K * B row lists, from
    Python floats (the same expressions, each + - * / rounded as numpy's float64), or None where a row's
    step is not finite (numpy decides then)."""
    out = [[] for _ in dq]
    for qr, gr in zip(q.tolist(), g.tolist()):
        d = [b - a for a, b in zip(qr, gr)]
        if not math.isfinite(sum(d)):
            return None
        big = max(map(abs, d))
        big = big if big > 1e-9 else 1e-9
        for rows, step in zip(out, dq):
            f = step / big
            f = 1.0 if f >= 1.0 else f
            rows.append([a + x * f for a, x in zip(qr, d)])
    return [r for rows in out for r in rows]


def same_chain_path(*rows: int) -> bool:
    """Whether chains of these row counts all take the same path (stacked or entry by entry), so that
    one ``_chain`` over their concatenated rows gives each row the numbers its own call would."""
    return len({r < _ENTRYWISE_FROM for r in rows}) == 1


def links_of_chain(
    frames: np.ndarray, grasp: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``fk_links`` from ``_chain``'s frames (B, 7, 4, 4) (``grasp``: their grasp frames, where the
    caller has them, ``jacobian_and_links_of_chain``)."""
    last = frames[:, 6]
    flange = last @ _T_FLANGE
    if grasp is None:
        grasp = last @ _T_GRASP
    # the hand's origin is the flange's (its joint only turns it): the same column of the same product
    if _LINKS_IN_ORDER:  # links 1..7, flange, hand, grasp: copied in four blocks
        links = np.empty((frames.shape[0], 9, 3))
        links[:, :6] = frames[:, 1:7, :3, 3]
        links[:, 6] = links[:, 7] = flange[:, :3, 3]
        links[:, 8] = grasp[:, :3, 3]
    else:
        by_link = {i: frames[:, i, :3, 3] for i in range(7)}
        by_link[7], by_link[8], by_link[11] = flange[:, :3, 3], flange[:, :3, 3], grasp[:, :3, 3]
        links = np.stack([by_link[i] for i in LINK_POINTS], axis=1)
    return grasp[:, :3, 3], grasp[:, :3, :3], links


def jacobian(
    q: np.ndarray, base: np.ndarray | None = None, path_rows: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geometric Jacobian (B, 6, 7) of the grasp frame (linear rows first) plus its position and rotation
    (``path_rows``: see ``_chain``)."""
    return jacobian_of_chain(_chain(q, base, path_rows))


def jacobian_and_links_of_chain(frames: np.ndarray, b: int) -> tuple[np.ndarray, np.ndarray]:
    """(``jacobian_of_chain(frames[:b])[0]``, ``links_of_chain(frames[b:])[2]``) with one grasp product
    over all rows (each matrix's product is its own, whatever the batch)."""
    grasp = frames[:, 6] @ _T_GRASP
    return jacobian_of_chain(frames[:b], grasp[:b])[0], links_of_chain(frames[b:], grasp[b:])[2]


def jacobian_of_chain(
    frames: np.ndarray, grasp: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``jacobian`` from ``_chain``'s frames (B, 7, 4, 4) (``grasp``: their grasp frames, where the
    caller has them)."""
    if grasp is None:
        grasp = frames[:, 6] @ _T_GRASP
    p = grasp[:, :3, 3]
    # joint axes z (each joint turns about its link frame's z) and origins o, coordinate first (3, B, 7)
    z = frames[:, :, :3, 2].transpose(2, 0, 1)
    r = p.T[:, :, None] - frames[:, :, :3, 3].transpose(2, 0, 1)
    jac = np.empty((frames.shape[0], 6, 7))
    # z x (p - o), entry by entry as np.cross computes it (the same numbers at a fraction of its cost)
    jac[:, 0] = z[1] * r[2] - z[2] * r[1]
    jac[:, 1] = z[2] * r[0] - z[0] * r[2]
    jac[:, 2] = z[0] * r[1] - z[1] * r[0]
    jac[:, 3:] = z.transpose(1, 0, 2)
    return jac, p, grasp[:, :3, :3]


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Axis-angle vectors (B, 3) of rotation matrices (B, 3, 3)."""
    r9 = r.reshape(-1, 9)  # flat entries: cheaper to index
    cos = clip((r9[:, 0] + r9[:, 4] + r9[:, 8] - 1) / 2, -1.0, 1.0)  # the trace, summed in order
    ang = np.arccos(cos)
    v = r9[:, _RV_A] - r9[:, _RV_B]  # (r21 - r12, r02 - r20, r10 - r01)
    sin = np.sin(ang)
    small = sin < 1e-6
    scale = np.where(small, 0.5, ang / (2 * np.where(small, 1.0, sin)))
    out = v * scale[:, None]
    # Near pi the antisymmetric part vanishes; recover the axis from the symmetric part.
    near_pi = small & (cos < 0)
    if near_pi.any():
        rr = r[near_pi]
        axis = np.sqrt(np.clip((np.diagonal(rr, axis1=1, axis2=2) + 1) / 2, 0, 1))
        sign = np.sign(
            np.stack([rr[:, 2, 1] - rr[:, 1, 2], rr[:, 0, 2] - rr[:, 2, 0], rr[:, 1, 0] - rr[:, 0, 1]], 1)
        )
        sign[sign == 0] = 1
        # Signs from off-diagonals relative to the largest component.
        k = np.argmax(axis, axis=1)
        m = rr + rr.transpose(0, 2, 1)
        for i in range(len(rr)):
            a = axis[i].copy()
            for j in range(3):
                if j != k[i]:
                    a[j] = np.copysign(a[j], m[i, k[i], j])
            axis[i] = a
        out[near_pi] = axis * np.pi
    return out


def pose_error(
    p: np.ndarray, r: np.ndarray, p_t: np.ndarray, r_t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Position error (B, 3) and rotation-vector error (B, 3), both target minus current, in the same frame."""
    return p_t - p, _rotvec(r_t @ r.transpose(0, 2, 1))


@one_blas_thread
def solve_ik(
    p_t: np.ndarray,
    r_t: np.ndarray,
    q0: np.ndarray,
    *,
    iters: int = 40,
    damping: float = 0.02,
    rest: np.ndarray | None = None,
    null_gain: float = 0.05,
    step: float = 0.4,
    path_rows: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped-least-squares IK in the base frame, seeded at q0 (B, 7), staying near ``rest`` (default q0).

    Returns (q, position error norm, rotation error angle), each per row. Joint limits are enforced by
    clamping each iterate; the null-space pull toward ``rest`` keeps the solution on the branch nearest it.
    Each row's numbers are those of its own call with ``path_rows`` rows (default: B; see ``_chain``).
    """
    q = np.array(q0, dtype=float)
    rest = q.copy() if rest is None else np.asarray(rest, dtype=float)
    eye6 = np.eye(6) * damping**2
    eye7 = np.eye(7)
    for _ in range(iters):
        jac, p, r = jacobian(q, None, path_rows)
        ep, er = pose_error(p, r, p_t, r_t)
        e = np.concatenate([ep, er], axis=1)
        jjt = jac @ jac.transpose(0, 2, 1) + eye6
        x = solve_spd(jjt, e[..., None])[..., 0]
        dq = (jac.transpose(0, 2, 1) @ x[..., None])[..., 0]
        if null_gain > 0:
            # Null-space projector of the damped pseudo-inverse keeps the secondary pull off the pose.
            jpinv = jac.transpose(0, 2, 1) @ np.linalg.inv(jjt)
            dq += ((eye7 - jpinv @ jac) @ (null_gain * (rest - q))[..., None])[..., 0]
        n = np.abs(dq).max(axis=1, keepdims=True)
        dq *= np.minimum(1.0, step / np.maximum(n, 1e-12))
        q = clip(q + dq, JOINT_LOWER, JOINT_UPPER)
    p, r = fk(q, None, path_rows)
    ep, er = pose_error(p, r, p_t, r_t)
    return q, np.linalg.norm(ep, axis=1), np.linalg.norm(er, axis=1)

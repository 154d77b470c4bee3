"""A frozen copy of the policy's observation builder, kinematics and numpy actor as they were before
the per-step speed-up (commit 1041eca): the reference ``test_policy_equivalence.py`` compares the shipped
code against. Do not edit: a change here would move the reference with the code it checks.

Contents: vlinbt/policy/kinematics.py (all but the imports; ``solve_ik`` without its thread limit),
vlinbt/policy/features.py from ``_clearances`` on (``ref_arm_frames`` returns the float64 frame the
shipped code casts to float32) and ``NumpyActor.mean_action`` (as ``ref_mean_action(actor, obs)``).
"""

# ruff: noqa

from __future__ import annotations

import numpy as np

from vlinbt.geometry import matrix_to_quat, quat_to_matrix
from vlinbt.policy.goal_tracker import HAND_POINTS, UPPER_POINTS, joint_line
from vlinbt.policy.model import goal_prior
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, LINK_POINTS, MAX_DELTA_Q
from vlinbt.policy.features import FRAME_DIM, OBS

_LOOKAHEAD = (3, 10)
_LOOK_DQ = np.array([k * MAX_DELTA_Q for k in _LOOKAHEAD] + [np.inf])
_GOAL_FAR = 0.5
_FAR = 1e3
_DLS_DAMPING = 0.05
_MID = (JOINT_UPPER + JOINT_LOWER) / 2
_HALF = (JOINT_UPPER - JOINT_LOWER) / 2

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


_ENTRYWISE_FROM = 96  # rows from which the entry-by-entry chain beats stacked 4x4 products


def _chain_stacked(q: np.ndarray, base: np.ndarray | None) -> np.ndarray:
    """``_chain`` by stacked 4x4 products: cheapest for a few rows (a policy step, an IK refinement)."""
    b = q.shape[0]
    c, s = np.cos(q), np.sin(q)
    rz = np.zeros((b, 7, 4, 4))
    rz[..., 0, 0], rz[..., 0, 1], rz[..., 1, 0], rz[..., 1, 1] = c, -s, s, c
    rz[..., 2, 2] = rz[..., 3, 3] = 1.0
    local = _T_JOINT[None] @ rz  # (B, 7, 4, 4)
    frames = np.empty_like(local)
    t = np.broadcast_to(np.eye(4), (b, 4, 4)) if base is None else base
    for i in range(7):
        t = t @ local[:, i]
        frames[:, i] = t
    return frames


def _chain(q: np.ndarray, base: np.ndarray | None) -> np.ndarray:
    """Frames of panda_link1..7 (B, 7, 4, 4), in the base frame unless ``base`` (B, 4, 4) is given.

    Below ``_ENTRYWISE_FROM`` rows by stacked 4x4 products (``_chain_stacked``); from there each step is R_i = R_{i-1} R_joint Rz(q_i), p_i = p_{i-1} + R_{i-1} t_joint, computed entry by entry
    on (B,) arrays (the joint origins' rotations are signed permutations, ``_JOINT_PERM``): several times
    cheaper than stacked 4x4 products, which numpy loops over matrix by matrix."""
    q = np.asarray(q, dtype=float)
    b = q.shape[0]
    if b < _ENTRYWISE_FROM:
        return _chain_stacked(q, base)
    c, s = np.cos(q).T, np.sin(q).T
    frames = np.zeros((7, 4, 4, b))
    frames[:, 3, 3] = 1.0
    if base is None:
        rot = [[np.full(b, float(i == j)) for j in range(3)] for i in range(3)]
        pos = [np.zeros(b) for _ in range(3)]
    else:
        rot = [[np.ascontiguousarray(base[:, i, j]) for j in range(3)] for i in range(3)]
        pos = [np.ascontiguousarray(base[:, i, 3]) for i in range(3)]
    for k in range(7):
        tj = _T_JOINT[k, :3, 3]
        for j in range(3):
            if tj[j] != 0.0:
                for i in range(3):
                    pos[i] = pos[i] + rot[i][j] * tj[j]
        perm = _JOINT_PERM[k]
        ck, sk = c[k], s[k]
        for i in range(3):
            a0, a1, a2 = (rot[i][m] if sg > 0 else -rot[i][m] for m, sg in perm)
            rot[i] = [a0 * ck + a1 * sk, a1 * ck - a0 * sk, a2]
            frames[k, i, 0], frames[k, i, 1], frames[k, i, 2], frames[k, i, 3] = (
                rot[i][0],
                rot[i][1],
                rot[i][2],
                pos[i],
            )
    return frames.transpose(3, 0, 1, 2)


def fk(q: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Grasp-frame (link 11) pose for joint rows q (B, 7): positions (B, 3) and rotation matrices (B, 3, 3)."""
    t = _chain(q, base)[:, 6] @ _T_GRASP
    return t[:, :3, 3], t[:, :3, :3]


def fk_links(q: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp position (B, 3), grasp rotation (B, 3, 3) and LINK_POINTS positions (B, 9, 3)."""
    frames = _chain(q, base)
    last = frames[:, 6]
    flange = last @ _T_FLANGE
    hand = last @ _T_HAND
    grasp = last @ _T_GRASP
    by_link = {i: frames[:, i, :3, 3] for i in range(7)}
    by_link[7], by_link[8], by_link[11] = flange[:, :3, 3], hand[:, :3, 3], grasp[:, :3, 3]
    links = np.stack([by_link[i] for i in LINK_POINTS], axis=1)
    return grasp[:, :3, 3], grasp[:, :3, :3], links


def jacobian(q: np.ndarray, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geometric Jacobian (B, 6, 7) of the grasp frame (linear rows first) plus its position and rotation."""
    frames = _chain(q, base)
    grasp = frames[:, 6] @ _T_GRASP
    p = grasp[:, :3, 3]
    z = frames[:, :, :3, 2]  # joint axes (B, 7, 3): each joint turns about its link frame's z
    o = frames[:, :, :3, 3]
    jac = np.empty((q.shape[0], 6, 7))
    jac[:, :3] = np.cross(z, p[:, None] - o).transpose(0, 2, 1)
    jac[:, 3:] = z.transpose(0, 2, 1)
    return jac, p, grasp[:, :3, :3]


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Axis-angle vectors (B, 3) of rotation matrices (B, 3, 3)."""
    cos = np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    ang = np.arccos(cos)
    v = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1)
    sin = np.sin(ang)
    small = sin < 1e-6
    scale = np.where(small, 0.5, ang / (2 * np.where(small, 1.0, sin)))
    out = v * scale[:, None]
    # Near pi the antisymmetric part vanishes; recover the axis from the symmetric part.
    near_pi = small & (cos < 0)
    if np.any(near_pi):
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
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped-least-squares IK in the base frame, seeded at q0 (B, 7), staying near ``rest`` (default q0).

    Returns (q, position error norm, rotation error angle), each per row. Joint limits are enforced by
    clamping each iterate; the null-space pull toward ``rest`` keeps the solution on the branch nearest it.
    """
    q = np.array(q0, dtype=float)
    rest = q.copy() if rest is None else np.asarray(rest, dtype=float)
    eye6 = np.eye(6) * damping**2
    eye7 = np.eye(7)
    for _ in range(iters):
        jac, p, r = jacobian(q)
        ep, er = pose_error(p, r, p_t, r_t)
        e = np.concatenate([ep, er], axis=1)
        jjt = jac @ jac.transpose(0, 2, 1) + eye6
        x = np.linalg.solve(jjt, e[..., None])[..., 0]
        dq = (jac.transpose(0, 2, 1) @ x[..., None])[..., 0]
        if null_gain > 0:
            # Null-space projector of the damped pseudo-inverse keeps the secondary pull off the pose.
            jpinv = jac.transpose(0, 2, 1) @ np.linalg.inv(jjt)
            dq += ((eye7 - jpinv @ jac) @ (null_gain * (rest - q))[..., None])[..., 0]
        n = np.abs(dq).max(axis=1, keepdims=True)
        dq *= np.minimum(1.0, step / np.maximum(n, 1e-12))
        q = np.clip(q + dq, JOINT_LOWER, JOINT_UPPER)
    p, r = fk(q)
    ep, er = pose_error(p, r, p_t, r_t)
    return q, np.linalg.norm(ep, axis=1), np.linalg.norm(er, axis=1)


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
    sd = links_b[:, UPPER_POINTS][:, None] - links_b[:, HAND_POINTS][:, :, None]
    selfd = np.sqrt(np.einsum("bijk,bijk->bij", sd, sd).reshape(b, -1).min(axis=1))
    return np.stack([low, np.minimum(near, 1.0), selfd], axis=1)


def _ahead_q(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(m, B, 7): the lookahead configurations on the straight joint line from q to g (last: g)."""
    return joint_line(q, g, _LOOK_DQ)


def ref_links_ahead(q: np.ndarray, goal_q: np.ndarray, base_mat: np.ndarray | None = None) -> np.ndarray:
    """(B, m, 9, 3) link points at the lookahead configurations toward goal_q (world frame with
    ``base_mat`` (B, 4, 4), else base frame): what ``arm_frames`` takes as ``other_ahead``."""
    m, b = len(_LOOK_DQ), q.shape[0]
    qs = _ahead_q(q, goal_q).reshape(-1, 7)
    _, _, links = fk_links(qs, None if base_mat is None else np.tile(base_mat, (m, 1, 1)))
    return links.reshape(m, b, 9, 3).transpose(1, 0, 2, 3)


def ref_ahead_in_both_frames(
    q: np.ndarray, goal_q: np.ndarray, base_rot: np.ndarray, base_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``links_ahead`` in the base frame and in the world frame (both (B, m, 9, 3)), from one FK.

    An arm's own lookahead (``arm_frames``' ``own_ahead``) is in its base frame; the other arm reads it
    in the world frame (``other_ahead``). One FK and a rigid transform give both.
    """
    own = ref_links_ahead(q, goal_q)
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
        own_ahead = ref_links_ahead(q, g)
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


def ref_to_base(r_b: np.ndarray, p_b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Points x (B, ..., 3) in world -> base frames (rotations r_b (B, 3, 3), origins p_b (B, 3))."""
    shape = x.shape
    xb = x.reshape(shape[0], -1, 3) - p_b[:, None]
    return (xb @ r_b).reshape(shape)  # row vectors: x @ R == (R^T x^T)^T


def ref_arm_frames(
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
    (the goal blocks are zeros: for actors trained on a frame without them, which do not read them), other_ahead
    (B, m, 9, 3) the other arm's ``links_ahead`` in the world frame, or None (arm alone; NaN rows also
    count as absent), own_ahead (B, m, 9, 3) this arm's ``links_ahead`` toward the goal in its base
    frame, or None (computed here; ``ahead_in_both_frames`` gives it with the world-frame copy the other
    arm reads, from one FK).
    """
    b = q.shape[0]
    rt = base_rot.transpose(0, 2, 1)
    world_z = rt[:, :, 2]  # the desk normal in the base frame
    height = base_pos[:, 2:3]  # base height above the desk plane z = 0
    ee_b = ref_to_base(base_rot, base_pos, ee_pos)
    ee_rb = rt @ ee_rot
    t_b = ref_to_base(base_rot, base_pos, t_pos)
    t_rb = rt @ t_rot
    links_b = ref_to_base(base_rot, base_pos, links)
    ep, er = pose_error(ee_b, ee_rb, t_b, t_rb)
    err = np.concatenate([ep, er], axis=1)
    jac, _, _ = jacobian(q)  # base frame, from the joints alone
    jjt = jac @ jac.transpose(0, 2, 1) + np.eye(6) * _DLS_DAMPING**2
    dls = (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, err[..., None]))[..., 0]
    dls_dir = dls / np.maximum(np.abs(dls).max(axis=1, keepdims=True), 1e-6)
    if other_links is None:
        other = np.zeros((b, 27))
        flag = np.zeros((b, 1))
    else:
        absent = np.isnan(other_links).any(axis=(1, 2))
        other = ref_to_base(base_rot, base_pos, np.nan_to_num(other_links) if absent.any() else other_links)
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
        ahead_b = ref_to_base(base_rot, base_pos, np.nan_to_num(other_ahead) if nan.any() else other_ahead)
        ahead_b[gone] = _FAR
    low = links[:, 1:, 2].min(axis=1, keepdims=True)  # lowest link above the desk (world z)
    sd = links_b[:, UPPER_POINTS][:, None] - links_b[:, HAND_POINTS][:, :, None]  # (B, 3, 3, 3)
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
            np.zeros((b, FRAME_DIM - OBS.goal_step.start))
            if goal is None
            else _goal_block(q, goal, world_z, height, ob_or_none, ahead_b, own_ahead),
        ],
        axis=1,
    )
    return out  # float64: the shipped code casts this to float32


def ref_mean_action(actor, obs: np.ndarray) -> np.ndarray:
    """``NumpyActor(actor).mean_action(obs)`` as it was (weights read from the torch ``actor``)."""
    sd = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in actor.state_dict().items()}
    w_ih, w_hh = sd["enc.lstm.weight_ih_l0"].T.copy(), sd["enc.lstm.weight_hh_l0"].T.copy()
    bias = sd["enc.lstm.bias_ih_l0"] + sd["enc.lstm.bias_hh_l0"]
    layers = [(sd[f"body.{i}.weight"].T.copy(), sd[f"body.{i}.bias"]) for i in (0, 2, 4)]
    hd, act_dim, frame_dim, residual = (
        w_hh.shape[0],
        actor.cfg.act_dim,
        actor.cfg.frame_dim,
        actor.cfg.residual,
    )
    b, t, _ = obs.shape
    h = c = None
    xs = obs[..., :frame_dim] @ w_ih + bias
    for k in range(t):
        g = xs[:, k] if h is None else xs[:, k] + h @ w_hh
        i, f, gg, o = g[:, :hd], g[:, hd : 2 * hd], g[:, 2 * hd : 3 * hd], g[:, 3 * hd :]
        c = (
            _ref_sigmoid(i) * np.tanh(gg)
            if c is None
            else _ref_sigmoid(f) * c + _ref_sigmoid(i) * np.tanh(gg)
        )
        h = _ref_sigmoid(o) * np.tanh(c)
    x = h
    for j, (w, bb) in enumerate(layers):
        x = x @ w + bb
        if j < 2:
            np.maximum(x, 0, out=x)
    mu = x[:, :act_dim]
    return np.tanh(mu + goal_prior(obs) if residual else mu)


def _ref_sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (np.tanh(0.5 * x) + 1.0)

"""``arm_frames_small``: ``vlinbt.policy.features.arm_frames`` for a control tick's few rows, the same numbers.

A control tick builds two frames, and at two rows numpy's per-call cost is most of every call. This
path makes the frame's small blocks (pose, errors, the damped-least-squares step, proximity, the goal
step and the clearance lookahead) from Python floats: IEEE doubles whose + - * / round as numpy's
float64 arithmetic does, with the same expressions in the same order, and ``math.acos``/``math.sin``,
used only where they give numpy's numbers (checked once, ``PYTHON_MATH_MATCHES``). Every product that
numpy hands to BLAS (frame changes, the solve) stays the numpy call it was, as do the pair distances.
It covers the deployed case (the other arm present on its line, the IK goal, this arm's lookahead and
Jacobian given) and answers None where the general path must decide (a NaN among the points, such as
an absent arm's, a damped-least-squares or goal step that is not finite, a rotation error near pi), so
the caller runs ``arm_frames`` there.
"""

from __future__ import annotations

import math

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.features import (
    _DLS_EYE,
    _GOAL_FAR,
    _HALF,
    _MID,
    _N_LOOK,
    FRAME_DIM,
    OBS,
)
from vlinbt.policy.goal_tracker import EINSUM_ORDER, HAND_POINTS, UPPER_POINTS, pair_dist2
from vlinbt.sim.panda import MAX_DELTA_Q

__all__ = ["arm_frames_small", "SMALL_ROWS", "PYTHON_MATH_MATCHES"]

SMALL_ROWS = 4
"""Rows up to which the Python-float path is the cheaper one (a tick's arms; a collector's 128 are not)."""

_MID_L, _HALF_L = _MID.tolist(), _HALF.tolist()
# The column layout this path writes, block by block (checked against OBS below).
_HEAD, _LINKS, _TO_TARGET, _OTHER, _FLAG, _DLS, _GOAL = 0, 41, 68, 95, 122, 123, 146
_LAYOUT_OK = (
    OBS.error_fine.stop == _LINKS
    and OBS.links.start == _LINKS
    and OBS.links_to_target.start == _TO_TARGET
    and OBS.other_links.start == _OTHER
    and OBS.other_links.stop == _DLS
    and OBS.dls.start == _DLS
    and OBS.proximity.start == OBS.dls.stop
    and OBS.goal_step.start == OBS.proximity.stop == _GOAL
    and OBS.both_ahead.stop == FRAME_DIM
    and OBS.clearance_ahead.stop - OBS.clearance_ahead.start == 3 * _N_LOOK
    and HAND_POINTS == [6, 7, 8]
    and UPPER_POINTS == [0, 1, 2]
)


def _python_math_matches() -> bool:
    """Whether ``math.acos`` and ``math.sin`` give numpy's float64 numbers (both libm here; a numpy
    with its own SIMD versions would not), on a fixed sample that includes the ends of the ranges."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-1, 1, 2000), 1 - rng.uniform(0, 1e-6, 200), [-1.0, 0.0, 1.0]])
    a = np.arccos(x)
    return np.array_equal(a, [math.acos(v) for v in x.tolist()]) and np.array_equal(
        np.sin(a), [math.sin(v) for v in a.tolist()]
    )


PYTHON_MATH_MATCHES = _python_math_matches()


def _rotvec_rows(r9: list) -> list | None:
    """``kinematics._rotvec`` of rotation matrices given as flat rows (B lists of 9), or None when one
    is near pi (the symmetric-part recovery, left to numpy)."""
    out = []
    for r in r9:
        c = (r[0] + r[4] + r[8] - 1) / 2
        c = -1.0 if c < -1.0 else (1.0 if c > 1.0 else c)
        ang = math.acos(c)
        s = math.sin(ang)
        if s < 1e-6:
            if c < 0:
                return None
            scale = 0.5
        else:
            scale = ang / (2 * s)
        out.append([(r[7] - r[5]) * scale, (r[2] - r[6]) * scale, (r[3] - r[1]) * scale])
    return out


def arm_frames_small(
    base_pos: np.ndarray,
    base_rot: np.ndarray,
    q: np.ndarray,
    ee_pos: np.ndarray,
    ee_rot: np.ndarray,
    links: np.ndarray,
    t_b: np.ndarray,
    t_rb: np.ndarray,
    other_links: np.ndarray,
    goal: tuple[np.ndarray, np.ndarray],
    other_ahead: np.ndarray,
    own_ahead: np.ndarray,
    jac: np.ndarray,
) -> np.ndarray | None:
    """``arm_frames(base_pos, base_rot, q, ee_pos, ee_rot, links, t_pos, t_rot, other_links, goal,
    other_ahead, own_ahead, jac)`` to the bit, from the target already in the base frame (``t_b`` (B, 3)
    = ``to_base(base_rot, base_pos, t_pos)``, ``t_rb`` = ``base_rot^T @ t_rot``), or None where this path
    does not decide (more than ``SMALL_ROWS`` rows, a NaN among the points, a step that is not finite, a
    rotation error near pi)."""
    b = q.shape[0]
    if b > SMALL_ROWS or not (PYTHON_MATH_MATCHES and _LAYOUT_OK):
        return None
    m = _N_LOOK
    # every world point in the base frame in one product, as arm_frames takes them: links (0..8), the
    # other arm's (9..17), its lookahead (18..); a NaN anywhere (an absent arm) leaves it to arm_frames
    allw = np.concatenate([links, other_links, other_ahead.reshape(b, -1, 3)], axis=1)
    total = allw.sum()
    if total != total:
        return None
    allb = (allw - base_pos[:, None]) @ base_rot
    links_b, ob = allb[:, :9], allb[:, 9:18]
    ee_b = ((ee_pos.reshape(b, -1, 3) - base_pos[:, None]) @ base_rot).reshape(ee_pos.shape)
    ee_rb = base_rot.transpose(0, 2, 1) @ ee_rot
    rv = _rotvec_rows((t_rb @ ee_rb.transpose(0, 2, 1)).reshape(b, 9).tolist())
    if rv is None:
        return None
    qs, eb, tb = q.tolist(), ee_b.tolist(), t_b.tolist()
    er9, tr9 = ee_rb.reshape(b, 9).tolist(), t_rb.reshape(b, 9).tolist()
    wz, hs = base_rot[:, 2].tolist(), base_pos[:, 2].tolist()  # the desk normal in the base frame, height
    head, errs = [], []
    # kin.clip(y, -1, 1) of a float: -1.0 if y < -1.0 else (1.0 if y > 1.0 else y) (NaN stays NaN, as
    # numpy's maximum and minimum keep it), written out where a call would cost more than the comparison
    for j in range(b):
        e, t, r, tr = eb[j], tb[j], er9[j], tr9[j]
        err = [t[0] - e[0], t[1] - e[1], t[2] - e[2]] + rv[j]
        errs.append(err)
        head.append(
            wz[j]
            + [hs[j]]
            + [(x - lo) / hf for x, lo, hf in zip(qs[j], _MID_L, _HALF_L)]
            + e
            + [r[0], r[3], r[6], r[1], r[4], r[7]]
            + t
            + [tr[0], tr[3], tr[6], tr[1], tr[4], tr[7]]
            + [x * 10.0 for x in err]
            + [-1.0 if (y := x * 100.0) < -1.0 else (1.0 if y > 1.0 else y) for x in err]
        )
    jt = jac.transpose(0, 2, 1)
    dls = (jt @ kin.solve_spd(jac @ jt + _DLS_EYE, np.array(errs)[..., None]))[..., 0].tolist()
    # proximity: the closest own-to-other pair, the lowest link, the closest hand-to-upper-arm pair
    dist = pair_dist2(ob, links_b).reshape(b, -1)  # (B, 9 own x 9 other)
    np.sqrt(dist, out=dist)
    k = np.argmin(dist, axis=1).tolist()
    lowest = links[:, 1:, 2].min(axis=1).tolist()
    sd = (links_b[:, None, 0:3] - links_b[:, 6:9, None]).reshape(b, 9, 3)  # pair h * 3 + u: upper - hand
    sdist = np.sqrt(np.add.reduce(sd * sd, axis=-1))
    ks = np.argmin(sdist, axis=1).tolist()
    # along the straight joint line: lowest link, nearest other arm (now, and on its line), hand to upper
    lm = own_ahead.transpose(1, 0, 2, 3)  # (m, B, 9, 3), lookahead-major as links_ahead made it
    low = (np.einsum("mbkj,bj->mbk", lm[:, :, 1:], base_rot[:, 2]).min(axis=2) + base_pos[:, 2]).tolist()
    others = np.empty((b, m, 18, 3))
    others[:, :, :9] = ob[:, None]
    others[:, :, 9:] = allb[:, 18:].reshape(other_ahead.shape)
    near = np.sqrt(pair_dist2(others, own_ahead, EINSUM_ORDER).reshape(b, m, 9, 2, 9).min(axis=(2, 4)))
    near = near.tolist()  # (B, m, now / on its line)
    lsd = (lm.reshape(m * b, 9, 3)[:, None, 0:3] - lm.reshape(m * b, 9, 3)[:, 6:9, None]).reshape(m * b, 9, 3)
    selfd = np.sqrt(np.einsum("bik,bik->bi", lsd, lsd).min(axis=1)).reshape(m, b).tolist()
    g, ok = goal
    gs, oks = g.tolist(), ok.tolist()
    mid, tail = [], []
    for j in range(b):
        d = dls[j]
        if not math.isfinite(sum(d)):
            return None
        big = max(map(abs, d))
        big = big if big > 1e-6 else 1e-6
        kj, ksj = k[j], ks[j]
        ko, kt = divmod(kj, 9)
        nd = dist.item(j, kj)
        mid.append(
            [x / big for x in d]
            + [-1.0 if (y := x * 10.0) < -1.0 else (1.0 if y > 1.0 else y) for x in d]
            + [1.0 if nd > 1.0 else nd]
            + [allb.item(j, 9 + kt, c) - allb.item(j, ko, c) for c in range(3)]
            + [lowest[j], sdist.item(j, ksj)]
            + [sd.item(j, ksj, c) for c in range(3)]
        )
        dg = [x - y for x, y in zip(gs[j], qs[j])]
        if not math.isfinite(sum(dg)):
            return None
        big = max(map(abs, dg))
        big = big if big > MAX_DELTA_Q else MAX_DELTA_Q
        row = [x / big for x in dg]
        row += [-1.0 if (y := x / _GOAL_FAR) < -1.0 else (1.0 if y > 1.0 else y) for x in dg]
        row.append(float(oks[j]))
        for i in range(m):
            nn = near[j][i][0]
            row += [low[i][j], 1.0 if nn > 1.0 else nn, selfd[i][j]]
        for i in range(m):
            nb = near[j][i][1]
            row.append(1.0 if nb > 1.0 else nb)
        tail.append(row)
    out = np.empty((b, FRAME_DIM), np.float32)
    out[:, _HEAD:_LINKS] = head
    out[:, _LINKS:_TO_TARGET] = links_b.reshape(b, 27)
    out[:, _TO_TARGET:_OTHER] = (links_b - t_b[:, None]).reshape(b, 27)
    out[:, _OTHER:_FLAG] = ob.reshape(b, 27)
    out[:, _FLAG] = 1.0
    out[:, _DLS:_GOAL] = mid
    out[:, _GOAL:] = tail
    return out

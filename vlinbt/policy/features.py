"""Per-arm observation features, each in that arm's base frame; shared by the env and ``ReachPolicy``.

One frame of one arm is a flat float vector of ``FRAME_DIM`` columns, in blocks that ``OBS`` (an
``ObsLayout``) names, in this order; code reads a block as ``frame[..., OBS.goal_step]``:

===================  ====  ==========================================================================
``OBS`` field        dims  what, and why
===================  ====  ==========================================================================
``base``              4    desk normal and base height: the base pose relative to the desk plane
``q``                 7    joint configuration scaled to [-1, 1] (limits matter)
``grasp``             9    grasp position and rotation 6D (first two matrix columns: continuous)
``target``            9    target position and rotation 6D
``error``             6    target minus current (position, rotation vector) x10, coarse scale
``error_fine``        6    the same x100, clipped to 1: the last centimetres, where precision is decided
``links``            27    LINK_POINTS positions (arm shape)
``links_to_target``  27    link positions relative to the target
``other_links``      28    the other arm's LINK_POINTS in this base frame, and a flag (0 when alone)
``dls``              14    damped-least-squares joint step J^+ e: direction (max |.| = 1) and
                           clip(10 x step, +-1); the local "which way" that IK would take
``proximity``         9    closest own-to-other link pair (distance, vector), lowest link height above
                           the desk, closest hand-to-upper-arm pair (distance, vector): the three ways
                           an arm collides, made explicit
``goal_step``         7    the straight joint step toward the IK goal that ``GoalTracker``
                           (``vlinbt.policy.goal_tracker``) keeps per arm (largest joint = 1)
``goal_far``          7    clip((goal - q) / 0.5, +-1)
``goal_ok``           1    1 when the goal's IK solve converged
``clearance_ahead``   9    along that straight joint line, 3 and 10 steps ahead and at the goal (numpy
                           FK): lowest link height above the desk, nearest distance to the other arm's
                           links (as they are now), nearest hand-to-upper-arm distance: where the
                           straight line would collide, before it does
``both_ahead``        3    at the same three points, the nearest distance between this arm's links and
                           the other arm's links on *its* straight line to *its* goal (``links_ahead``;
                           capped at 1 m, 1 when alone): the two moving together
===================  ====  ==========================================================================

The policy sees two frames (current and previous), so ``OBS_SHAPE = (2, FRAME_DIM)`` per arm.

Blocks are only ever appended, so an actor trained on a shorter frame reads the first ``frame_dim``
columns of the current layout and computes what it did; ``OBS.widths`` are the frame widths a checkpoint
may have (without the goal blocks, without ``both_ahead``, all), and ``OBS.holds(block, frame_dim)``
says whether a frame that wide has a block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.goal_tracker import EINSUM_ORDER, HAND_POINTS, UPPER_POINTS, joint_line, pair_dist2
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = [
    "ObsLayout",
    "OBS",
    "FRAME_DIM",
    "HISTORY",
    "OBS_SHAPE",
    "links_ahead",
    "ahead_in_both_frames",
    "own_kinematics",
    "arm_frames",
    "to_base",
]


@dataclass(frozen=True)
class ObsLayout:
    """The column range of every block of an observation frame (see the module's table)."""

    base: slice
    q: slice
    grasp: slice
    target: slice
    error: slice
    error_fine: slice
    links: slice
    links_to_target: slice
    other_links: slice
    dls: slice
    proximity: slice
    goal_step: slice
    goal_far: slice
    goal_ok: slice
    clearance_ahead: slice
    both_ahead: slice

    @classmethod
    def of(cls, widths: dict[str, int]) -> ObsLayout:
        """Consecutive blocks of the given widths, in order."""
        start, out = 0, {}
        for name, w in widths.items():
            out[name] = slice(start, start + w)
            start += w
        return cls(**out)

    @property
    def width(self) -> int:
        """Columns of a whole frame."""
        return self.both_ahead.stop

    @property
    def widths(self) -> tuple[int, ...]:
        """Frame widths a checkpoint may have been trained on (each a prefix of this layout): without
        the IK goal blocks, without ``both_ahead``, the whole frame."""
        return (self.goal_step.start, self.both_ahead.start, self.width)

    @staticmethod
    def holds(block: slice, frame_dim: int) -> bool:
        """Whether a frame of ``frame_dim`` columns (a prefix of the layout) contains ``block``."""
        return block.stop <= frame_dim


OBS = ObsLayout.of(
    {
        "base": 4,
        "q": 7,
        "grasp": 9,
        "target": 9,
        "error": 6,
        "error_fine": 6,
        "links": 27,
        "links_to_target": 27,
        "other_links": 28,
        "dls": 14,
        "proximity": 9,
        "goal_step": 7,
        "goal_far": 7,
        "goal_ok": 1,
        "clearance_ahead": 9,
        "both_ahead": 3,
    }
)
HISTORY = 2
FRAME_DIM = OBS.width
OBS_SHAPE = (HISTORY, FRAME_DIM)
_LOOKAHEAD = (3, 10)  # steps of MAX_DELTA_Q along the straight joint line (then the goal itself)
_LOOK_DQ = np.array([k * MAX_DELTA_Q for k in _LOOKAHEAD] + [np.inf])
_GOAL_FAR = 0.5  # rad: joint distance that saturates the coarse goal block
_FAR = 1e3  # m: where an absent other arm's points are put for the clearance block
_DLS_DAMPING = 0.05
_MID = (JOINT_UPPER + JOINT_LOWER) / 2
_HALF = (JOINT_UPPER - JOINT_LOWER) / 2


# Hand-to-upper-arm point pairs, flattened hand-major (pair h * 3 + u: UPPER_POINTS[u] - HAND_POINTS[h]).
_PAIR_UPPER = np.array([u for _ in HAND_POINTS for u in UPPER_POINTS])
_PAIR_HAND = np.array([h for h in HAND_POINTS for _ in UPPER_POINTS])
_DLS_EYE = np.eye(6) * _DLS_DAMPING**2
_N_LOOK = len(_LOOK_DQ)
_LOOK_DQ_L = _LOOK_DQ.tolist()
_SMALL = 4  # rows up to which the lookahead line is cheaper from Python floats


def _ahead_q(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(m, B, 7): the lookahead configurations on the straight joint line from q to g (last: g)."""
    return joint_line(q, g, _LOOK_DQ)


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


def own_kinematics(
    q: np.ndarray, goal_q: np.ndarray, base_rot: np.ndarray, base_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(jacobian (B, 6, 7) at q in the base frame, ``ahead_in_both_frames``' two arrays): what
    ``arm_frames`` needs of an arm's own kinematics, from one forward-kinematics chain over q and the
    lookahead configurations where both take the same path (each row's numbers are its own call's)."""
    m, b = _N_LOOK, q.shape[0]
    if not kin.same_chain_path(b, m * b):
        return (kin.jacobian(q)[0],) + ahead_in_both_frames(q, goal_q, base_rot, base_pos)
    rows = kin.line_rows_small(q, goal_q, _LOOK_DQ_L) if b <= _SMALL else None  # a tick's arms
    qs = (
        np.concatenate([q, _ahead_q(q, goal_q).reshape(-1, 7)])
        if rows is None
        else np.array(q.tolist() + rows)
    )
    frames = kin._chain(qs, None)
    jac, own = kin.jacobian_and_links_of_chain(frames, b)
    own = own.reshape(m, b, 9, 3).transpose(1, 0, 2, 3)
    world = own.reshape(b, -1, 3) @ base_rot.transpose(0, 2, 1) + base_pos[:, None]
    return jac, own, world.reshape(own.shape)


def _goal_block(
    out: np.ndarray,
    q: np.ndarray,
    goal: tuple[np.ndarray, np.ndarray],
    world_z: np.ndarray,
    height: np.ndarray,
    other_b: np.ndarray | None,
    other_ahead_b: np.ndarray | None,
    own_ahead: np.ndarray | None,
) -> None:
    """Writes the IK goal block, the clearance lookahead along the straight joint line to the goal and
    the distance to the other arm moving along its own line (other_ahead_b (B, m, 9, 3), base frame)
    into ``out`` (B, FRAME_DIM). ``other_b``: the other arm now in the base frame (far away where
    absent), or None (alone); ``own_ahead``: this arm's ``links_ahead`` toward the goal in its base
    frame, or None (computed here)."""
    b, m = q.shape[0], _N_LOOK
    g, ok = goal
    d = g - q
    s = OBS.goal_step.start
    out[:, s : s + 7] = d / np.maximum(np.abs(d).max(axis=1, keepdims=True), MAX_DELTA_Q)
    out[:, s + 7 : s + 14] = kin.clip(d / _GOAL_FAR, -1.0, 1.0)
    out[:, s + 14] = ok
    if own_ahead is None:
        own_ahead = links_ahead(q, g)
    # lookahead-major rows (m * B, 9, 3), as links_ahead computes them (no copy when it made own_ahead)
    links = own_ahead.transpose(1, 0, 2, 3).reshape(m * b, 9, 3)
    clear = np.empty((m, b, 3))  # per lookahead point: lowest link, nearest other arm, hand to upper arm
    clear[:, :, 0] = (
        np.einsum("bkj,bj->bk", links[:, 1:], np.tile(world_z, (m, 1))).min(axis=1).reshape(m, b)
        + height[:, 0]
    )
    both = None
    if other_b is None:
        clear[:, :, 1] = 1.0
    else:
        # the other arm now and along its line against this arm's lookahead, in one distance block
        # (b, m, 9 own, 9 now + 9 ahead): each entry the same arithmetic as on its own
        others = np.broadcast_to(other_b[:, None], own_ahead.shape)
        if other_ahead_b is not None:
            others = np.concatenate([others, other_ahead_b], axis=2)
        d2 = pair_dist2(others, own_ahead, EINSUM_ORDER)
        near = np.sqrt(d2[..., :9].min(axis=(2, 3)))
        clear[:, :, 1] = np.minimum(near, 1.0).T
        if other_ahead_b is not None:
            both = np.sqrt(d2[..., 9:].min(axis=(2, 3)))
    sd = links[:, _PAIR_UPPER] - links[:, _PAIR_HAND]
    clear[:, :, 2] = np.sqrt(np.einsum("bik,bik->bi", sd, sd).min(axis=1)).reshape(m, b)
    c = OBS.clearance_ahead.start
    out[:, c : c + 3 * m] = clear.transpose(1, 0, 2).reshape(b, 3 * m)  # lookahead-major
    a = OBS.both_ahead
    if other_ahead_b is None:
        out[:, a] = 1.0
    else:
        if both is None:  # alone now (other_b None) but given a line: as before, on its own
            both = np.sqrt(pair_dist2(other_ahead_b, own_ahead, EINSUM_ORDER).reshape(b, m, -1).min(axis=2))
        out[:, a] = np.minimum(both, 1.0)


def _nan_rows(x: np.ndarray) -> np.ndarray | None:
    """Which rows of x (B, ...) hold a NaN, or None when none does (the common case, from one sum: a
    NaN anywhere makes it NaN; infinities that cancel only send it to the row check)."""
    total = x.sum()
    if total == total:
        return None
    rows = np.isnan(x).reshape(x.shape[0], -1).any(axis=1)
    return rows if rows.any() else None


def to_base(r_b: np.ndarray, p_b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Points x (B, ..., 3) in world -> base frames (rotations r_b (B, 3, 3), origins p_b (B, 3))."""
    shape = x.shape
    xb = x.reshape(shape[0], -1, 3) - p_b[:, None]
    return (xb @ r_b).reshape(shape)  # row vectors: x @ R == (R^T x^T)^T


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
    jac: np.ndarray | None = None,
) -> np.ndarray:
    """One observation frame per row (B, FRAME_DIM) float32; every pose input is world-frame.

    Shapes: base_pos (B, 3), base_rot (B, 3, 3), q (B, 7), ee_pos (B, 3), ee_rot (B, 3, 3),
    links (B, 9, 3), t_pos (B, 3), t_rot (B, 3, 3), other_links (B, 9, 3) or None (arm alone; rows of
    NaN also count as absent), goal = (joints (B, 7), converged (B,)) from a ``GoalTracker``, or None
    (the goal blocks are zeros: for actors trained on a frame without them, which do not read them), other_ahead
    (B, m, 9, 3) the other arm's ``links_ahead`` in the world frame, or None (arm alone; NaN rows also
    count as absent), own_ahead (B, m, 9, 3) this arm's ``links_ahead`` toward the goal in its base
    frame, or None (computed here; ``ahead_in_both_frames`` gives it with the world-frame copy the other
    arm reads, from one FK), jac (B, 6, 7) the base-frame Jacobian at q, or None (computed here;
    ``own_kinematics`` gives it with both lookaheads from one FK chain).

    Small batches (a control tick: B = 2) are dominated by numpy's per-call cost, so every world point
    goes to the base frame in one product and every block is written into one preallocated frame.
    """
    b = q.shape[0]
    out = np.empty((b, FRAME_DIM), np.float32)
    rt = base_rot.transpose(0, 2, 1)
    world_z = rt[:, :, 2]  # the desk normal in the base frame
    height = base_pos[:, 2:3]  # base height above the desk plane z = 0
    # Every world point in the base frame at once: links (0..8), the other arm's links (9..17), the
    # other arm's lookahead points (18..); the grasp and target points by their own (single-row) products.
    pts = [links]
    absent = nan = None  # per row: the other arm absent / its line unknown (None: no such row)
    if other_links is not None:
        absent = _nan_rows(other_links)
        pts.append(other_links if absent is None else np.nan_to_num(other_links))
        if other_ahead is not None:
            nan = _nan_rows(other_ahead)
            pts.append((other_ahead if nan is None else np.nan_to_num(other_ahead)).reshape(b, -1, 3))
    allb = (np.concatenate(pts, axis=1) if len(pts) > 1 else links) - base_pos[:, None]
    allb = allb @ base_rot
    links_b = allb[:, :9]
    ee_b = to_base(base_rot, base_pos, ee_pos)
    t_b = to_base(base_rot, base_pos, t_pos)
    ee_rb = rt @ ee_rot
    t_rb = rt @ t_rot
    ep, er = kin.pose_error(ee_b, ee_rb, t_b, t_rb)
    err = np.concatenate([ep, er], axis=1)
    if jac is None:
        jac = kin.jacobian(q)[0]  # base frame, from the joints alone
    jt = jac.transpose(0, 2, 1)
    dls = (jt @ kin.solve_spd(jac @ jt + _DLS_EYE, err[..., None]))[..., 0]
    o = OBS
    out[:, 0:3] = world_z
    out[:, 3:4] = height
    out[:, o.q] = (q - _MID) / _HALF
    out[:, 11:14] = ee_b
    out[:, 14:17] = ee_rb[:, :, 0]
    out[:, 17:20] = ee_rb[:, :, 1]
    out[:, 20:23] = t_b
    out[:, 23:26] = t_rb[:, :, 0]
    out[:, 26:29] = t_rb[:, :, 1]
    out[:, o.error] = err * 10.0
    out[:, o.error_fine] = kin.clip(err * 100.0, -1.0, 1.0)
    out[:, o.links] = links_b.reshape(b, 27)
    out[:, o.links_to_target] = (links_b - t_b[:, None]).reshape(b, 27)
    dl = o.dls.start
    out[:, dl : dl + 7] = dls / np.maximum(np.abs(dls).max(axis=1, keepdims=True), 1e-6)
    out[:, dl + 7 : dl + 14] = kin.clip(dls * 10.0, -1.0, 1.0)
    ol, px = o.other_links.start, o.proximity.start
    ob_or_none = ahead_b = None
    rows = np.arange(b)
    if other_links is None:
        out[:, ol : ol + 28] = 0.0
        out[:, px] = 1.0
        out[:, px + 1 : px + 4] = 0.0
    else:
        ob = allb[:, 9:18]
        some_absent = absent is not None  # else every np.where below would return its first choice
        present = np.ones(b, bool) if absent is None else ~absent
        out[:, ol : ol + 27] = (
            np.where(present[:, None], ob.reshape(b, 27), 0.0) if some_absent else ob.reshape(b, 27)
        )
        out[:, ol + 27] = present
        if some_absent:
            ob = np.where(present[:, None, None], ob, 0.0)
        ob_or_none = np.where(present[:, None, None], ob, _FAR) if some_absent else ob
        dist = pair_dist2(ob, links_b).reshape(b, -1)  # (B, 9 own x 9 other)
        np.sqrt(dist, out=dist)
        k = np.argmin(dist, axis=1)
        near = np.minimum(dist[rows, k], 1.0)
        out[:, px] = np.where(present, near, 1.0) if some_absent else near
        near_v = ob[rows, k % 9] - links_b[rows, k // 9]  # the closest pair's vector, own to other
        out[:, px + 1 : px + 4] = np.where(present[:, None], near_v, 0.0) if some_absent else near_v
        if other_ahead is not None:
            ahead_b = allb[:, 18:].reshape(other_ahead.shape)
            if nan is not None or absent is not None:
                gone = ~present if nan is None else nan | ~present
                ahead_b = np.where(gone[:, None, None, None], _FAR, ahead_b)
    out[:, px + 4] = links[:, 1:, 2].min(axis=1)  # lowest link above the desk (world z)
    sd = links_b[:, _PAIR_UPPER] - links_b[:, _PAIR_HAND]  # (B, 9 pairs, 3)
    sdist = np.sqrt(np.add.reduce(sd * sd, axis=-1))
    ks = np.argmin(sdist, axis=1)
    out[:, px + 5] = sdist[rows, ks]
    out[:, px + 6 : px + 9] = sd[rows, ks]
    if goal is None:
        out[:, o.goal_step.start :] = 0.0
    else:
        _goal_block(out, q, goal, world_z, height, ob_or_none, ahead_b, own_ahead)
    return out

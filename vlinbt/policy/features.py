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
from vlinbt.policy.goal_tracker import HAND_POINTS, UPPER_POINTS, joint_line
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = [
    "ObsLayout",
    "OBS",
    "FRAME_DIM",
    "HISTORY",
    "OBS_SHAPE",
    "links_ahead",
    "ahead_in_both_frames",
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
    return out.astype(np.float32)

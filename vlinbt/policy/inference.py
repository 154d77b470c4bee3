"""What the behaviours call every control tick: ``ReachPolicy``, the learned SAC actor behind ``vlinbt.ports.MotionPlanner``.

``ReachPolicy.act`` takes world-frame ``ArmState`` s of all arms (index 0 left, 1 right) and world-frame
grasp targets, builds each arm's observation in its own base frame with one past frame, runs the actor
once for all arms with a target (deterministic mean; torch and numpy's BLAS on one thread,
``vlinbt.policy.threads``) and returns per-arm joint steps, each within MAX_DELTA_Q. An arm's history
restarts on ``reset`` and when its target jumps (> 5 cm or 0.5 rad); small target motions (a tracked
object drifting) keep the history, as the policy expects.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vlinbt.geometry import quat_to_matrix
from vlinbt.policy import kinematics as kin
from vlinbt.policy.collision_checks import shared_line_checker
from vlinbt.policy.features import OBS, OBS_SHAPE, arm_frames, own_kinematics, to_base
from vlinbt.policy.frames_small import arm_frames_small
from vlinbt.policy.goal_tracker import GoalScene, GoalTracker
from vlinbt.policy.kinematics import quat_matrices_small
from vlinbt.policy.numpy_actor import NumpyActor
from vlinbt.policy.threads import one_blas_thread
from vlinbt.ports import Target
from vlinbt.sim.panda import MAX_DELTA_Q, ArmState

if TYPE_CHECKING:  # torch loads with the networks only (LinePolicy runs without them)
    from vlinbt.policy.model import Actor

__all__ = [
    "ReachPolicy",
    "DEFAULT_CHECKPOINT",
    "resolve_checkpoint",
    "arm_state_from_arrays",
    "base_link_origin",
    "time_policy_steps",
    "NumpyActor",
]

DEFAULT_CHECKPOINT = Path(__file__).parent / "checkpoints" / "reach_actor.pt"
_SHOULDER_HEIGHT = 0.333  # panda_joint1 origin z in panda.urdf
_RETARGET_POS = 0.05
_RETARGET_ROT = 0.5
_MAX_ARMS = 8  # arm indices a ReachPolicy keeps IK goals for


def base_link_origin(arm: ArmState) -> np.ndarray:
    """World position of the arm's base link frame, recovered from its first link point.

    PyBullet's ``getBasePositionAndOrientation`` reports the base's inertial frame, 5 cm above the
    URDF base frame for panda.urdf; panda_link2's origin is always 0.333 m up the base z axis, so this
    is exact whichever convention ``ArmState.base_pos`` follows.
    """
    r = quat_to_matrix(np.asarray(arm.base_quat, float))
    return np.asarray(arm.link_positions[0], float) - r[:, 2] * _SHOULDER_HEIGHT


def resolve_checkpoint(path: str | Path | None) -> Path:
    """The given checkpoint path, or the shipped one when None."""
    return DEFAULT_CHECKPOINT if path is None else Path(path)


def arm_state_from_arrays(base_pos, base_quat, q, ee_pos, ee_rot, links) -> ArmState:
    """An ArmState from kinematics arrays (for evaluating planners on the kinematic env)."""
    return ArmState(
        base_pos=np.asarray(base_pos, float),
        base_quat=np.asarray(base_quat, float),
        q=np.asarray(q, float),
        ee_pos=np.asarray(ee_pos, float),
        ee_quat=kin.matrix_to_quat(np.asarray(ee_rot)[None])[0],
        link_positions=np.asarray(links, float),
    )


class ReachPolicy:
    """The trained reach actor behind the ``vlinbt.ports.MotionPlanner`` port (closed loop: it follows a
    moving goal every tick, and its inference is part of the tick)."""

    closed_loop = True

    def __init__(self, actor: Actor, path: Path | None = None, meta: dict | None = None) -> None:
        self.actor: Actor | None = actor.eval()
        self.fast: NumpyActor | None = NumpyActor(actor)
        self._start(actor.cfg.frame_dim, path, meta)

    def _start(self, frame_dim: int, path: Path | None, meta: dict | None) -> None:
        self.frame_dim = frame_dim
        self.path = path
        self.meta = meta or {}
        self._prev: dict[int, np.ndarray] = {}
        self._last_target: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        # arm index -> (base quaternion and shoulder point as bytes, base rotation, base link origin):
        # a base that has not moved needs no quaternion conversion
        self._base: dict[int, tuple[bytes, tuple[np.ndarray, np.ndarray]]] = {}
        self._trot: dict[int, tuple[bytes, np.ndarray]] = {}  # arm index -> (target quaternion, matrix)
        self._stacked: tuple[list, np.ndarray, np.ndarray] | None = None  # _bases' last answer and its keys
        # arm index -> (its last current frame's bytes, the actor's input products of that call (4H, k),
        # its column there): ``_input_gates``; and that call's (live arms, frames' bytes, products, the
        # LSTM's first step on those frames: ``NumpyActor.mean_action_carried``)
        self._gates: dict[int, tuple[bytes, np.ndarray, int]] = {}
        self._gates_last: tuple | None = None
        # the last observe's (bases' and targets' bytes, its targets in world and base frames): ``_targets``
        self._tick: tuple[list, tuple] | None = None
        # The IK goal block, only for actors trained with it (it costs an IK refinement per step).
        self.goals = (
            GoalTracker(_MAX_ARMS, checker=shared_line_checker())
            if OBS.holds(OBS.goal_step, frame_dim)
            else None
        )

    @classmethod
    def load(cls, path: str | Path | None = None) -> ReachPolicy:
        """Load an actor checkpoint (None = the shipped one); CheckpointError if missing or unusable."""
        import torch

        from vlinbt.policy.model import load_actor

        torch.set_num_threads(1)
        p = resolve_checkpoint(path)
        actor, meta = load_actor(p)
        return cls(actor, p, meta)

    def take_planning_time(self) -> float:
        return 0.0

    def reset(self, arm: int | None = None) -> None:
        """Clear the history of one arm, or of all arms."""
        if arm is None:
            self._prev.clear()
            self._last_target.clear()
            self._base.clear()
            self._trot.clear()
            self._stacked = None
            self._gates.clear()
        else:
            self._prev.pop(arm, None)
            self._last_target.pop(arm, None)
            self._gates.pop(arm, None)
        self._gates_last = self._tick = None
        if self.goals is not None:
            self.goals.reset(arm)

    @staticmethod
    def _memo(store: dict, i: int, key: bytes, make):
        """``store[i]``'s value when it was made for ``key``, else ``make()`` (kept for next time)."""
        hit = store.get(i)
        if hit is None or hit[0] != key:
            hit = store[i] = (key, make())
        return hit[1]

    def _bases(self, arms: Sequence[ArmState], live: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Base rotations (k, 3, 3) and base link origins (k, 3) of the live arms, cached per arm.

        The cache is keyed on the base pose the driver reports, which is bit-stable while the base stays
        put; the first link point, from which the origin is recovered, is not (PyBullet's forward
        kinematics moves it by ~1e-8 m as joint 1 turns), so a key on it would miss the cache every tick
        (and, downstream, the IK goal's same-target shortcut).
        """
        keys = [
            (
                i,
                np.asarray(arms[i].base_quat, float).tobytes()
                + np.asarray(arms[i].base_pos, float).tobytes(),
            )
            for i in live
        ]  # _base_of's keys
        if self._stacked is None or self._stacked[0] != keys:
            for i in live:
                self._base_of(arms[i], i)
            rots = np.stack([self._base[i][1][0] for i in live])
            origins = np.stack([self._base[i][1][1] for i in live])
            rots.flags.writeable = origins.flags.writeable = False  # shared by later calls: read-only
            self._stacked = (keys, rots, origins)
        return self._stacked[1], self._stacked[2]

    def _base_of(self, arm: ArmState, i: int, key_only: bool = False):
        """Arm i's base rotation and base link origin, converted once per reported base pose (with
        ``key_only``: that pose's cache key)."""
        quat = np.asarray(arm.base_quat, float)
        key = quat.tobytes() + np.asarray(arm.base_pos, float).tobytes()
        made = self._memo(self._base, i, key, lambda: (quat_to_matrix(quat), base_link_origin(arm)))
        return key if key_only else made

    def _target_rot(self, i: int, quat) -> np.ndarray:
        """The rotation matrix of arm i's target quaternion, converted once per distinct quaternion."""
        q = np.asarray(quat, float)
        return self._memo(self._trot, i, q.tobytes(), lambda: quat_to_matrix(q))

    def _retargeted(self, i: int, pos: np.ndarray, rot: np.ndarray) -> bool:
        last = self._last_target.get(i)
        if last is None:
            return True
        if pos.tobytes() == last[0].tobytes() and rot.tobytes() == last[1].tobytes():
            return False  # the very target of the last fresh start (most ticks; else measured below)
        dp = float(np.linalg.norm(pos - last[0]))
        cos = np.clip((np.trace(rot @ last[1].T) - 1) / 2, -1, 1)
        return dp > _RETARGET_POS or float(np.arccos(cos)) > _RETARGET_ROT

    def _scene(
        self, arms: Sequence[ArmState], live: list[int], nearest: list[int], base_rot, base_pos
    ) -> GoalScene:
        """What the IK goal's branch choice keeps clear of: the desk, and the nearest other arm — on
        its own line when it has a target in this call, else where it stands (its base from the same
        per-arm cache as the live arms')."""
        k = len(live)
        base = np.zeros((k, 4, 4))
        base[:, :3, :3], base[:, :3, 3], base[:, 3, 3] = base_rot, base_pos, 1.0
        partner = np.array([live.index(j) if j in live else -1 for j in nearest] or [-1] * k)
        other_base = other_q = None
        if nearest and (partner < 0).any():
            other_base, other_q = np.tile(np.eye(4), (k, 1, 1)), np.full((k, 7), np.nan)
            for jj, j in enumerate(nearest):
                if partner[jj] < 0:
                    other_base[jj, :3, :3], other_base[jj, :3, 3] = self._base_of(arms[j], j)
                    other_q[jj] = arms[j].q
        return GoalScene(base, partner, other_base, other_q)

    @one_blas_thread
    def act(self, arms: Sequence[ArmState], targets: Sequence[Target]) -> list[np.ndarray]:
        """Per arm a dq (7,) with |dq| <= MAX_DELTA_Q; zeros where the target is None."""
        live, obs = self.observe(arms, targets)
        out: list = [None] * len(arms)
        if live:
            fast = self.fast
            if fast._transposed_ok(2) and fast._transposed_ok(len(live)):
                gates = self._input_gates(live, obs)  # (previous, current, the previous' first step)
                a, carry = NumpyActor.mean_action_carried.__wrapped__(fast, obs, *gates)  # within the limit
                self._gates_last = self._gates_last[:3] + (carry,)
            else:
                a = fast.mean_action(obs)
            a = a.astype(float)
            a *= MAX_DELTA_Q
            np.maximum(a, -MAX_DELTA_Q, out=a)  # kin.clip, in place
            np.minimum(a, MAX_DELTA_Q, out=a)
            for j, i in enumerate(live):
                out[i] = a[j]
        return [np.zeros(7) if x is None else x for x in out]

    def _input_gates(self, live: list[int], obs: np.ndarray) -> tuple:
        """(previous, current, first): the actor's input products of obs (k, 2, FRAME_DIM) as columns
        (``input_gate_columns``), a (4H, k) array per frame: the previous frame's from the last call when
        it was that call's current frame (the same numbers: a frame's product depends on it alone; most
        ticks every arm's, and the last call's array serves as it is, with the LSTM's first step on it,
        ``first``, else None), the rest computed; this call's current frames' are kept for the next."""
        fast = self.fast
        cur_g = fast.input_gate_columns(obs[:, 1])
        k = len(live)
        cur = [obs[j, 1].tobytes() for j in range(k)]  # the same bytes: the same product
        before = [obs[j, 0].tobytes() for j in range(k)]
        last, key, first = self._gates_last, tuple(live), None
        if last is not None and last[0] == key and last[1] == before:
            prev_g, first = last[2], last[3]
        else:
            todo, prev = [], []
            for j, i in enumerate(live):
                kept = self._gates.get(i)
                if before[j] == cur[j]:
                    prev.append(cur_g[:, j])  # a fresh history repeats the current frame
                elif kept is not None and kept[0] == before[j]:
                    prev.append(kept[1][:, kept[2]])
                else:
                    prev.append(None)
                    todo.append(j)
            if todo:
                made = fast.input_gate_columns(obs[todo, 0])
                for n, j in enumerate(todo):
                    prev[j] = made[:, n]
            prev_g = np.stack(prev, axis=1)
        for j, i in enumerate(live):
            self._gates[i] = (cur[j], cur_g, j)  # nothing writes into cur_g (the actor reads it)
        self._gates_last = (key, cur, cur_g, None)  # act adds the LSTM's first step on cur (the carry)
        return prev_g, cur_g, first

    @one_blas_thread
    def observe(self, arms: Sequence[ArmState], targets: Sequence[Target]) -> tuple[list[int], np.ndarray]:
        """The arms with a target and their observations (k, 2, FRAME_DIM), advancing the history."""
        n = len(arms)
        live = [i for i in range(n) if targets[i] is not None]
        if not live:
            return live, np.zeros((0,) + OBS_SHAPE, np.float32)
        k = len(live)
        base_rot, base_pos = self._bases(arms, live)
        # np.array of a list: np.stack's result at a fraction of its call cost
        q = np.array([arms[i].q for i in live])
        ee_pos = np.array([arms[i].ee_pos for i in live])
        ee_rot = quat_matrices_small([arms[i].ee_quat for i in live])
        links = np.array([arms[i].link_positions for i in live])
        tick, (t_pos, t_rot, t_b, t_rb), fresh = self._targets(targets, live, base_rot, base_pos)
        other = None
        nearest = []
        if n > 1:
            # Each arm sees its nearest other arm (for two arms: the other one).
            nearest = nearest_arms(arms, live)
            other = np.array([arms[j].link_positions for j in nearest])
        goal = ahead = own_ahead = jac = None
        if self.goals is not None:
            rows = np.array(live)
            if any(fresh):
                self.goals.reset(rows[np.array(fresh)])
            g = self.goals.update(
                rows,
                q,
                t_b,
                t_rb,
                lambda: self._scene(arms, live, nearest, base_rot, base_pos),  # built only for a new goal
            )
            goal = (g, self.goals.ok[rows])
            jac, own_ahead, fut = own_kinematics(q, g, base_rot, base_pos)
            if other is not None and OBS.holds(OBS.both_ahead, self.frame_dim):
                # An other arm with a target moves along its line; one without holds still.
                if live == [0, 1] and nearest == [1, 0]:  # two arms, both live: each reads the other's
                    ahead = fut[::-1]
                elif all(j in live for j in nearest):  # one gather
                    ahead = fut[[live.index(j) for j in nearest]]
                else:
                    ahead = np.stack(
                        [
                            fut[live.index(j)] if j in live else np.repeat(other[jj][None], len(fut[0]), 0)
                            for jj, j in enumerate(nearest)
                        ]
                    )
        cur = None
        if ahead is not None:  # the deployed case: a tick's few rows from Python floats where they decide
            cur = arm_frames_small(
                base_pos, base_rot, q, ee_pos, ee_rot, links, t_b, t_rb, other, goal, ahead, own_ahead, jac
            )
        if cur is None:
            cur = arm_frames(
                base_pos, base_rot, q, ee_pos, ee_rot, links, t_pos, t_rot, other, goal, ahead, own_ahead, jac
            )
        obs = np.empty((k, 2, cur.shape[1]), np.float32)
        for j, i in enumerate(live):
            if fresh[j]:
                self._prev[i] = cur[j]
                self._last_target[i] = (t_pos[j].copy(), t_rot[j].copy())
            obs[j, 0], obs[j, 1] = self._prev[i], cur[j]
            self._prev[i] = cur[j]
        self._tick = tick
        return live, obs

    def _targets(
        self, targets: Sequence[Target], live: list[int], base_rot: np.ndarray, base_pos: np.ndarray
    ):
        """(the memo ``observe`` keeps, (t_pos, t_rot (k, 3, 3), t_b, t_rb: in the base frames), which arms
        start afresh): the last call's arrays when its bases and targets were these very bytes (then no
        arm retargets: each kept the history that call gave it), else made anew."""
        key = [self._stacked[0]] + [
            (np.asarray(targets[i][0], float).tobytes(), np.asarray(targets[i][1], float).tobytes())
            for i in live
        ]
        tick = self._tick
        if tick is not None and tick[0] == key and all(i in self._prev for i in live):
            return tick, tick[1], [False] * len(live)
        t_pos = np.array([np.asarray(targets[i][0], float) for i in live])
        t_rot = np.array([self._target_rot(i, targets[i][1]) for i in live])
        fresh = [i not in self._prev or self._retargeted(i, t_pos[j], t_rot[j]) for j, i in enumerate(live)]
        t_b = to_base(base_rot, base_pos, t_pos)
        t_rb = base_rot.transpose(0, 2, 1) @ t_rot
        for a in (t_pos, t_rot, t_b, t_rb):
            a.flags.writeable = False  # shared with the next calls
        return (key, (t_pos, t_rot, t_b, t_rb)), (t_pos, t_rot, t_b, t_rb), fresh


def nearest_arms(arms: Sequence[ArmState], live: list[int]) -> list[int]:
    """Per live arm the other arm it keeps clear of: for two arms the other one, else the nearest base."""
    if len(arms) == 2:
        return [1 - i for i in live]
    out = []
    for i in live:
        d = [
            np.linalg.norm(arms[j].base_pos - arms[i].base_pos) if j != i else np.inf
            for j in range(len(arms))
        ]
        out.append(int(np.argmin(d)))
    return out


def time_policy_steps(
    checkpoint: str | None, tasks, steps: int = 300, policy: ReachPolicy | None = None
) -> dict[str, float]:
    """``ReachPolicy.act`` driven for ``steps`` control steps on the first task's arms in PyBullet
    (``policy``: this planner instead of the checkpoint's, e.g. a ``LinePolicy``, the default motion).

    One call before the timing builds what is built once (the line checker's collision world), then
    the history is reset, so the first timed step chooses the goals from scratch as a new Reach does.
    Returns ``inference_ms_per_arm_step`` (the mean of all of ``act`` over the steps, per arm; the
    ``_median`` step's too, which other processes' time slices move less; ``inference_cpu_ms_per_arm_step``
    the calling thread's CPU time, without the waits for a core),
    ``goal_tracker_ms_per_tick`` (the mean of ``GoalTracker.update``, one call a tick for all arms, over
    the ticks after the first; 0 for an actor without the IK goal block) and
    ``goal_tracker_ms_first_tick`` (that first call, which chose the goals).
    """
    import pybullet as p

    from vlinbt.sim.panda import load_panda, read_arm_state, reset_arm

    if policy is None:
        import torch

        torch.set_num_threads(1)
        policy = ReachPolicy.load(checkpoint)
    goal_s: list[float] = []
    if policy.goals is not None:
        update = policy.goals.update

        def timed_update(*args, **kwargs):
            t = time.perf_counter()
            try:
                return update(*args, **kwargs)
            finally:
                goal_s.append(time.perf_counter() - t)

        policy.goals.update = timed_update  # type: ignore[method-assign]
    client = p.connect(p.DIRECT)
    try:
        n = tasks.n_arms
        bodies = [load_panda(client, tasks.base_pos[0, a], tasks.base_quat[0, a]) for a in range(n)]
        for a in range(n):
            reset_arm(client, bodies[a], tasks.q_start[0, a])
        targets = [(tasks.target_pos[0, a], tasks.target_quat[0, a]) for a in range(n)]
        policy.act([read_arm_state(client, b) for b in bodies], targets)
        policy.reset()
        goal_s.clear()
        per_step, cpu = [], 0.0
        for _ in range(steps):
            states = [read_arm_state(client, b) for b in bodies]
            t0, c0 = time.perf_counter(), time.thread_time()
            dq = policy.act(states, targets)
            per_step.append(time.perf_counter() - t0)
            cpu += time.thread_time() - c0
            for a in range(n):
                reset_arm(client, bodies[a], states[a].q + dq[a])
        return {
            "inference_ms_per_arm_step": 1000.0 * sum(per_step) / (steps * n),
            "inference_ms_per_arm_step_median": 1000.0 * float(np.median(per_step)) / n,
            "inference_cpu_ms_per_arm_step": 1000.0 * cpu / (steps * n),
            "goal_tracker_ms_per_tick": 1000.0 * sum(goal_s[1:]) / max(len(goal_s) - 1, 1),
            "goal_tracker_ms_first_tick": 1000.0 * goal_s[0] if goal_s else 0.0,
        }
    finally:
        p.disconnect(client)

"""The WsReach environment: n arms reach their WsReach targets by joint-angle increments.

Stepping is kinematic (joints set, poses by numpy FK, collisions by PyBullet), which is what the paper's
tasks need and ~100x cheaper than physics; the executor turns the same dq into PD position targets.

Tasks with a ``TargetSchedule`` (the ``dynamic`` split) move their targets during the episode: at each
step the env puts every target where its schedule says, so every controller sees the moving target in
the observation and in ``t_pos``/``t_rot``; such an episode succeeds only once no target moves any more
(all arms at their final targets).

``VecReach`` runs many environments in one PyBullet client (training, evaluation); ``WsReachEnv`` is
the Gymnasium face (``gymnasium.make("vlinbt/WsReach-v0")``) over one of them.

Reward, per arm and step (the terms of the paper's eq. 6, constants in ``ReachConfig``):
``k_approach * (d_{t-1} - d_t)`` (positive approaching, negative retreating),
``k_rotate * (theta_{t-1} - theta_t)`` (orientation error reduced), ``r_at_target`` while this arm is
within tolerance, ``r_reach`` to every arm when all arms are within tolerance together (success, episode
ends), ``r_collision`` to an arm in collision (episode ends), ``r_overtime`` at the step limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.capsules import CapsuleChecker, CapsuleLineChecker
from vlinbt.policy.collision_checks import CollisionWorld, shared_line_checker
from vlinbt.policy.dataset import TEST_SPLIT_PATH, Tasks, load_tasks
from vlinbt.policy.features import HISTORY, OBS_SHAPE, arm_frames, own_kinematics
from vlinbt.policy.goal_tracker import GoalScene, GoalTracker
from vlinbt.policy.target_motion import MAX_MOVES, scheduled_poses
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = ["ReachConfig", "VecReach", "WsReachEnv"]


@dataclass
class ReachConfig:
    """Episode rules and reward constants."""

    max_steps: int = 300
    """Control steps before the episode ends as overtime (10 s at 30 Hz)."""
    pos_tol: float = 0.02
    """Success position tolerance (m)."""
    rot_tol: float = 0.1
    """Success orientation tolerance (rad)."""
    r_reach: float = 1.0
    """To every arm when all arms are within tolerance together (success)."""
    r_at_target: float = 0.02
    """Per step to an arm that is within tolerance."""
    r_collision: float = -1.0
    """To an arm in collision (the episode ends)."""
    r_overtime: float = -0.5
    """To every arm when the step limit is reached without success."""
    k_approach: float = 5.0
    """Reward per metre of position error removed (negative when retreating)."""
    k_rotate: float = 0.5
    """Reward per radian of orientation error removed."""


class VecReach:
    """``n_envs`` independent WsReach episodes of ``n_arms`` arms, stepped together."""

    def __init__(
        self,
        n_envs: int,
        n_arms: int,
        cfg: ReachConfig | None = None,
        collisions: str = "mesh",
        start_cache: int = 0,
    ) -> None:
        """``collisions``: ``mesh`` (PyBullet on every scene, the ground truth evaluation uses),
        ``capsule`` (the batched capsules of ``vlinbt.policy.capsules`` as a broad phase, PyBullet only
        on the scenes they flag: the same answers at a fraction of the cost; the goal tracker's line
        checks likewise) or ``capsule_only`` (capsules alone: a proxy, for benchmarks).

        ``start_cache``: how many distinct episode starts ``set_task`` remembers (0: none). A start's
        first frame and IK goals are a function of the task alone (its bases, start joints and targets)
        and cost a branch search (~30 ms for two arms; ``set_tasks`` batches them); a collector that draws its episodes from a fixed task pool
        and replays its hard tasks meets the same starts again and again, and gets them back exactly."""
        if collisions not in ("mesh", "capsule", "capsule_only"):
            raise ValueError(f"collisions: expected 'mesh', 'capsule' or 'capsule_only', got {collisions!r}")
        self.cfg = cfg or ReachConfig()
        self.n_envs, self.n_arms = n_envs, n_arms
        self.collisions = collisions
        self.world = CollisionWorld(n_arms, n_envs) if collisions != "capsule_only" else None
        self.capsules = CapsuleChecker() if collisions != "mesh" else None
        self.mesh_checked = 0
        """Scenes the mesh check ran on (capsule mode: the ones the broad phase flagged)."""
        self.clearance = np.full((n_envs, n_arms), np.inf)
        """Smallest capsule gap of each arm at the last step (m; capsule mode only, inf otherwise)."""
        e, n = n_envs, n_arms
        self.base_pos = np.zeros((e, n, 3))
        self.base_rot = np.tile(np.eye(3), (e, n, 1, 1))
        self.base_mat = np.tile(np.eye(4), (e, n, 1, 1))
        self.q = np.zeros((e, n, 7))
        self.t_pos = np.zeros((e, n, 3))
        self.t_rot = np.tile(np.eye(3), (e, n, 1, 1))
        self.q_target = np.zeros((e, n, 7))
        self.steps = np.zeros(e, dtype=int)
        # Target schedules (move_start -1: no move) and the episode's first targets they start from.
        self.move_start = np.full((e, n, MAX_MOVES), -1)
        self.move_end = np.full((e, n, MAX_MOVES), -1)
        self.move_pos = np.zeros((e, n, MAX_MOVES, 3))
        self.move_rot = np.tile(np.eye(3), (e, n, MAX_MOVES, 1, 1))
        self.move_q = np.zeros((e, n, MAX_MOVES, 7))
        self.t0_pos = np.zeros((e, n, 3))
        self.t0_rot = np.tile(np.eye(3), (e, n, 1, 1))
        self.final_step = np.zeros(e, dtype=int)  # no target moves after this step
        self.frames = np.zeros((e, n) + OBS_SHAPE, dtype=np.float32)
        self.dist = np.zeros((e, n))
        self.ang = np.zeros((e, n))
        self.ee_pos = np.zeros((e, n, 3))
        self.ee_rot = np.tile(np.eye(3), (e, n, 1, 1))
        self.links = np.zeros((e, n, 9, 3))
        checker = (
            shared_line_checker()
            if collisions == "mesh"
            else CapsuleLineChecker(mesh=collisions == "capsule")
        )
        self.goals = GoalTracker(e * n, checker=checker)
        self.start_cache = start_cache
        self._starts: dict[bytes, tuple[np.ndarray, ...]] = {}  # task key -> what set_task computed
        self.starts_reused = 0
        """Episode starts ``set_task`` took from ``start_cache`` (the rest were searched)."""

    def close(self) -> None:
        if self.world is not None:
            self.world.close()

    def set_task(self, i: int, tasks: Tasks, k: int) -> None:
        """Start episode ``i`` on task ``k`` of ``tasks`` (which must have ``n_arms`` arms)."""
        self.set_tasks([i], tasks, [k])

    def set_tasks(self, envs, tasks: Tasks, ks) -> None:
        """Start episodes ``envs[j]`` (distinct) on tasks ``ks[j]``: what one ``set_task`` after the
        other gives, to the bit, with the branch searches of the starts not remembered run as one
        batch (several times cheaper per start than one by one)."""
        envs, ks = [int(i) for i in envs], [int(k) for k in ks]
        if len(set(envs)) != len(envs) or len(envs) != len(ks):
            raise ValueError(f"set_tasks: expected distinct envs, one task each, got envs {envs}, tasks {ks}")
        n, todo, again = self.n_arms, {}, []
        for i, k in zip(envs, ks):
            rows = self._rows(np.array([i]))
            key = self._place(i, tasks, k)
            hit = self._starts.get(key) if key is not None else None
            if hit is not None:
                self.starts_reused += 1
                self._restore_start(rows, hit)
                self.frames[i] = hit[-1][:, None]
            elif key is not None and key in todo.values():
                again.append((i, key))  # one after the other, the second would find the first's start
            else:
                todo[i] = key
        idx = np.array(list(todo), dtype=int)
        if len(idx) > 1:  # every start's search in one call, each with its own call's numbers
            p_t, r_t = self._targets_in_base(idx)
            q = self.q[idx].reshape(-1, 7)
            self.goals.update(self._rows(idx), q, p_t, r_t, self._scene(idx), problem_rows=n)
        for i, key in todo.items():
            f = self._frames(np.array([i]), searched=len(idx) > 1)
            self.frames[i] = f[0][:, None]  # no past yet: the previous frame repeats the current one
            if key is not None and len(self._starts) < self.start_cache:
                g, rows = self.goals, self._rows(np.array([i]))
                self._starts[key] = tuple(
                    a[rows].copy() for a in (g.goal, g.ok, g._exact, g._still, g.on_via, g.final)
                ) + (f[0].copy(),)
        for i, key in again:
            hit = self._starts.get(key)
            if hit is None:  # the cache was full
                self.frames[i] = self._frames(np.array([i]))[0][:, None]
            else:
                self.starts_reused += 1
                self._restore_start(self._rows(np.array([i])), hit)
                self.frames[i] = hit[-1][:, None]

    def _place(self, i: int, tasks: Tasks, k: int) -> bytes | None:
        """Episode ``i``'s arrays set to task ``k`` (no goals yet); its ``start_cache`` key, or None."""
        self.base_pos[i] = tasks.base_pos[k]
        self.base_rot[i] = kin.quat_to_matrix(tasks.base_quat[k])
        self.base_mat[i] = kin.base_matrix(tasks.base_pos[k], tasks.base_quat[k])
        if self.world is not None:
            self.world.set_bases(i, tasks.base_pos[k], tasks.base_quat[k])
        self.q[i] = tasks.q_start[k]
        self.q_target[i] = tasks.q_target[k]
        self.t_pos[i] = tasks.target_pos[k]
        self.t_rot[i] = kin.quat_to_matrix(tasks.target_quat[k])
        self.t0_pos[i], self.t0_rot[i] = self.t_pos[i], self.t_rot[i]
        s = tasks.schedule
        if s is None:
            self.move_start[i] = self.move_end[i] = -1
            self.final_step[i] = 0
        else:
            self.move_start[i], self.move_end[i] = s.move_start[k], s.move_end[k]
            self.move_pos[i], self.move_q[i] = s.move_pos[k], s.move_q[k]
            self.move_rot[i] = kin.quat_to_matrix(s.move_quat[k].reshape(-1, 4)).reshape(-1, MAX_MOVES, 3, 3)
            self.final_step[i] = max(int(s.move_end[k].max()), 0)
        self.steps[i] = 0
        self.goals.reset(self._rows(np.array([i])))
        self._kinematics(np.array([i]))
        if self.start_cache <= 0:
            return None
        parts = (tasks.base_pos, tasks.base_quat, tasks.q_start, tasks.target_pos, tasks.target_quat)
        return b"".join(np.ascontiguousarray(a[k], dtype=float).tobytes() for a in parts)

    def _rows(self, idx: np.ndarray) -> np.ndarray:
        """The goal tracker's rows (env-major, arm) of episodes idx."""
        return (idx[:, None] * self.n_arms + np.arange(self.n_arms)[None]).ravel()

    def _restore_start(self, rows: np.ndarray, hit: tuple[np.ndarray, ...]) -> None:
        """The goal tracker's rows as the start that made ``hit`` left them."""
        g = self.goals
        g.goal[rows], g.ok[rows], g._exact[rows], g._still[rows], g.on_via[rows], g.final[rows] = hit[:6]
        g.has[rows] = True

    def _move_targets(self, t: np.ndarray) -> np.ndarray:
        """Put the targets of scheduled episodes where they are at steps t (n_envs,); returns the
        episodes whose target changed."""
        live = np.flatnonzero((self.move_start >= 0).any(axis=(1, 2)) & (t <= self.final_step))
        if live.size == 0:
            return live
        n = self.n_arms
        p, r = scheduled_poses(
            np.repeat(t[live], n),
            self.t0_pos[live].reshape(-1, 3),
            self.t0_rot[live].reshape(-1, 3, 3),
            self.move_start[live].reshape(-1, MAX_MOVES),
            self.move_end[live].reshape(-1, MAX_MOVES),
            self.move_pos[live].reshape(-1, MAX_MOVES, 3),
            self.move_rot[live].reshape(-1, MAX_MOVES, 3, 3),
        )
        p, r = p.reshape(-1, n, 3), r.reshape(-1, n, 3, 3)
        changed = (np.abs(p - self.t_pos[live]).max(axis=(1, 2)) > 0) | (
            np.abs(r - self.t_rot[live]).max(axis=(1, 2, 3)) > 0
        )
        live = live[changed]
        self.t_pos[live], self.t_rot[live] = p[changed], r[changed]
        # The joints of the latest move that has ended (the target's IK solution once it stops moving).
        ended = (self.move_start[live] >= 0) & (self.move_end[live] <= t[live, None, None])
        for i, e in enumerate(live):
            for a in range(n):
                js = np.flatnonzero(ended[i, a])
                if js.size:
                    self.q_target[e, a] = self.move_q[e, a, js[-1]]
        return live

    def _kinematics(self, idx: np.ndarray) -> None:
        e, n = len(idx), self.n_arms
        ee, rot, links = kin.fk_links(self.q[idx].reshape(-1, 7), self.base_mat[idx].reshape(-1, 4, 4))
        self.ee_pos[idx] = ee.reshape(e, n, 3)
        self.ee_rot[idx] = rot.reshape(e, n, 3, 3)
        self.links[idx] = links.reshape(e, n, 9, 3)
        ep, er = kin.pose_error(ee, rot, self.t_pos[idx].reshape(-1, 3), self.t_rot[idx].reshape(-1, 3, 3))
        self.dist[idx] = np.linalg.norm(ep, axis=1).reshape(e, n)
        self.ang[idx] = np.linalg.norm(er, axis=1).reshape(e, n)

    def _order(self) -> np.ndarray:
        """The arm each arm sees, per arm column: its nearest neighbour (for two arms: the other one)."""
        n = self.n_arms
        return np.array([[b for b in range(n) if b != a][0] if n == 2 else (a + 1) % n for a in range(n)])

    def _scene(self, idx: np.ndarray) -> GoalScene:
        """What the branch choice of episodes idx's arms keeps clear of: the desk, each arm itself and
        the arm it sees (its partner in the call: same episode, column ``_order``)."""
        e, n = len(idx), self.n_arms
        partner = (np.arange(e)[:, None] * n + self._order()[None]).ravel() if n > 1 else np.full(e, -1)
        return GoalScene(self.base_mat[idx].reshape(-1, 4, 4), partner)

    def _frames(self, idx: np.ndarray, searched: bool = False) -> np.ndarray:
        """Current frames (len(idx), n_arms, FRAME_DIM) of episodes idx, their goals updated first
        (``searched``: the goals are new and already chosen, ``set_tasks``)."""
        e, n = len(idx), self.n_arms
        order = self._order()
        other = None if n == 1 else self.links[idx][:, order].reshape(-1, 9, 3)
        rows = self._rows(idx)
        q = self.q[idx].reshape(-1, 7)
        if searched:
            goal = self.goals.goal[rows]
        else:  # the scene is built only when a row needs a goal
            p_t, r_t = self._targets_in_base(idx)
            goal = self.goals.update(rows, q, p_t, r_t, lambda: self._scene(idx))
        ahead = None
        base_pos, base_rot = self.base_pos[idx].reshape(-1, 3), self.base_rot[idx].reshape(-1, 3, 3)
        jac, own, fut = own_kinematics(q, goal, base_rot, base_pos)
        if n > 1:
            ahead = fut.reshape((e, n) + fut.shape[1:])[:, order].reshape(fut.shape)
        f = arm_frames(
            base_pos,
            base_rot,
            self.q[idx].reshape(-1, 7),
            self.ee_pos[idx].reshape(-1, 3),
            self.ee_rot[idx].reshape(-1, 3, 3),
            self.links[idx].reshape(-1, 9, 3),
            self.t_pos[idx].reshape(-1, 3),
            self.t_rot[idx].reshape(-1, 3, 3),
            other,
            (goal, self.goals.ok[rows]),
            ahead,
            own,
            jac,
        )
        return f.reshape(e, n, -1)

    def _targets_in_base(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rt = self.base_rot[idx].reshape(-1, 3, 3).transpose(0, 2, 1)
        p = (rt @ (self.t_pos[idx] - self.base_pos[idx]).reshape(-1, 3, 1))[..., 0]
        return p, rt @ self.t_rot[idx].reshape(-1, 3, 3)

    def targets_in_base(self) -> tuple[np.ndarray, np.ndarray]:
        """Targets in each arm's base frame, rows flattened over (env, arm): (E*n, 3), (E*n, 3, 3)."""
        return self._targets_in_base(np.arange(self.n_envs))

    def obs(self) -> np.ndarray:
        """Observations (n_envs, n_arms, HISTORY, FRAME_DIM): oldest frame first."""
        return self.frames.copy()

    def at_target(self) -> np.ndarray:
        """(n_envs, n_arms) whether each arm is within the success tolerance."""
        return (self.dist <= self.cfg.pos_tol) & (self.ang <= self.cfg.rot_tol)

    def step(self, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Apply dq (n_envs, n_arms, 7), clipped to MAX_DELTA_Q and the joint limits.

        Returns (obs, reward (n_envs, n_arms), done (n_envs,), info) with info arrays ``success``,
        ``collision`` (per env) and ``arm_collision`` (per arm). Done episodes keep their terminal state
        until ``set_task`` starts a new one.
        """
        c = self.cfg
        dq = np.clip(np.asarray(dq, dtype=float), -MAX_DELTA_Q, MAX_DELTA_Q)
        self.q = np.clip(self.q + dq, JOINT_LOWER, JOINT_UPPER)
        moved = self._move_targets(self.steps + 1)
        if moved.size:  # progress is measured to the target as it is now
            ep, er = kin.pose_error(
                self.ee_pos[moved].reshape(-1, 3),
                self.ee_rot[moved].reshape(-1, 3, 3),
                self.t_pos[moved].reshape(-1, 3),
                self.t_rot[moved].reshape(-1, 3, 3),
            )
            self.dist[moved] = np.linalg.norm(ep, axis=1).reshape(-1, self.n_arms)
            self.ang[moved] = np.linalg.norm(er, axis=1).reshape(-1, self.n_arms)
        d0, a0 = self.dist.copy(), self.ang.copy()
        all_idx = np.arange(self.n_envs)
        self._kinematics(all_idx)
        if self.capsules is None:
            for i in range(self.n_envs):
                for a in range(self.n_arms):
                    self.world.set_q(i, a, self.q[i, a])
            arm_hit = self.world.collisions()
            self.mesh_checked += self.n_envs
        else:
            arm_hit, self.clearance, maybe = self.capsules.check(self.q, self.base_mat)
            if self.world is not None:  # the mesh check decides the scenes the capsules flag
                idx = np.flatnonzero(maybe.any(axis=1))
                arm_hit = np.zeros_like(arm_hit)
                for i in idx:
                    for a in range(self.n_arms):
                        self.world.set_q(i, a, self.q[i, a])
                if idx.size:
                    arm_hit[idx] = self.world.collisions(idx)[idx]
                self.mesh_checked += idx.size
        self.steps += 1
        at = self.at_target()
        success = at.all(axis=1) & ~arm_hit.any(axis=1) & (self.steps >= self.final_step)
        collision = arm_hit.any(axis=1)
        overtime = (self.steps >= c.max_steps) & ~success & ~collision
        r = c.k_approach * (d0 - self.dist) + c.k_rotate * (a0 - self.ang) + c.r_at_target * at
        r = r + c.r_reach * success[:, None] + c.r_collision * arm_hit + c.r_overtime * overtime[:, None]
        new = self._frames(all_idx)
        self.frames[:, :, :-1] = self.frames[:, :, 1:]
        self.frames[:, :, -1] = new
        done = success | collision | overtime
        info = {"success": success, "collision": collision, "arm_collision": arm_hit, "overtime": overtime}
        return self.obs(), r.astype(np.float32), done, info


class WsReachEnv(gym.Env):
    """Gymnasium env over one WsReach episode; observation (n_arms, 2, FRAME_DIM), action (n_arms, 7).

    ``reward`` is the sum over arms; ``info["arm_rewards"]`` has the per-arm terms the multi-agent
    learner uses. Tasks default to the shipped test split.
    """

    metadata = {"render_modes": []}

    def __init__(self, tasks: Tasks | None = None, n_arms: int = 2, cfg: ReachConfig | None = None) -> None:
        self.tasks = (tasks if tasks is not None else load_tasks(TEST_SPLIT_PATH)).arms(n_arms)
        self.vec = VecReach(1, n_arms, cfg)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_arms, HISTORY, OBS_SHAPE[1]), np.float32)
        self.action_space = gym.spaces.Box(-MAX_DELTA_Q, MAX_DELTA_Q, (n_arms, 7), np.float32)
        self.task_index = -1

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        k = (options or {}).get("task")
        self.task_index = int(self.np_random.integers(len(self.tasks))) if k is None else int(k)
        self.vec.set_task(0, self.tasks, self.task_index)
        return self.vec.obs()[0], {"task": self.task_index}

    def step(self, action):
        obs, r, done, info = self.vec.step(np.asarray(action)[None])
        terminated = bool(info["success"][0] or info["collision"][0])
        truncated = bool(info["overtime"][0])
        out = {
            "arm_rewards": r[0],
            "success": bool(info["success"][0]),
            "collision": bool(info["collision"][0]),
            "pos_error_m": self.vec.dist[0].copy(),
            "orient_error_rad": self.vec.ang[0].copy(),
        }
        return obs[0], float(r[0].sum()), terminated, truncated, out

    def close(self) -> None:
        self.vec.close()

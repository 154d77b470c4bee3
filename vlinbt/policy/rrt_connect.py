"""The classical baseline (the paper's VLIN-RRT): OMPL RRT-Connect in the joint space of all arms.

``RRTConnectPlanner`` fits the ``MotionPlanner`` slot: when an arm's target is new it solves IK for a
collision-free goal configuration (restarts, nearest to the current joints), plans once with RRT-Connect
in the joint space of the arms whose targets changed in that call (PyBullet collision checking: self,
arm-arm, desk; the other arms are obstacles at their current joints), simplifies the path, and then
follows it open loop at most MAX_DELTA_Q per joint per tick.

Plans are kept per arm: a behaviour tree's Reach leaves call ``act`` with only their own arm's target
(the others None), so None means "no new target for this arm", not "drop its plan"; and a waypoint
counts as passed within ``track_tol`` rad, because a simulated arm tracks its joint commands only
approximately.

``evaluate_rrt`` runs it on WsReach tasks; on tasks whose targets move it replans an arm whose target
moved, and can charge each plan's CPU time to the episode as steps the planned arms stand still.

Planning time is the planning thread's CPU time (``time.thread_time``), not the wall clock: a plan's
``last_plan_s``, the search's ``time_limit`` and the path simplification's budget all count it, so
what a plan costs and how far it gets do not depend on what else the machine runs.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np

from vlinbt.geometry import matrix_to_quat, quat_to_matrix
from vlinbt.policy import kinematics as kin
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.env import VecReach
from vlinbt.policy.inference import arm_state_from_arrays, base_link_origin
from vlinbt.policy.joint_paths import cpu_time_limit, densify, joint_space_setup, scale_step
from vlinbt.policy.metrics import outcome_metrics
from vlinbt.policy.target_motion import DT
from vlinbt.policy.threads import one_blas_thread
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q, ArmState

__all__ = ["RRTConnectPlanner", "evaluate_rrt"]

_SIMPLIFY_S = 0.5  # CPU seconds for shortening a found path


class RRTConnectPlanner:
    """Plan-once-then-follow joint-space planner over OMPL's RRT-Connect, one plan per arm."""

    def __init__(
        self, n_arms: int = 2, time_limit: float = 2.0, seed: int = 0, track_tol: float = 0.02
    ) -> None:
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_WARN)
        self.n_arms, self.time_limit, self.track_tol = n_arms, time_limit, track_tol
        self.world = CollisionWorld(n_arms, 1)
        self.rng = np.random.default_rng(seed)
        self.paths: dict[int, np.ndarray | None] = {}  # arm -> (steps, 7) joint path, None if planning failed
        self.cursors: dict[int, int] = {}
        self._keys: dict[int, tuple] = {}  # arm -> the target its path was planned for
        self.plan_count = 0  # calls of ``plan`` so far (``act`` plans when a target changed)
        self.last_plan_s = 0.0  # CPU time of the last plan (s)
        self.last_plan_wall_s = 0.0  # its wall-clock time (s), which grows with the machine's load
        self.last_plan_ok = False

    def close(self) -> None:
        self.world.close()

    def reset(self, arm: int | None = None) -> None:
        """Drop one arm's plan (all arms' plans when ``arm`` is None)."""
        arms = range(self.n_arms) if arm is None else [arm]
        for a in arms:
            self.paths.pop(a, None)
            self.cursors.pop(a, None)
            self._keys.pop(a, None)

    def _valid(self, q: np.ndarray) -> bool:
        for a in range(self.n_arms):
            self.world.set_q(0, a, q[a])
        return not self.world.collisions().any()

    def _goal(self, arm: ArmState, target, q_all: np.ndarray, a: int) -> np.ndarray | None:
        """A collision-free IK solution for one arm (others at their current joints), nearest its joints."""
        r_b = quat_to_matrix(np.asarray(arm.base_quat, float))
        p_t = r_b.T @ (np.asarray(target[0]) - base_link_origin(arm))
        r_t = r_b.T @ quat_to_matrix(np.asarray(target[1], float))
        seeds = np.concatenate([arm.q[None], self.rng.uniform(JOINT_LOWER, JOINT_UPPER, (15, 7))])
        q, ep, er = kin.solve_ik(
            np.tile(p_t, (16, 1)), np.tile(r_t, (16, 1, 1)), seeds, iters=80, null_gain=0.0
        )
        ok = (ep < 1e-3) & (er < 1e-2)
        for i in np.argsort(np.abs(q - arm.q).sum(axis=1) + np.where(ok, 0, 1e6)):
            if not ok[i]:
                break
            trial = q_all.copy()
            trial[a] = q[i]
            if self._valid(trial):
                return q[i]
        return None

    @one_blas_thread
    def plan(self, arms: Sequence[ArmState], targets: Sequence) -> bool:
        """Plan joint paths for the arms that have a target, jointly; the others are static obstacles.

        Each planned arm's path replaces its previous one (None when planning failed). The search
        stops after ``time_limit`` s of this thread's CPU time, the shortening after 0.5 s more."""
        from ompl import geometric as og

        wall0, cpu0 = time.perf_counter(), time.thread_time()
        self.plan_count += 1
        n = self.n_arms
        moving = [a for a in range(n) if targets[a] is not None]
        self.world.set_bases(
            0, np.stack([base_link_origin(s) for s in arms]), np.stack([s.base_quat for s in arms])
        )
        start = np.stack([s.q for s in arms])
        goal = start.copy()
        ok = bool(moving)
        for a in moving:
            g = self._goal(arms[a], targets[a], goal, a)
            if g is None:
                ok = False
                break
            goal[a] = g
        solved = None
        if ok:
            space, ss = joint_space_setup(len(moving))

            def to_q(s) -> np.ndarray:
                q = start.copy()
                for j, a in enumerate(moving):
                    q[a] = [s[7 * j + k] for k in range(7)]
                return q

            ss.setStateValidityChecker(lambda s: self._valid(to_q(s)))
            space.setup()
            # Check segments every ~0.02 rad of joint-space distance.
            ss.getSpaceInformation().setStateValidityCheckingResolution(0.02 / space.getMaximumExtent())
            s0, s1 = space.allocState(), space.allocState()
            for j, a in enumerate(moving):
                for k in range(7):
                    s0[7 * j + k] = float(start[a, k])
                    s1[7 * j + k] = float(goal[a, k])
            ss.setStartAndGoalStates(s0, s1)
            ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
            solved = ss.solve(cpu_time_limit(self.time_limit))
            ok = bool(solved) and str(solved) == "Exact solution"
        if ok:
            ss.simplifySolution(cpu_time_limit(_SIMPLIFY_S))
            path = ss.getSolutionPath()
            pts = np.array([to_q(path.getState(i)) for i in range(path.getStateCount())])
            # Densify so that consecutive points are at most MAX_DELTA_Q apart on every joint.
            dense_arr = densify(pts)
            for a in moving:
                self.paths[a], self.cursors[a] = dense_arr[:, a], 0
        else:
            for a in moving:
                self.paths[a], self.cursors[a] = None, 0
        self.last_plan_ok = ok
        self.last_plan_s = time.thread_time() - cpu0
        self.last_plan_wall_s = time.perf_counter() - wall0
        return ok

    def act(self, arms: Sequence[ArmState], targets: Sequence) -> list[np.ndarray]:
        """Per arm a dq (7,) along its planned path; zeros where the target is None or no path exists.

        Arms whose target differs from the one their path was planned for are planned again (together)."""
        changed: list = [None] * self.n_arms
        for a, t in enumerate(targets):
            if t is None:
                continue
            key = (tuple(np.round(t[0], 4)), tuple(np.round(t[1], 4)))
            if self._keys.get(a) != key:
                self._keys[a] = key
                changed[a] = t
        if any(t is not None for t in changed):
            self.plan(arms, changed)
        out = [np.zeros(7) for _ in arms]
        for a, t in enumerate(targets):
            path = self.paths.get(a)
            if t is None or path is None:
                continue
            q = np.asarray(arms[a].q, float)
            c = self.cursors[a]
            # Passed a waypoint when within track_tol: the arm's joints follow commands with a small lag.
            while c < len(path) - 1 and np.abs(path[c] - q).max() < self.track_tol:
                c += 1
            self.cursors[a] = c
            out[a] = scale_step((path[c] - q)[None], MAX_DELTA_Q)[0]
        return out


def _quat_of(r: np.ndarray) -> np.ndarray:
    """The quaternion (xyzw) of one rotation matrix."""
    return np.asarray(matrix_to_quat(np.asarray(r, float)[None]))[0]


def _moved(a: tuple, b: tuple, pos_tol: float, rot_tol: float) -> bool:
    """Whether target pose a (pos, quat xyzw) is more than pos_tol m or rot_tol rad from b."""
    dp = float(np.linalg.norm(np.asarray(a[0]) - np.asarray(b[0])))
    dot = abs(float(np.dot(np.asarray(a[1], float), np.asarray(b[1], float))))
    return dp > pos_tol or 2 * np.arccos(min(1.0, dot)) > rot_tol


def evaluate_rrt(
    tasks,
    progress: bool = False,
    time_limit: float = 2.0,
    charge_planning: bool = False,
    replan_pos: float = 0.01,
    replan_rot: float = 0.05,
) -> dict[str, float]:
    """Run the RRT-Connect planner on each task in the kinematic env; success plus planning (CPU) time.

    The planner plans for the target each arm has when the episode starts. When an arm's target then
    moves (tasks with a ``TargetSchedule``) by more than ``replan_pos`` m or ``replan_rot`` rad from the
    one its path was planned for, or comes to rest anywhere else than that one, the arm is planned again
    for the target where it is now. With ``charge_planning`` a plan's CPU time is charged to the episode:
    the arms it planned for stand still for ``ceil(plan_s / DT)`` steps (``target_motion.DT``) before
    they follow the new path, while the targets keep moving and the other arms keep following their
    paths; an arm's target that moves during that time is planned for when the arm may move again.
    """
    from tqdm import tqdm

    env = VecReach(1, tasks.n_arms)
    planner = RRTConnectPlanner(tasks.n_arms, time_limit)
    n, na = len(tasks), tasks.n_arms
    succ, coll, steps, plan_s, plan_ok, plans, charged = (np.zeros(n) for _ in range(7))
    pos_err = np.zeros((n, na))
    ang_err = np.zeros((n, na))
    for k in tqdm(range(n), disable=not progress, file=sys.stderr, unit="task"):
        env.set_task(0, tasks, k)
        planner.reset()
        planned_for: list = [None] * na  # the target each arm's path was planned for
        last_seen: list = [None] * na
        hold = np.zeros(na, dtype=int)  # steps each arm still stands still while its plan is charged
        while True:
            now = [
                (tasks.target_pos[k, a], tasks.target_quat[k, a])
                if np.array_equal(env.t_pos[0, a], env.t0_pos[0, a])
                and np.array_equal(env.t_rot[0, a], env.t0_rot[0, a])
                else (env.t_pos[0, a].copy(), _quat_of(env.t_rot[0, a]))
                for a in range(na)
            ]
            replan = []
            for a in range(na):
                if hold[a] > 0:
                    continue
                p = planned_for[a]
                resting = last_seen[a] is not None and not _moved(now[a], last_seen[a], 1e-9, 1e-9)
                if (
                    p is None
                    or _moved(now[a], p, replan_pos, replan_rot)
                    or (resting and _moved(now[a], p, 1e-4, 1e-3))
                ):
                    planned_for[a] = now[a]
                    replan.append(a)
            last_seen = now
            states = [
                arm_state_from_arrays(
                    env.base_pos[0, a],
                    tasks.base_quat[k, a],
                    env.q[0, a],
                    env.ee_pos[0, a],
                    env.ee_rot[0, a],
                    env.links[0, a],
                )
                for a in range(na)
            ]
            count = planner.plan_count
            dq = np.stack(planner.act(states, planned_for))
            if planner.plan_count > count:
                plans[k] += 1
                plan_s[k] += planner.last_plan_s
                if env.steps[0] == 0:
                    plan_ok[k] = planner.last_plan_ok
                if charge_planning:
                    cost = int(np.ceil(planner.last_plan_s / DT))
                    hold[replan] = cost
                    charged[k] += cost
            dq[hold > 0] = 0.0
            hold = np.maximum(hold - 1, 0)
            _, _, done, info = env.step(dq[None])
            if done[0]:
                break
        succ[k], coll[k], steps[k] = info["success"][0], info["collision"][0], env.steps[0]
        pos_err[k], ang_err[k] = env.dist[0], env.ang[0]
    env.close()
    planner.close()
    return {
        "controller": "rrt_connect" + ("_replanning" if charge_planning else ""),
        **outcome_metrics(n, na, succ, coll, pos_err, ang_err, steps),
        "plan_success_rate": float(plan_ok.mean()),
        "mean_plans_per_episode": float(plans.mean()),
        "mean_planning_time_s": float(plan_s.mean()),
        "median_planning_time_s": float(np.median(plan_s)),
        "planning_charged_to_episode": bool(charge_planning),
        "mean_charged_steps": float(charged.mean()),
        "inference_ms_per_arm_step": float(1000 * plan_s.sum() / max(steps.sum() * na, 1)),
    }

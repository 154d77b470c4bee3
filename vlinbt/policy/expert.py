"""Closed-loop IK experts: the teacher of the reach actor's behaviour cloning and DAgger, and a baseline.

``ResolvingIKExpert`` re-solves IK every tick: a damped-least-squares solve seeded at the current joints
(so its answer is the nearby branch, a function of the state), compared with the goal it held last tick;
it keeps whichever converged solution is nearer the current joints, with random-restart and
task-goal fallbacks when neither converges, and steps toward it by at most MAX_DELTA_Q on the largest
joint (a straight line in joint space).

``CollisionAwareExpert`` wraps it for whole episodes and is the teacher for behaviour cloning and DAgger
relabelling: jointly collision-free goal branches, a straight-line collision lookahead with retract/hold
fallbacks, and an OMPL RRT-Connect detour when the arms deadlock (see its docstring).

Both work in each arm's base frame on batches of arms.
"""

from __future__ import annotations

import time

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.joint_paths import plan_joint_path, scale_step
from vlinbt.sim.panda import HOME_Q, JOINT_LOWER, JOINT_UPPER, MAX_DELTA_Q

__all__ = ["CollisionAwareExpert", "tucked", "ResolvingIKExpert"]


class ResolvingIKExpert:
    """State-conditioned IK teacher for a batch of arms (rows), with one goal memory per row."""

    def __init__(
        self,
        rows: int,
        *,
        iters: int = 12,
        pos_tol: float = 1e-3,
        rot_tol: float = 1e-2,
        restarts: int = 8,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.iters, self.pos_tol, self.rot_tol, self.restarts = iters, pos_tol, rot_tol, restarts
        self.goal = np.zeros((rows, 7))
        self.has_goal = np.zeros(rows, dtype=bool)
        # Rows whose goal was chosen for a reason the local solve cannot see (a collision-free branch):
        # they keep refining that goal instead of switching to the nearest branch.
        self.locked = np.zeros(rows, dtype=bool)
        self.rng = rng or np.random.default_rng(0)

    def reset(self, rows: np.ndarray | slice, fallback: np.ndarray | None = None) -> None:
        """Forget the goals of some rows; ``fallback`` (len(rows), 7) seeds them (e.g. a task's target q)."""
        self.locked[rows] = False
        if fallback is None:
            self.has_goal[rows] = False
        else:
            self.goal[rows] = fallback
            self.has_goal[rows] = True

    def _converged(self, ep: np.ndarray, er: np.ndarray) -> np.ndarray:
        return (ep < self.pos_tol) & (er < self.rot_tol)

    def goals(self, q: np.ndarray, p_t: np.ndarray, r_t: np.ndarray) -> np.ndarray:
        """Update and return the goal joints of every row (inputs in the base frame)."""
        b = q.shape[0]
        qa, epa, era = kin.solve_ik(p_t, r_t, q, iters=self.iters, null_gain=0.0)
        ok_a = self._converged(epa, era)
        # Refine the remembered goal toward the (possibly moved) target.
        qb, epb, erb = kin.solve_ik(
            p_t, r_t, np.where(self.has_goal[:, None], self.goal, q), iters=4, null_gain=0.0
        )
        ok_b = self._converged(epb, erb) & self.has_goal
        da = np.abs(qa - q).sum(axis=1)
        db = np.abs(qb - q).sum(axis=1)
        take_a = ok_a & (~ok_b | ((da < db - 0.05) & ~self.locked))
        goal = np.where(take_a[:, None], qa, qb)
        lost = ~ok_a & ~ok_b
        self.locked &= ~take_a & ~lost
        if np.any(lost):
            idx = np.flatnonzero(lost)
            goal[idx] = self._restart(q[idx], p_t[idx], r_t[idx], qb[idx], ok_b[idx] | self.has_goal[idx])
        self.goal[:] = goal
        self.has_goal[:] = True
        return goal[:b]

    def _restart(self, q, p_t, r_t, keep, has) -> np.ndarray:
        """Random restarts for rows with no converged goal: the converged solution nearest q wins."""
        n = q.shape[0]
        seeds = np.concatenate(
            [q[None], self.rng.uniform(JOINT_LOWER, JOINT_UPPER, (self.restarts, n, 7))], axis=0
        )
        s = seeds.reshape(-1, 7)
        qs, ep, er = kin.solve_ik(
            np.tile(p_t, (self.restarts + 1, 1)),
            np.tile(r_t, (self.restarts + 1, 1, 1)),
            s,
            iters=60,
            null_gain=0.0,
        )
        ok = self._converged(ep, er).reshape(self.restarts + 1, n)
        cost = np.abs(qs.reshape(self.restarts + 1, n, 7) - q[None]).sum(axis=2) + np.where(ok, 0.0, 1e6)
        best = np.argmin(cost, axis=0)
        out = qs.reshape(self.restarts + 1, n, 7)[best, np.arange(n)]
        none = ~ok.any(axis=0)
        # Nothing converged: keep the old goal if there was one, else the best-effort solve.
        out[none & has] = keep[none & has]
        return out

    def act(self, q: np.ndarray, p_t: np.ndarray, r_t: np.ndarray) -> np.ndarray:
        """Joint steps (rows, 7) toward each row's goal, at most MAX_DELTA_Q per joint."""
        return scale_step(self.goals(q, p_t, r_t) - q)


# Lookahead distances (in MAX_DELTA_Q steps) at which a candidate motion is checked for collisions.
LOOKAHEAD_STEPS = (1, 3, 6, 10)
# Preference order of per-arm motion modes: D = straight to the IK goal, R = retract to a tucked pose
# (keeping the base yaw), H = hold still. The first combination whose lookahead is collision-free wins;
# holding everything (always free: the current state is) comes last, so the expert never steers into a
# collision it has seen coming.
_MODES_1 = ("D", "R", "H")
_MODES_2 = ("DD", "DR", "RD", "DH", "HD", "RR", "RH", "HR", "HH")
# Ticks in a row without the all-straight combination before the expert plans a detour with RRT-Connect.
STUCK_TICKS = 4
# Ticks to wait after a failed plan before trying again.
PLAN_COOLDOWN = 15
# A plan is dropped when the arms are this far (rad, any joint) from its next waypoint (someone else is
# driving, e.g. the student during DAgger) or when its end is this far from the current goals.
PLAN_DEVIATION = 0.15
# IK restarts per arm when looking for a jointly collision-free pair of goal configurations.
GOAL_RESTARTS = 24
# Who gets the right of way when only one arm can go straight (``CollisionAwareExpert._first_arm``).
YIELD_RULES = ("index", "farther", "nearer")


def tucked(q: np.ndarray) -> np.ndarray:
    """A retract pose: HOME-like shoulder/elbow/wrist, the current base yaw (joint 1) and flange yaw."""
    out = np.tile(HOME_Q, (q.shape[0], 1))
    out[:, 0] = q[:, 0]
    out[:, 6] = q[:, 6]
    return out


class CollisionAwareExpert:
    """The demonstrator: ``ResolvingIKExpert`` goals, made jointly collision-free, plus a collision
    lookahead and an RRT-Connect detour on a ``VecReach``.

    Each tick, for every episode:

    1. the goal configurations of all its arms — the env's ``GoalTracker`` goals, the IK solutions the
       student's observation shows (``env_goals=False``: its own ``ResolvingIKExpert``'s) — are
       checked together (self, arm-arm, desk); when they
       collide, IK restarts give other branches and the nearest collision-free combination becomes the
       goal (and stays, refined, while it converges);
    2. an episode following a detour plan steps along it;
    3. otherwise it tries per-arm mode combinations (straight to goal, retract, hold) and takes the first
       whose next ``LOOKAHEAD_STEPS`` along the straight joint line stay collision-free;
    4. an episode that has not been able to go straight for ``STUCK_TICKS`` ticks (deadlock: one arm parked
       in the other's way, or the straight line runs through the desk or the arm itself) plans a joint
       path to the goals with OMPL RRT-Connect (``vlinbt.policy.joint_paths.plan_joint_path``: at most
       ``plan_time`` s, or ``plan_iterations`` iterations when given) and follows it.

    All checks run in the env's own PyBullet world, restored afterwards. Decisions are re-made from the
    current state, except that a detour plan is followed while the arms stay on it.
    """

    def __init__(
        self,
        n_envs: int,
        n_arms: int,
        *,
        plan_time: float = 0.5,
        plan_iterations: int | None = None,
        plan: bool = True,
        env_goals: bool = True,
        repair: bool = True,
        yield_rule: str = "index",
        modes: tuple[str, ...] | None = None,
        **kw,
    ) -> None:
        if yield_rule not in YIELD_RULES:
            raise ValueError(f"yield_rule {yield_rule!r}: expected one of {', '.join(YIELD_RULES)}")
        self.n_envs, self.n_arms = n_envs, n_arms
        self.env_goals, self.repair, self.yield_rule = env_goals, repair, yield_rule
        # more than two arms: all straight, all retract or all hold (the pairwise table does not scale)
        default = {1: _MODES_1, 2: _MODES_2}.get(n_arms, ("D" * n_arms, "R" * n_arms, "H" * n_arms))
        self.modes = tuple(modes) if modes else default
        if any(len(m) != n_arms or set(m) - set("DRH") for m in self.modes) or "H" * n_arms not in self.modes:
            raise ValueError(f"modes {self.modes}: combinations of D/R/H, one letter per arm, with all-H")
        self.ik = ResolvingIKExpert(n_envs * n_arms, **kw)
        self.plan_time, self.plan_iterations, self.plan_enabled = plan_time, plan_iterations, plan
        self.paths: list[np.ndarray | None] = [None] * n_envs
        self.cursor = np.zeros(n_envs, dtype=int)
        self.blocked = np.zeros(n_envs, dtype=int)
        self.cooldown = np.zeros(n_envs, dtype=int)
        self.stats = {"plans": 0, "plan_failures": 0, "goal_repairs": 0, "plan_s": 0.0}

    def reset(self, envs: np.ndarray, fallback: np.ndarray | None = None) -> None:
        """Forget the goals of some episodes (``fallback`` (len(envs), n_arms, 7) seeds them)."""
        envs = np.asarray(envs)
        rows = (envs[:, None] * self.n_arms + np.arange(self.n_arms)[None]).ravel()
        self.ik.reset(rows, None if fallback is None else np.asarray(fallback).reshape(-1, 7))
        for i in envs:
            self.paths[int(i)] = None
        self.cursor[envs] = 0
        self.blocked[envs] = 0
        self.cooldown[envs] = 0

    # -------------------------------------------------------------------------------------- helpers
    @staticmethod
    def _hit(env, i: int, q: np.ndarray) -> bool:
        for a in range(q.shape[0]):
            env.world.set_q(i, a, q[a])
        return bool(env.world.collisions([i])[i].any())

    def _free_goals(self, env, i: int, goal: np.ndarray, p_t: np.ndarray, r_t: np.ndarray) -> bool:
        """Replace episode i's goals by the nearest jointly collision-free IK branches; True if found."""
        n = self.n_arms
        q = env.q[i]
        cands = []
        for a in range(n):
            seeds = np.concatenate(
                [q[a][None], self.ik.rng.uniform(JOINT_LOWER, JOINT_UPPER, (GOAL_RESTARTS, 7))]
            )
            qs, ep, er = kin.solve_ik(
                np.tile(p_t[a], (len(seeds), 1)),
                np.tile(r_t[a], (len(seeds), 1, 1)),
                seeds,
                iters=60,
                null_gain=0.0,
            )
            ok = self.ik._converged(ep, er)
            c = np.concatenate([goal[a][None], qs[ok]])
            cost = np.abs(c - q[a]).sum(axis=1)
            cands.append((c[np.argsort(cost)], np.sort(cost)))
        # Combinations in order of total joint distance (arms' candidate lists are short).
        grids = np.meshgrid(*[np.arange(len(c[0])) for c in cands], indexing="ij")
        combos = np.stack([g.ravel() for g in grids], axis=1)
        total = sum(cands[a][1][combos[:, a]] for a in range(n))
        for idx in combos[np.argsort(total)][1:41]:  # [0] is the current (colliding) goal set
            trial = np.stack([cands[a][0][idx[a]] for a in range(n)])
            if not self._hit(env, i, trial):
                rows = i * n + np.arange(n)
                self.ik.goal[rows] = trial
                self.ik.locked[rows] = True
                goal[:] = trial
                return True
        return False

    def _plan(self, env, i: int, goal: np.ndarray) -> bool:
        t0 = time.perf_counter()
        path = plan_joint_path(
            env.world, i, env.q[i].copy(), goal.copy(), self.plan_time, max_iterations=self.plan_iterations
        )
        self.stats["plan_s"] += time.perf_counter() - t0
        self.stats["plans"] += 1
        if path is None:
            self.stats["plan_failures"] += 1
            self.cooldown[i] = PLAN_COOLDOWN
            return False
        self.paths[i], self.cursor[i] = path, 0
        return True

    def _follow(self, i: int, q: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """The step along episode i's plan, or None (and the plan dropped) when it no longer applies."""
        path = self.paths[i]
        c = int(self.cursor[i])
        while c < len(path) - 1 and np.abs(path[c] - q).max() < 1e-3:
            c += 1
        self.cursor[i] = c
        done = c == len(path) - 1 and np.abs(path[c] - q).max() < 1e-3
        if (
            done
            or np.abs(path[c] - q).max() > PLAN_DEVIATION + MAX_DELTA_Q
            or np.abs(path[-1] - goal).max() > PLAN_DEVIATION
        ):
            self.paths[i] = None
            return None
        return scale_step(path[c] - q)

    # ------------------------------------------------------------------------------------------ act
    def _base_goals(self, env, q: np.ndarray, p_t: np.ndarray, r_t: np.ndarray) -> np.ndarray:
        """The goals before repair: the env's own ``GoalTracker`` goals (what the student's observation
        shows), except rows holding a repaired branch, which keep refining it."""
        if not self.env_goals:
            return self.ik.goals(q, p_t, r_t)
        goal = env.goals.goal.copy()
        locked = np.flatnonzero(self.ik.locked)
        if len(locked):
            g, ep, er = kin.solve_ik(p_t[locked], r_t[locked], self.ik.goal[locked], iters=4, null_gain=0.0)
            conv = self.ik._converged(ep, er)
            goal[locked[conv]] = g[conv]
            self.ik.goal[locked[conv]] = g[conv]
            self.ik.locked[locked[~conv]] = False  # the target moved off this branch: back to the tracker
        return goal

    def act(self, env) -> np.ndarray:
        """Joint steps (n_envs, n_arms, 7) for the env's current state."""
        e, n = self.n_envs, self.n_arms
        q = env.q.reshape(-1, 7)
        p_t, r_t = env.targets_in_base()
        goal = self._base_goals(env, q, p_t, r_t).reshape(e, n, 7)
        qe = env.q
        p_t, r_t = p_t.reshape(e, n, 3), r_t.reshape(e, n, 3, 3)
        out = np.zeros_like(qe)
        # 1. jointly collision-free goals
        for i in range(e) if self.repair else ():
            if self._hit(env, i, goal[i]) and self._free_goals(env, i, goal[i], p_t[i], r_t[i]):
                self.stats["goal_repairs"] += 1
        # 2. detour plans
        on_plan = np.zeros(e, dtype=bool)
        for i in range(e):
            if self.paths[i] is not None:
                step = self._follow(i, qe[i], goal[i])
                if step is not None:
                    out[i], on_plan[i] = step, True
        # 3. mode lookahead
        direction = {"D": goal - qe, "R": tucked(q).reshape(e, n, 7) - qe, "H": np.zeros_like(qe)}
        combos = self.modes
        first = self._first_arm(goal, qe)  # (e,) the arm whose mode is the combination's first letter
        order = np.where(first[:, None] == 0, np.arange(n)[None], np.arange(n)[None, ::-1])
        chosen = np.full(e, -1)
        chosen[on_plan] = len(combos)
        for ci, combo in enumerate(combos):
            todo = np.flatnonzero(chosen < 0)
            if len(todo) == 0:
                break
            if set(combo) == {"H"}:
                chosen[todo] = ci  # the current state is collision-free (else the episode has ended)
                break
            d = self._combo_steps(direction, combo, order)
            free = np.ones(e, dtype=bool)
            for k in LOOKAHEAD_STEPS:
                look = np.clip(qe + scale_step(d, MAX_DELTA_Q * k), JOINT_LOWER, JOINT_UPPER)
                for i in todo:
                    for a in range(n):
                        env.world.set_q(i, a, look[i, a])
                free &= ~env.world.collisions(todo).any(axis=1)
            chosen[todo[free[todo]]] = ci
        chosen[chosen < 0] = len(combos) - 1
        # 4. deadlock: plan a detour
        moving = np.abs(goal - qe).max(axis=2).max(axis=1) > 1e-3
        self.blocked = np.where(moving & (chosen > 0) & ~on_plan, self.blocked + 1, 0)
        self.cooldown = np.maximum(self.cooldown - 1, 0)
        if self.plan_enabled:
            for i in np.flatnonzero((self.blocked >= STUCK_TICKS) & (self.cooldown == 0)):
                if self._plan(env, i, goal[i]):
                    step = self._follow(i, qe[i], goal[i])
                    if step is not None:
                        out[i], chosen[i] = step, len(combos)
                self.blocked[i] = 0
        # Restore the world to the env's state (the env's next step sets it anyway; keep it consistent).
        for i in range(e):
            for a in range(n):
                env.world.set_q(i, a, qe[i, a])
        for ci, combo in enumerate(combos):
            sel = chosen == ci
            if sel.any():
                out[sel] = scale_step(self._combo_steps(direction, combo, order)[sel])
        return out

    def _first_arm(self, goal: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Per episode, the arm that gets the first letter of each mode combination (the right of way).

        ``index``: arm 0 (a policy shared by both arms cannot see which arm that is).
        ``farther`` / ``nearer``: the arm with the larger / smaller remaining joint distance to its goal,
        which both arms can evaluate from what they observe (their own and the other's straight line).
        """
        e = goal.shape[0]
        if self.n_arms != 2 or self.yield_rule == "index":
            return np.zeros(e, dtype=int)
        far = np.abs(goal - q).max(axis=2)  # (e, 2)
        return np.argmax(far, axis=1) if self.yield_rule == "farther" else np.argmin(far, axis=1)

    @staticmethod
    def _combo_steps(direction: dict, combo: str, order: np.ndarray) -> np.ndarray:
        """(e, n, 7) directions when arm ``order[i, k]`` takes mode ``combo[k]`` in episode i."""
        e, n = order.shape
        out = np.empty(direction["D"].shape)
        rows = np.arange(e)
        for k, m in enumerate(combo):
            out[rows, order[:, k]] = direction[m][rows, order[:, k]]
        return out

"""Rollout collection for the RL recipe: ``RolloutCollector`` steps batches of WsReach episodes with the
current residual actor and returns per-arm transitions.

One collector owns a dual-arm and a single-arm ``VecReach`` (capsule collision checks by default,
``TrainConfig.collisions``) and draws every new episode from the run's task pool (``task_pool``: static
tasks, and tasks whose targets move as in the dynamic split), or, with probability ``hard_frac``, replays
a hard task: one that an earlier episode of this collector failed (collision or overtime) or passed
within ``hard_margin`` of contact. The actor is the residual actor (``NetConfig.residual``): ``None``
weights are the zero residual, so the first episodes execute the analytic prior (the straight joint line
to the ``GoalTracker`` goal) with the actor's initial exploration noise. With the BC/DAgger option
(``sac.bc_weight`` > 0) every state also carries the collision-aware expert's action, and a share of the
episodes (``expert_frac_*``) is executed by the expert.

Before its first episode a collector searches the IK goals of every start of its task pool, 16 starts
to a batch (``prime``; ``VecReach.set_tasks`` gives each start its lone search's numbers), so that
episodes then start from the env's start cache instead of a branch search each.

The interface is what a pool of collectors (local processes in ``train``, Ray actors elsewhere) calls:
``set_actor(state)`` then ``collect(n_steps)``; the same config, seed and index give the same rollouts.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from vlinbt.policy.dataset import Tasks, generate, load_tasks, save_tasks
from vlinbt.policy.env import VecReach
from vlinbt.policy.features import FRAME_DIM, HISTORY
from vlinbt.policy.model import Actor, zero_departures
from vlinbt.policy.target_motion import draw_schedules
from vlinbt.policy.task_sampler import WsReachConfig
from vlinbt.policy.train_config import TrainConfig, config_from_dict
from vlinbt.sim.panda import MAX_DELTA_Q

__all__ = ["RolloutCollector", "task_pool", "TRANSITION_KEYS", "EPISODE_KEYS"]

TRANSITION_KEYS = ("obs", "next", "act", "expert", "rew", "done")
"""Per-arm transition arrays ``collect`` returns (obs (N, HISTORY, FRAME_DIM), next (N, FRAME_DIM), act
and expert (N, 7) normalised actions, rew (N,), done (N,) 1.0 at success or collision)."""
EPISODE_KEYS = ("ep_success", "ep_collision", "ep_arms", "ep_dynamic", "ep_hard", "ep_steps")
"""One entry per episode that ended during ``collect``."""
_PRIME_BATCH = 16  # episode starts searched together when priming (more: the IK's arrays outgrow the caches)


def _pool_path(cfg: TrainConfig) -> Path:
    return Path(cfg.run_dir) / f"task_pool_seed{cfg.seed}_{cfg.static_pool}_{cfg.dynamic_pool}.npz"


def task_pool(cfg: TrainConfig) -> tuple[Tasks, Tasks | None]:
    """(static, dynamic) dual-arm training tasks of the run: ``generate`` split ``train`` from the run's
    seed (never the val/test/dynamic splits), the last ``dynamic_pool`` of them given target schedules.
    Written once to RUN_DIR and read back by every collector."""
    path = _pool_path(cfg)
    n = cfg.static_pool + cfg.dynamic_pool
    if path.is_file():
        allt = load_tasks(path)
    else:
        tcfg = WsReachConfig(**{**asdict(cfg.tasks), "n_arms": 2})
        allt = generate(tcfg, n, cfg.seed, "train", workers=1)
        if cfg.dynamic_pool:
            dyn = allt.subset(slice(cfg.static_pool, n))
            rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 24, 1]))
            sched = draw_schedules(
                dyn.base_pos, dyn.base_quat, dyn.q_start, dyn.q_target, dyn.target_pos, dyn.target_quat, rng
            )
            # one file: static rows get "no move" schedules (move_start -1)
            full = {k: np.concatenate([np.full_like(v[:1], -1 if k in ("move_start", "move_end") else 0)
                                       .repeat(cfg.static_pool, 0), v]) for k, v in sched.arrays().items()
                    if k != "crossing"}  # fmt: skip
            full["crossing"] = np.concatenate([np.zeros(cfg.static_pool, bool), sched.crossing])
            allt.schedule = type(sched)(**full)
        tmp = path.with_suffix(".tmp.npz")
        save_tasks(allt, tmp)
        tmp.replace(path)
    static = allt.subset(slice(0, cfg.static_pool))
    static.schedule = None
    dynamic = allt.subset(slice(cfg.static_pool, n)) if cfg.dynamic_pool else None
    return static, dynamic


class _Group:
    """One VecReach of ``n_arms`` arms and where each of its episodes came from."""

    def __init__(self, n_envs: int, n_arms: int, cfg: TrainConfig) -> None:
        self.n_arms = n_arms
        # every start is a task of the run's pool: each is searched for its IK goals once
        pool = cfg.static_pool + cfg.dynamic_pool
        self.env = VecReach(n_envs, n_arms, cfg.reach, collisions=cfg.collisions, start_cache=pool)
        self.source = [("static", 0)] * n_envs
        self.hard = np.zeros(n_envs, bool)
        self.by_expert = np.zeros(n_envs, bool)
        self.min_gap = np.full(n_envs, np.inf)
        self.expert = None
        if cfg.sac.bc_weight > 0:
            from vlinbt.policy.expert import CollisionAwareExpert

            self.expert = CollisionAwareExpert(n_envs, n_arms, **cfg.expert)


class RolloutCollector:
    """Steps ``dual_envs`` dual-arm and ``single_envs`` single-arm episodes with the current actor."""

    def __init__(self, config: dict, seed: int, index: int, prime: bool = True) -> None:
        """``prime``: search the episode starts of the whole task pool first, in batches (each start's
        numbers are the ones a lone search gives: ``VecReach.set_tasks``), so that every episode then
        starts from the start cache; ``prime_s`` is what that took (process CPU seconds)."""
        torch.set_num_threads(1)
        self.cfg = config_from_dict(dict(config), "RolloutCollector config")
        self.seed, self.index = int(seed), int(index)
        self.rng = np.random.default_rng(np.random.SeedSequence([self.seed, 24, 100 + self.index]))
        self.torch_gen = torch.Generator().manual_seed(int(self.rng.integers(1 << 62)))
        self.static, self.dynamic = task_pool(self.cfg)
        self.static1 = self.static.arms(1)
        self.dynamic1 = None if self.dynamic is None else self.dynamic.arms(1)
        self.hard: dict[int, deque] = {
            2: deque(maxlen=self.cfg.hard_keep),
            1: deque(maxlen=self.cfg.hard_keep),
        }
        torch.manual_seed(int(self.rng.integers(1 << 62)))
        self.actor = Actor(self.cfg.net)
        zero_departures(self.actor)
        self._zero = {k: v.clone() for k, v in self.actor.state_dict().items()}
        self.actor.eval()
        self.t0 = time.time()
        self.groups = [
            _Group(e, n, self.cfg) for n, e in ((2, self.cfg.dual_envs), (1, self.cfg.single_envs)) if e > 0
        ]
        c0 = time.process_time()
        for g in self.groups if prime else ():
            for tasks in (self._pool(g.n_arms, "static"), self._pool(g.n_arms, "dynamic")):
                step = min(g.env.n_envs, _PRIME_BATCH)
                for s in range(0, 0 if tasks is None else len(tasks), step):
                    ks = np.arange(s, min(s + step, len(tasks)))
                    g.env.set_tasks(np.arange(len(ks)), tasks, ks)
        self.prime_s = time.process_time() - c0
        for g in self.groups:
            g.env.starts_reused = 0
            for i in range(g.env.n_envs):
                self._new_episode(g, i)

    def _pool(self, n_arms: int, kind: str) -> Tasks | None:
        """The run's static or dynamic tasks with ``n_arms`` arms (None: no dynamic pool)."""
        return {("static", 2): self.static, ("dynamic", 2): self.dynamic, ("static", 1): self.static1,
                ("dynamic", 1): self.dynamic1}[(kind, n_arms)]  # fmt: skip

    def set_actor(self, state: dict[str, np.ndarray] | None) -> None:
        """Load actor weights (numpy arrays keyed as the Actor's state dict); None: the zero residual."""
        if state is None:
            self.actor.load_state_dict(self._zero)
        else:
            self.actor.load_state_dict({k: torch.as_tensor(np.asarray(v)) for k, v in state.items()})

    def _expert_share(self) -> float:
        c = self.cfg
        frac = min(1.0, (time.time() - self.t0) / 60.0 / max(c.expert_decay_min, 1e-6))
        return c.expert_frac_start + (c.expert_frac_end - c.expert_frac_start) * frac

    def _new_episode(self, g: _Group, i: int) -> None:
        c, n = self.cfg, g.n_arms
        hard = self.hard[n]
        if hard and self.rng.uniform() < c.hard_frac:
            src = hard[int(self.rng.integers(len(hard)))]
            g.hard[i] = True
        else:
            dyn = self.dynamic is not None and self.rng.uniform() < c.dynamic_frac
            pool = self.dynamic if dyn else self.static
            src = ("dynamic" if dyn else "static", int(self.rng.integers(len(pool))))
            g.hard[i] = False
        g.env.set_task(i, self._pool(n, src[0]), src[1])
        g.source[i] = src
        g.min_gap[i] = np.inf
        g.by_expert[i] = g.expert is not None and self.rng.uniform() < self._expert_share()
        if g.expert is not None:
            g.expert.reset(np.array([i]))

    @torch.no_grad()
    def _actions(self, g: _Group, obs: np.ndarray) -> np.ndarray:
        x = torch.from_numpy(obs.reshape(-1, HISTORY, FRAME_DIM))
        mu, log_std = self.actor(x)
        u = mu + log_std.exp() * torch.randn(mu.shape, generator=self.torch_gen)
        return torch.tanh(u).numpy().astype(float).reshape(g.env.n_envs, g.n_arms, 7)

    def collect(self, n_steps: int) -> dict[str, np.ndarray]:
        """Step every episode until at least ``n_steps`` env steps (one episode's step, all its arms)
        have run; returns the per-arm transitions (``TRANSITION_KEYS``), the finished episodes
        (``EPISODE_KEYS``) and ``env_steps`` (int array of shape ())."""
        out: dict[str, list[np.ndarray]] = {k: [] for k in TRANSITION_KEYS + EPISODE_KEYS}
        steps = 0
        while steps < n_steps:
            for g in self.groups:
                env, n = g.env, g.n_arms
                obs = env.obs()
                a = self._actions(g, obs)
                a_exp = a
                if g.expert is not None:
                    a_exp = np.clip(g.expert.act(env) / MAX_DELTA_Q, -1.0, 1.0)
                    a = np.where(g.by_expert[:, None, None], a_exp, a)
                nobs, r, done, info = env.step(a * MAX_DELTA_Q)
                g.min_gap = np.minimum(g.min_gap, env.clearance.min(axis=1))
                steps += env.n_envs
                out["obs"].append(obs.reshape(-1, HISTORY, FRAME_DIM))
                out["next"].append(nobs[:, :, -1].reshape(-1, FRAME_DIM))
                out["act"].append(a.reshape(-1, 7).astype(np.float32))
                out["expert"].append(a_exp.reshape(-1, 7).astype(np.float32))
                out["rew"].append(r.reshape(-1))
                # Overtime is a time limit, not a terminal state: bootstrap through it.
                out["done"].append(np.repeat((info["success"] | info["collision"]).astype(np.float32), n))
                fin = np.flatnonzero(done)
                for i in fin:
                    ok = bool(info["success"][i])
                    out["ep_success"].append(np.array([ok]))
                    out["ep_collision"].append(np.array([bool(info["collision"][i])]))
                    out["ep_arms"].append(np.array([n]))
                    out["ep_dynamic"].append(np.array([g.source[i][0] == "dynamic"]))
                    out["ep_hard"].append(np.array([bool(g.hard[i])]))
                    out["ep_steps"].append(np.array([int(env.steps[i])]))
                    # a replayed hard task is already remembered
                    if (not ok or g.min_gap[i] < self.cfg.hard_margin) and not g.hard[i]:
                        self.hard[n].append(g.source[i])
                    self._new_episode(g, i)
        res = {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}
        for k in ("ep_success", "ep_collision", "ep_dynamic", "ep_hard"):
            res[k] = res[k].astype(bool)
        res["env_steps"] = np.array(steps, dtype=np.int64)
        return res

    def close(self) -> None:
        for g in self.groups:
            g.env.close()

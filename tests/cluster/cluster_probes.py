"""Run functions and a collector for the Ray tests (sent to Ray's workers by value)."""

from __future__ import annotations

import os

import numpy as np

from vlinbt.policy.dataset import TEST_SPLIT_PATH, load_tasks
from vlinbt.policy.env import VecReach
from vlinbt.policy.joint_paths import scale_step


def square_or_die(task: int) -> dict:
    """The square of ``task``; task -1 kills the worker process that runs it (as a segfault or the
    out-of-memory killer would), task -2 raises."""
    if task == -1:
        os._exit(3)
    if task == -2:
        raise RuntimeError("this run raises")
    return {"task": task, "square": task * task, "error": None}


def die_once(marker: str) -> dict:
    """Kills its worker the first time (leaving ``marker`` behind), succeeds when run again."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(3)
    return {"task": marker, "square": None, "error": None}


def lost(task: int, reason: str) -> dict:
    return {"task": task, "square": None, "error": reason}


class GoalLineCollector:
    """A small real collector: ``n_envs`` WsReach episodes stepped along the goal line plus seeded noise,
    scaled by the actor state's ``gain``; ``collect`` returns the rewards and the steps taken."""

    def __init__(self, config: dict, seed: int, index: int) -> None:
        if config.get("arms", 2) not in (1, 2):
            raise ValueError(f"arms: {config['arms']}; a WsReach task has 1 or 2 arms")
        self.tasks = load_tasks(TEST_SPLIT_PATH).subset(slice(0, 16)).arms(config.get("arms", 2))
        self.env = VecReach(config.get("envs", 2), self.tasks.n_arms)
        self.rng = np.random.default_rng([seed, index])
        self.next_task = 0
        for i in range(self.env.n_envs):
            self._new_task(i)
        self.gain = 1.0

    def _new_task(self, i: int) -> None:
        self.env.set_task(i, self.tasks, self.next_task % len(self.tasks))
        self.next_task += 1

    def set_actor(self, state: dict[str, np.ndarray] | None) -> None:
        self.gain = 1.0 if state is None else float(state["gain"])

    def collect(self, n_steps: int) -> dict[str, np.ndarray]:
        env = self.env
        rewards = np.zeros((n_steps, env.n_envs, env.n_arms))
        for t in range(n_steps):
            line = scale_step(env.goals.goal.reshape(env.n_envs, env.n_arms, 7) - env.q)
            noise = self.rng.normal(0.0, 0.01, line.shape)
            _, rewards[t], done, _ = env.step(self.gain * line + noise)
            for i in np.flatnonzero(done):
                self._new_task(i)
        return {"reward": rewards, "env_steps": np.array(n_steps * env.n_envs)}

"""Evaluate a reach planner (the shipped SAC actor by default, or a baseline) on WsReach tasks.

``python -m vlinbt.policy.evaluate [--checkpoint PATH] --split test|dynamic --tasks N --arms 1|2 --json
[--baseline expert|ik|dls|goal|rrt] [--ray [ADDRESS]]`` prints the metrics below as JSON. ``--split dynamic`` runs the
shipped dynamic split, whose targets move during the episode (``vlinbt.policy.target_motion``); there
the RRT baseline replans when a target moves and its planning time is charged to the episode. Episodes run batched in one
``VecReach``; the learned actor is called on all arms of all running episodes at once (the same network
``ReachPolicy`` runs one arm-step at a time; its per-arm-step latency is timed separately).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from vlinbt.cli import emit_json
from vlinbt.cluster.session import add_ray_argument, import_ray
from vlinbt.errors import VlinbtError
from vlinbt.policy.coordination import Coordinator, CoordinatorConfig
from vlinbt.policy.dataset import (
    DYNAMIC_SPLIT_PATH,
    TEST_SPLIT_PATH,
    Tasks,
    WsReachConfig,
    generate,
    generate_dynamic,
    load_tasks,
)
from vlinbt.policy.env import ReachConfig, VecReach
from vlinbt.policy.expert import CollisionAwareExpert
from vlinbt.policy.inference import resolve_checkpoint, time_policy_steps
from vlinbt.policy.joint_paths import scale_step
from vlinbt.policy.local_controllers import DLSController, IKInterpController
from vlinbt.policy.metrics import outcome_metrics
from vlinbt.policy.model import load_actor
from vlinbt.policy.rrt_connect import evaluate_rrt
from vlinbt.sim.panda import MAX_DELTA_Q

__all__ = [
    "BatchController",
    "ActorController",
    "ExpertController",
    "LocalController",
    "GoalLineController",
    "CoordinatedLineController",
    "run_tasks",
    "split_tasks",
    "main",
]


class BatchController(Protocol):
    """Something that steers every arm of a ``VecReach`` (one row per episode slot)."""

    def reset(self, env: VecReach, envs: np.ndarray) -> None: ...

    def act(self, env: VecReach) -> np.ndarray: ...


class ActorController:
    """The learned actor, deterministic (tanh of the mean), on all arms at once."""

    def __init__(self, actor: torch.nn.Module) -> None:
        self.actor = actor

    def reset(self, env: VecReach, envs: np.ndarray) -> None:
        pass  # the history lives in the env's frames

    @torch.no_grad()
    def act(self, env: VecReach) -> np.ndarray:
        obs = torch.from_numpy(env.obs().reshape((-1,) + env.obs().shape[2:]))
        a = self.actor.mean_action(obs).numpy().astype(float)
        return a.reshape(env.n_envs, env.n_arms, 7) * MAX_DELTA_Q


class ExpertController:
    """The collision-aware IK demonstrator (uses no privileged task information)."""

    def __init__(self, n_envs: int, n_arms: int) -> None:
        self.expert = CollisionAwareExpert(n_envs, n_arms)

    def reset(self, env: VecReach, envs: np.ndarray) -> None:
        self.expert.reset(envs)

    def act(self, env: VecReach) -> np.ndarray:
        return self.expert.act(env)


class GoalLineController:
    """The straight joint line to each arm's ``GoalTracker`` goal, the one the observation shows (its
    branch chosen clear of the desk, the arm itself and the other arm): what a residual actor does with
    a zero output, and the analytic baseline a learned actor has to beat."""

    def reset(self, env: VecReach, envs: np.ndarray) -> None:
        """Nothing to forget: the env's tracker solves a new episode's goals itself."""

    def act(self, env: VecReach) -> np.ndarray:
        return scale_step(env.goals.goal.reshape(env.n_envs, env.n_arms, 7) - env.q)


class CoordinatedLineController(GoalLineController):
    """The goal line with the two arms' look-ahead (``vlinbt.policy.coordination.Coordinator``): where
    both arms move and their lines would meet, one waits or backs off; an arm that waited or resumes has
    its goal solved afresh against the other arm as it is then. Two-arm tasks only."""

    def __init__(self, n_envs: int, n_arms: int, cfg: CoordinatorConfig | None = None) -> None:
        if n_arms != 2:
            raise VlinbtError(f"the coordinated baseline needs two arms, got {n_arms}")
        self.cfg = cfg
        self.coordinator: Coordinator | None = None

    def reset(self, env: VecReach, envs: np.ndarray) -> None:
        if self.coordinator is None:  # the env's line checker decides what the capsules flag
            self.coordinator = Coordinator(self.cfg, checker=env.goals.checker)
        if self.coordinator.waited is not None:
            self.coordinator.waited[envs] = 0

    def act(self, env: VecReach) -> np.ndarray:
        stuck = self.coordinator.stuck()
        if stuck.any():
            env.goals.reset(np.flatnonzero(stuck.ravel()))  # solved afresh at the env's next step
        return self.coordinator.step(env.q, env.goals.goal.reshape(env.n_envs, 2, 7), env.base_mat)


class LocalController:
    """The analytic baselines: ``dls`` (damped least squares) or ``ik`` (IK once, then interpolate)."""

    def __init__(self, n_envs: int, n_arms: int, kind: str) -> None:
        self.kind = kind
        self.ctl = DLSController() if kind == "dls" else IKInterpController(n_envs * n_arms)

    def reset(self, env: VecReach, envs: np.ndarray) -> None:
        if self.kind == "ik":
            rows = (envs[:, None] * env.n_arms + np.arange(env.n_arms)[None]).ravel()
            self.ctl.reset(rows)

    def act(self, env: VecReach) -> np.ndarray:
        p, r = env.targets_in_base()
        return self.ctl.act(env.q.reshape(-1, 7), p, r).reshape(env.n_envs, env.n_arms, 7)


def run_tasks(
    tasks: Tasks,
    make_controller: Callable[[int, int], BatchController],
    n_envs: int = 64,
    cfg: ReachConfig | None = None,
    progress: bool = False,
    settle_steps: int = 30,
    collisions: str = "mesh",
    outcomes: dict[str, np.ndarray] | None = None,
) -> dict[str, float]:
    """Run every task once; returns success/collision rates, final errors and mean episode length
    (and fills ``outcomes``, when given, with the per-task arrays they are computed from).

    An episode succeeds the first step all arms are within tolerance (the paper's rule), which is
    usually at the tolerance boundary; to measure how precisely a controller converges, successful
    episodes keep running for ``settle_steps`` more steps and the errors are read after that.
    ``collisions="capsule"`` runs the training env's capsule checks instead of the meshes (benchmarks).
    """
    n = len(tasks)
    e = min(n_envs, n)
    env = VecReach(e, tasks.n_arms, cfg, collisions=collisions)  # mesh: the ground truth
    ctl = make_controller(e, tasks.n_arms)
    slot_task = np.arange(e)
    env.set_tasks(slot_task, tasks, slot_task)  # the first starts' branch searches in one batch
    nxt = e
    ctl.reset(env, np.arange(e))
    succ = np.zeros(n, bool)
    coll = np.zeros(n, bool)
    steps = np.zeros(n)
    pos_err = np.zeros((n, tasks.n_arms))
    ang_err = np.zeros((n, tasks.n_arms))
    act_time, act_calls = 0.0, 0
    from tqdm import tqdm

    bar = tqdm(total=n, disable=not progress, file=sys.stderr, unit="task")
    active = np.ones(e, bool)
    settle = np.full(e, -1)  # -1 running, >0 settling after success, 0 finished
    while active.any():
        t0 = time.perf_counter()
        dq = ctl.act(env)
        act_time += time.perf_counter() - t0
        act_calls += int(active.sum()) * tasks.n_arms
        dq[~active] = 0.0
        frozen = env.q[~active].copy()
        _, _, done, info = env.step(dq)
        env.q[~active] = frozen
        for i in np.flatnonzero(done & active & (settle < 0)):
            k = slot_task[i]
            succ[k], coll[k], steps[k] = info["success"][i], info["collision"][i], env.steps[i]
            settle[i] = settle_steps if info["success"][i] else 0
        settling = (settle > 0) & active
        settle[settling] -= 1
        finished = np.flatnonzero(active & (settle == 0))
        settle[finished] = -1
        for i in finished:
            k = slot_task[i]
            pos_err[k], ang_err[k] = env.dist[i], env.ang[i]
            bar.update(1)
            if nxt < n:
                env.set_task(i, tasks, nxt)
                slot_task[i] = nxt
                nxt += 1
            else:
                active[i] = False
        if len(finished) and nxt <= n:
            restarted = finished[active[finished]]
            if len(restarted):
                ctl.reset(env, restarted)
    bar.close()
    env.close()
    if outcomes is not None:
        outcomes.update(succ=succ, coll=coll, pos_err=pos_err, ang_err=ang_err, steps=steps)
    return {
        **outcome_metrics(n, tasks.n_arms, succ, coll, pos_err, ang_err, steps),
        "controller_ms_per_arm_step_batched": 1000.0 * act_time / max(act_calls, 1),
        "settle_steps": int(settle_steps),
    }


def split_tasks(split: str, n: int, n_arms: int, seed: int = 0) -> Tasks:
    """The first n tasks of a split: the shipped test or dynamic file when it suffices, else regenerated
    by seed."""
    shipped_path = {"test": TEST_SPLIT_PATH, "dynamic": DYNAMIC_SPLIT_PATH}.get(split)
    if shipped_path is not None and shipped_path.is_file():
        shipped = load_tasks(shipped_path)
        if n <= len(shipped):
            return shipped.subset(slice(0, n)).arms(n_arms)
    if split == "dynamic":
        return generate_dynamic(n, seed, workers=2, progress=True).arms(n_arms)
    tasks = generate(WsReachConfig(n_arms=2), n, seed, split, workers=2, progress=True)
    return tasks.arms(n_arms)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlinbt.policy.evaluate", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=None, help="actor checkpoint (default: the shipped one)")
    ap.add_argument("--split", default="test", choices=["train", "val", "test", "dynamic"])
    ap.add_argument("--tasks", type=int, default=200)
    ap.add_argument("--arms", type=int, default=2, choices=[1, 2])
    ap.add_argument(
        "--baseline",
        default=None,
        choices=["expert", "ik", "dls", "goal", "coordinated", "rrt"],
        help="goal: the straight joint line to the observation's IK goal (GoalTracker), no learning; "
        "coordinated: the same with the two arms' look-ahead (one waits while the other passes)",
    )
    ap.add_argument("--envs", type=int, default=64, help="episodes stepped together")
    ap.add_argument("--json", action="store_true", help="print only the JSON result")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    add_ray_argument(ap)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)

    def run_batched(tasks: Tasks, factory: Callable[[int, int], BatchController]) -> dict:
        if args.ray is None:
            return run_tasks(tasks, factory, args.envs, progress=not args.json)
        from vlinbt.cluster.evaluation import evaluate_on_ray  # the same figures, from chunks on Ray

        return evaluate_on_ray(run_tasks, tasks, factory, args.envs, args.ray)

    try:
        if args.ray is not None:
            import_ray()  # without the cluster extra: the install line, before any work
            if args.baseline == "rrt":
                raise VlinbtError("--ray: the rrt baseline is not batched; run it without --ray")
        tasks = split_tasks(args.split, args.tasks, args.arms)
        if args.baseline is None:
            path = resolve_checkpoint(args.checkpoint)
            actor, _ = load_actor(path)
            res = run_batched(tasks, lambda e, n: ActorController(actor))
            res["controller"] = f"sac_actor:{path}"
            res["inference_ms_per_arm_step"] = time_policy_steps(str(path), tasks)[
                "inference_ms_per_arm_step"
            ]
        elif args.baseline == "rrt":
            res = evaluate_rrt(tasks, progress=not args.json, charge_planning=args.split == "dynamic")
        else:
            kind = args.baseline
            factory = {
                "expert": ExpertController,
                "goal": lambda e, n: GoalLineController(),
                "coordinated": CoordinatedLineController,
            }.get(kind, lambda e, n: LocalController(e, n, kind))
            res = run_batched(tasks, factory)
            res["controller"] = kind
            res["inference_ms_per_arm_step"] = res["controller_ms_per_arm_step_batched"]
    except VlinbtError as exc:
        print(f"vlinbt.policy.evaluate: {exc}", file=sys.stderr)
        return 2
    res["split"] = args.split
    emit_json(res, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

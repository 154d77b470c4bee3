"""Training-env benchmark: capsule collision checks against the meshes, and env steps/s and updates/s.

``python -m vlinbt.bench policy-env [--tasks N] [--config configs/policy/reach.json] [--steps N]
[--collectors 1,2] [--updates N] [--settle N] [--json PATH]``

``agreement``: on states of the shipped test split (the analytic prior's trajectories on the first N
tasks, and the same states with every joint perturbed by N(0, 0.3 rad) so that contacts occur), the
per-arm collision flags of the capsules alone (``capsule_only``) and of the capsule broad phase with
the mesh narrow phase (``capsule``, what training runs) against the PyBullet mesh checks:
false-free rate (mesh contact the check misses / mesh contacts), false-collision rate (check contact
the mesh does not have / mesh-free arms) and the share of scenes the broad phase sends to the meshes.
``throughput``: env steps/s (one env step = one episode's control step, all its arms) of
``RolloutCollector`` with the config's env counts and actor, in this process (1: also per CPU-second
of this process, ``env_steps_per_cpu_s``, the figure a busy machine moves least) and as a
``LocalCollectorPool`` of 2 processes; and the learner's SAC updates/s on the config's network.
A collector first searches the episode starts of its whole task pool in batches (``prime``; its CPU
seconds ``prime_cpu_s``, the pool's wall seconds to start ``start_wall_s``), so that every episode then
starts from its start cache (``starts_reused`` of ``episodes_started``); ``collectors_1_unprimed`` is
the same timing for a collector that searches each start when an episode first meets it (and remembers
it), as training did before.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, replace

import numpy as np
import torch

from vlinbt.policy import kinematics as kin
from vlinbt.policy.capsules import CapsuleChecker
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.env import VecReach
from vlinbt.policy.evaluate import GoalLineController, split_tasks
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m vlinbt.bench policy-env``."""
    parser.add_argument("--tasks", type=int, default=40, help="first N test tasks for the agreement states")
    parser.add_argument("--config", default="configs/policy/reach.json", help="training config (env, net)")
    parser.add_argument("--steps", type=int, default=3000, help="env steps per throughput timing")
    parser.add_argument("--collectors", default="1,2", help="collector counts to time ('' for none)")
    parser.add_argument("--updates", type=int, default=30, help="learner updates to time")
    parser.add_argument(
        "--settle",
        type=int,
        default=0,
        help="env steps each collector runs before the timing (default: one round of its envs); "
        "the first few thousand steps end few episodes, a settled collector starts new ones as training does",
    )


def _states(n_tasks: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q (S, 2, 7), base (S, 2, 4, 4), index (S,) of the task): the prior's visited states, then
    the same states perturbed."""
    tasks = split_tasks("test", n_tasks, 2)
    env = VecReach(n_tasks, 2)
    for i in range(n_tasks):
        env.set_task(i, tasks, i)
    ctl = GoalLineController()
    qs, bs = [], []
    alive = np.ones(n_tasks, bool)
    for _ in range(env.cfg.max_steps):
        _, _, done, _ = env.step(ctl.act(env))
        qs.append(env.q[alive].copy())
        bs.append(env.base_mat[alive].copy())
        alive &= ~done
        if not alive.any():
            break
    env.close()
    q, b = np.concatenate(qs), np.concatenate(bs)
    rng = np.random.default_rng(seed)
    qp = np.clip(q + rng.normal(0.0, 0.3, q.shape), JOINT_LOWER, JOINT_UPPER)
    return np.concatenate([q, qp]), np.concatenate([b, b]), np.r_[np.zeros(len(q)), np.ones(len(q))]


def _mesh_flags(q: np.ndarray, base: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    world = CollisionWorld(2, 1)
    out = np.zeros(q.shape[:2], bool)
    try:
        for s in range(len(q)) if rows is None else rows:
            pos = base[s, :, :3, 3]
            quat = kin.matrix_to_quat(base[s, :, :3, :3])
            world.set_bases(0, pos, quat)
            for a in range(2):
                world.set_q(0, a, q[s, a])
            out[s] = world.collisions()[0]
    finally:
        world.close()
    return out


def _rates(truth: np.ndarray, flags: np.ndarray) -> dict[str, float]:
    return {
        "false_free_rate": float((truth & ~flags).sum() / max(truth.sum(), 1)),
        "false_collision_rate": float((flags & ~truth).sum() / max((~truth).sum(), 1)),
    }


def agreement(n_tasks: int) -> dict:
    q, base, perturbed = _states(n_tasks)
    t0 = time.perf_counter()
    mesh = _mesh_flags(q, base)
    mesh_us = 1e6 * (time.perf_counter() - t0) / len(q)
    checker = CapsuleChecker()
    t0 = time.perf_counter()
    hit, _, maybe = checker.check(q, base)
    cap_us = 1e6 * (time.perf_counter() - t0) / len(q)
    flagged = np.flatnonzero(maybe.any(axis=1))
    hybrid = np.zeros_like(mesh)
    hybrid[flagged] = _mesh_flags(q, base, flagged)[flagged]
    out = {"states": int(len(q)), "mesh_us_per_scene": mesh_us, "capsule_us_per_scene": cap_us}
    for name, sel in (("prior_states", perturbed == 0), ("perturbed_states", perturbed == 1)):
        m = mesh[sel]
        out[name] = {
            "scenes": int(sel.sum()),
            "mesh_collision_rate_per_arm": float(m.mean()),
            "capsule_only": _rates(m, hit[sel]),
            "capsule": _rates(m, hybrid[sel]),
            "broad_phase_share": float(maybe[sel].any(axis=1).mean()),
        }
    return out


def throughput(config_path: str, steps: int, counts: list[int], n_updates: int, settle: int = 0) -> dict:
    from vlinbt.policy.collect import RolloutCollector, task_pool
    from vlinbt.policy.model import SAC
    from vlinbt.policy.train import LocalCollectorPool, load_config
    from vlinbt.policy.training_run import Replay

    cfg = load_config(config_path)
    cfg = replace(cfg, run_dir=cfg.run_dir)  # the run's task pool (drawn once, cached there)
    task_pool(cfg)
    out: dict = {"config": config_path, "dual_envs": cfg.dual_envs, "single_envs": cfg.single_envs}
    warm = max(cfg.dual_envs + cfg.single_envs, settle, 1)
    out["settle_steps"] = warm
    runs = [(n, True) for n in counts] + ([(1, False)] if 1 in counts else [])
    for n, prime in runs:
        name = f"collectors_{n}" + ("" if prime else "_unprimed")
        if n == 1:
            col = RolloutCollector(asdict(cfg), cfg.seed, 0, prime=prime)
            prime_cpu = col.prime_s
            col.collect(warm)
            reused0 = sum(g.env.starts_reused for g in col.groups)
            t0, c0 = time.perf_counter(), time.process_time()
            res = col.collect(steps)
            dt = time.perf_counter() - t0
            cpu = time.process_time() - c0
            reused = sum(g.env.starts_reused for g in col.groups) - reused0
            col.close()
            got = int(res["env_steps"])
        else:
            t0 = time.perf_counter()
            pool = LocalCollectorPool(asdict(cfg), cfg.seed, n)
            start_wall = time.perf_counter() - t0
            pool.collect(warm)
            t0 = time.perf_counter()
            res_all = pool.collect(steps)
            dt = time.perf_counter() - t0
            pool.close()
            got = sum(int(r["env_steps"]) for r in res_all)
            res = res_all[0]
        out[name] = {"env_steps": got, "seconds": dt, "env_steps_per_s": got / dt}
        if n == 1:  # episodes started during the timing, and how many of their starts were remembered
            # and per CPU-second of the collector's process, which other processes on the cores move less
            out[name]["cpu_seconds"] = cpu
            out[name]["env_steps_per_cpu_s"] = got / cpu
            out[name]["episodes_started"] = int(len(res["ep_success"]))
            out[name]["starts_reused"] = int(reused)
            out[name]["prime_cpu_s"] = prime_cpu
        else:
            out[name]["start_wall_s"] = start_wall
    if n_updates > 0:
        torch.set_num_threads(1)
        col = RolloutCollector(asdict(replace(cfg, dual_envs=16, single_envs=4)), cfg.seed, 0, prime=False)
        buf = Replay(20_000)
        buf.add(col.collect(600))
        col.close()
        sac = SAC(cfg.net, cfg.sac)
        rng = np.random.default_rng(0)
        sac.update(buf.sample(rng, cfg.batch_size))
        t0 = time.perf_counter()
        for _ in range(n_updates):
            sac.update(buf.sample(rng, cfg.batch_size))
        out["learner"] = {
            "updates": n_updates,
            "batch_size": cfg.batch_size,
            "updates_per_s": n_updates / (time.perf_counter() - t0),
            "net": asdict(cfg.net),
        }
    return out


def run(args: argparse.Namespace) -> dict:
    """Agreement of the capsule checks with the meshes, then the throughput timings."""
    torch.set_num_threads(1)
    out = {"agreement": agreement(args.tasks)}
    counts = [int(c) for c in args.collectors.split(",") if c]
    out["throughput"] = throughput(args.config, args.steps, counts, args.updates, args.settle)
    return out

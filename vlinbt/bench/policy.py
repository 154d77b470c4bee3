"""Reach planner benchmark: the learned actor beside the expert and analytic baselines on the same test tasks.

``python -m vlinbt.bench policy [--tasks N] [--arms 1|2] [--checkpoint PATH] [--baselines dls,ik,expert]
[--busy-neighbour] [--json PATH]``: success, collisions, settled errors and per-arm-step latency of each
controller. With ``--busy-neighbour`` the actor's latency is also timed while another process spins on
the other core (``latency``: per-arm-step inference and the goal tracker's per-tick work, quiet and busy,
and busy with a BLAS pool of one thread per core, numpy's default, which shows what the one-thread limit saves).
"""

from __future__ import annotations

import argparse
import os

import torch
from threadpoolctl import threadpool_limits

from vlinbt.bench.neighbour import busy_neighbour
from vlinbt.policy.evaluate import ActorController, ExpertController, LocalController, run_tasks, split_tasks
from vlinbt.policy.inference import resolve_checkpoint, time_policy_steps
from vlinbt.policy.line_policy import LinePolicy
from vlinbt.policy.model import load_actor
from vlinbt.policy.threads import blas_limit

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m vlinbt.bench policy``."""
    parser.add_argument("--tasks", type=int, default=100, help="first N tasks of the shipped test split")
    parser.add_argument("--arms", type=int, default=2, choices=[1, 2])
    parser.add_argument("--checkpoint", default=None, help="actor checkpoint (default: shipped)")
    parser.add_argument("--baselines", default="dls,ik", help="comma list of dls, ik, expert ('' for none)")
    parser.add_argument(
        "--busy-neighbour",
        action="store_true",
        help="also time the actor while another process spins on the other core",
    )
    parser.add_argument("--steps", type=int, default=300, help="control steps per latency timing")


def run(args: argparse.Namespace) -> dict:
    """Evaluate the actor and the chosen baselines; returns {controller: metrics}."""
    torch.set_num_threads(1)
    tasks = split_tasks("test", args.tasks, args.arms)
    path = resolve_checkpoint(args.checkpoint)
    actor, meta = load_actor(path)
    out = {"checkpoint": str(path), "tasks": args.tasks, "arms": args.arms}
    res = run_tasks(tasks, lambda e, n: ActorController(actor))
    quiet = time_policy_steps(str(path), tasks, args.steps)
    res["inference_ms_per_arm_step"] = quiet["inference_ms_per_arm_step"]
    out["sac_actor"] = res
    if args.busy_neighbour:
        out["latency"] = {"quiet": quiet}
        with busy_neighbour() as core:
            out["latency"]["busy"] = time_policy_steps(str(path), tasks, args.steps)
            # numpy's default pool: one thread per core (whatever OMP_NUM_THREADS this shell has)
            pool = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
            with blas_limit(False), threadpool_limits(pool, user_api="blas"):
                out["latency"]["busy_blas_pool"] = time_policy_steps(str(path), tasks, args.steps)
            # the default motion (``--motion line``): the goal tracker alone, no network
            out["latency"]["line_busy"] = time_policy_steps(None, tasks, args.steps, policy=LinePolicy())
        out["latency"]["line_quiet"] = time_policy_steps(None, tasks, args.steps, policy=LinePolicy())
        out["latency"]["blas_pool_threads"] = pool
        out["latency"]["neighbour_core"] = core
    for name in [b for b in args.baselines.split(",") if b]:
        if name == "expert":
            out[name] = run_tasks(tasks, lambda e, n: ExpertController(e, n))
        else:
            out[name] = run_tasks(tasks, lambda e, n, k=name: LocalController(e, n, k))
    return out

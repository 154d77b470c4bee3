"""``python -m vlinbt.policy.evaluate --ray [ADDRESS]``: the tasks in chunks, each chunk a Ray task.

Each chunk runs ``run_tasks`` on its slice of the tasks in its own ``VecReach``; the per-task outcomes
come back and the figures are computed from all of them at once (``outcome_metrics``), so the result is
the one a single process gives. A chunk whose worker dies twice is an error for the whole evaluation:
its tasks' outcomes are missing, and figures over the rest would not be the figures asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from vlinbt.cluster.runs import map_runs
from vlinbt.errors import VlinbtError

__all__ = ["evaluate_on_ray", "chunk_bounds"]


def chunk_bounds(n: int, n_envs: int, workers: int) -> list[tuple[int, int]]:
    """[start, stop) of each chunk: at least ``workers`` chunks when there are tasks enough, none larger
    than four batches of ``n_envs`` (so a cluster's CPUs share the work)."""
    size = max(1, min(4 * n_envs, -(-n // max(workers, 1))))
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def _evaluate_chunk(job: tuple) -> dict[str, Any]:
    """One chunk in a worker: its tasks' outcome arrays and the batched controller time."""
    index, tasks, run_tasks, make_controller, n_envs, settle_steps = job
    outcomes: dict[str, np.ndarray] = {}
    res = run_tasks(tasks, make_controller, n_envs, settle_steps=settle_steps, outcomes=outcomes)
    return {"index": index, "outcomes": outcomes, "ms": res["controller_ms_per_arm_step_batched"]}


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def evaluate_on_ray(
    run_tasks: Callable[..., dict[str, Any]],
    tasks: Any,
    make_controller: Callable[[int, int], Any],
    n_envs: int,
    address: str,
    workers: int = 2,
    settle_steps: int = 30,
) -> dict[str, Any]:
    """The figures of ``run_tasks(tasks, make_controller, n_envs)`` (``vlinbt.policy.evaluate``'s, handed
    in), computed from chunks run as Ray tasks (``make_controller`` travels to the workers pickled, with the actor it holds; ``workers``: the
    CPUs of a local Ray, a cluster brings its own)."""
    from vlinbt.policy.metrics import outcome_metrics

    bounds = chunk_bounds(len(tasks), n_envs, workers)
    jobs = [
        (i, tasks.subset(slice(a, b)), run_tasks, make_controller, n_envs, settle_steps)
        for i, (a, b) in enumerate(bounds)
    ]
    parts: dict[int, dict[str, Any]] = {}
    lost: list[str] = []
    for rec in map_runs(
        _evaluate_chunk,
        jobs,
        workers=workers,
        ray=address,
        initializer=_one_thread,
        lost=lambda job, reason: {"index": job[0], "lost": reason},
    ):
        if "lost" in rec:
            lost.append(rec["lost"])
        else:
            parts[rec["index"]] = rec
    if lost:
        raise VlinbtError(f"--ray: {len(lost)} of {len(jobs)} chunks of tasks were lost ({lost[0]})")
    order = [parts[i] for i in range(len(jobs))]
    cat = {k: np.concatenate([p["outcomes"][k] for p in order]) for k in order[0]["outcomes"]}
    n_arm_steps = [float(p["outcomes"]["steps"].sum()) for p in order]  # weights of the chunks' timings
    ms = float(np.average([p["ms"] for p in order], weights=np.maximum(n_arm_steps, 1.0)))
    return {
        **outcome_metrics(
            len(tasks), tasks.n_arms, cat["succ"], cat["coll"], cat["pos_err"], cat["ang_err"], cat["steps"]
        ),
        "controller_ms_per_arm_step_batched": ms,
        "settle_steps": int(settle_steps),
        "chunks": len(jobs),
    }

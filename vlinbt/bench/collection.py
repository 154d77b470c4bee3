"""Training rollout collection: env steps per second with 1..N collectors, local processes and Ray actors.

``python -m vlinbt.bench collection --config configs/policy/reach.json [--collectors 1 2] [--steps 200]
[--rounds 3] [--backends local ray] [--ray ADDRESS]``: for each backend and collector count, one pool
(``LocalCollectorPool`` of ``vlinbt.policy.train``, or ``vlinbt.cluster.collectors.RayCollectorPool``),
one warm-up round, then ``--rounds`` rounds of ``--steps`` steps per collector with the zero-residual
actor; reports env steps/s and the speed-up over one collector of the same backend.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path

from vlinbt.cluster.session import LOCAL, add_ray_argument, import_ray
from vlinbt.errors import ConfigError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, required=True, help="training config (JSON), as for train")
    parser.add_argument("--collectors", type=int, nargs="+", default=[1, 2], help="collector counts to time")
    parser.add_argument("--steps", type=int, default=200, help="steps per collector and round")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds after one warm-up round")
    parser.add_argument("--backends", nargs="+", default=["local", "ray"], choices=["local", "ray"])
    parser.add_argument("--seed", type=int, default=0)
    add_ray_argument(parser)


def _time_pool(pool, steps: int, rounds: int) -> dict:
    pool.set_actor(None)
    pool.collect(steps)  # warm-up: first episodes drawn, caches filled
    t0 = time.perf_counter()
    env_steps = 0
    for _ in range(rounds):
        env_steps += sum(int(b["env_steps"]) for b in pool.collect(steps))
    wall = time.perf_counter() - t0
    return {"env_steps": env_steps, "wall_s": wall, "env_steps_per_s": env_steps / wall}


def run(args: argparse.Namespace) -> dict:
    from vlinbt.policy.train import LocalCollectorPool, load_config

    if min(args.collectors) < 1 or args.steps < 1 or args.rounds < 1:
        raise ConfigError("--collectors, --steps and --rounds must be at least 1")
    if "ray" in args.backends:
        import_ray()
    from vlinbt.policy.collect import task_pool

    cfg_obj = load_config(args.config)
    Path(cfg_obj.run_dir).mkdir(parents=True, exist_ok=True)
    task_pool(cfg_obj)  # drawn once here (as train does), not by every collector
    cfg = asdict(cfg_obj)
    out: dict = {"config": str(args.config), "steps": args.steps, "rounds": args.rounds}
    for backend in args.backends:
        rows = {}
        for n in args.collectors:
            if backend == "local":
                pool = LocalCollectorPool(cfg, args.seed, n)
            else:
                from vlinbt.cluster.collectors import RayCollectorPool

                # a fresh local Ray per count, sized to it, unless a cluster is named
                pool = RayCollectorPool(cfg, args.seed, n, args.ray or LOCAL)
            try:
                rows[str(n)] = _time_pool(pool, args.steps, args.rounds)
            finally:
                pool.close()
        one = rows.get("1", {}).get("env_steps_per_s")
        for row in rows.values():
            row["speedup_over_1"] = row["env_steps_per_s"] / one if one else None
        out[backend] = rows
    return out

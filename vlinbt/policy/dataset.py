"""The WsReach task dataset (paper section V-A): random bases, collision-free start and target joints, FK targets.

A task is, for each of n arms: a base pose, a start joint configuration and a target joint configuration,
jointly collision-free (no arm-arm, arm-self or arm-desk contact; the desk is the plane z = 0), and the
target grasp-frame pose computed from the target joints by forward kinematics. Because the target joints
are collision-free, every task has at least one feasible goal configuration.

The ``dynamic`` split's tasks also carry a ``TargetSchedule`` (``vlinbt.policy.target_motion``): its
targets move during the episode. ``generate_dynamic`` draws the static tasks of split ``dynamic`` as
above, then their schedules in one process from (seed, split).

CLI: ``python -m vlinbt.policy.dataset --split train --tasks 1000000 --seed 0 --out PATH``; tasks are made
in fixed chunks seeded by (seed, split, chunk), so the result does not depend on the worker count and the
first N tasks of a larger run equal a smaller run. Each worker process (default: one per CPU) keeps one
PyBullet client for all its chunks, in which ``vlinbt.policy.task_sampler.TaskGenerator`` draws them
(``WsReachConfig``, re-exported here, says how). About 2,600 tasks/s with 2 workers on 2 cores.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vlinbt.errors import ConfigError
from vlinbt.policy.collision_checks import CollisionWorld
from vlinbt.policy.target_motion import SCHEDULE_FIELDS, TargetSchedule, draw_schedules
from vlinbt.policy.task_sampler import TASK_FIELDS, TaskGenerator, WsReachConfig

__all__ = [
    "WsReachConfig",
    "Tasks",
    "generate",
    "generate_dynamic",
    "load_tasks",
    "save_tasks",
    "TEST_SPLIT_PATH",
    "DYNAMIC_SPLIT_PATH",
    "default_workers",
    "SPLITS",
    "main",
]

SPLITS = {"train": 0, "val": 1, "test": 2, "dynamic": 3}
TEST_SPLIT_PATH = Path(__file__).parent / "data" / "wsreach_test_2000.npz"
DYNAMIC_SPLIT_PATH = Path(__file__).parent / "data" / "wsreach_dynamic_2000.npz"
CHUNK = 2000  # tasks per seeded chunk


@dataclass
class Tasks:
    """A batch of WsReach tasks as arrays (world frame, quaternions xyzw)."""

    base_pos: np.ndarray  # (N, n, 3)
    base_quat: np.ndarray  # (N, n, 4)
    q_start: np.ndarray  # (N, n, 7)
    q_target: np.ndarray  # (N, n, 7)
    target_pos: np.ndarray  # (N, n, 3)
    target_quat: np.ndarray  # (N, n, 4)
    kind: np.ndarray  # (N, n) index into task_sampler.TARGET_KINDS
    schedule: TargetSchedule | None = None
    """How the targets move during the episode (None: they stay where ``target_pos``/``target_quat`` say)."""

    def __len__(self) -> int:
        return int(self.base_pos.shape[0])

    @property
    def n_arms(self) -> int:
        return int(self.base_pos.shape[1])

    def subset(self, idx) -> Tasks:
        """Tasks at the given indices (slice or index array)."""
        sched = None if self.schedule is None else self.schedule.subset(idx)
        return Tasks(**{k: v[idx] for k, v in asdict_arrays(self).items()}, schedule=sched)

    def arms(self, n: int) -> Tasks:
        """The same tasks restricted to their first ``n`` arms (single-arm evaluation uses arm 0)."""
        sched = None if self.schedule is None else self.schedule.arms(n)
        return Tasks(**{k: v[:, :n] for k, v in asdict_arrays(self).items()}, schedule=sched)


def asdict_arrays(t: Tasks) -> dict[str, np.ndarray]:
    return {
        "base_pos": t.base_pos,
        "base_quat": t.base_quat,
        "q_start": t.q_start,
        "q_target": t.q_target,
        "target_pos": t.target_pos,
        "target_quat": t.target_quat,
        "kind": t.kind,
    }


# One CollisionWorld per process and arm count, reused by every chunk that process makes (loading the
# Pandas costs ~0.25 s, a third of a 500-task chunk's work).
_WORLDS: dict[int, CollisionWorld] = {}


def _close_worlds() -> None:
    while _WORLDS:
        _WORLDS.popitem()[1].close()


def _chunk(args: tuple[WsReachConfig, int, int, int, int]) -> dict[str, np.ndarray]:
    cfg, seed, split, chunk, n = args
    world = _WORLDS.get(cfg.n_arms)
    if world is None:
        world = _WORLDS[cfg.n_arms] = CollisionWorld(cfg.n_arms, 1)
    rng = np.random.default_rng(np.random.SeedSequence([seed, split, chunk]))
    out = TaskGenerator(cfg, rng, world).batch(n)  # fresh rng and pools per chunk: worker-count independent
    for k in ("base_pos", "base_quat", "q_start", "q_target", "target_pos", "target_quat"):
        out[k] = out[k].astype(np.float32)
    return out


def _chunk_plan(tasks: int, chunk: int = CHUNK) -> list[int]:
    sizes = [chunk] * (tasks // chunk)
    if tasks % chunk:
        sizes.append(tasks % chunk)
    return sizes


def default_workers() -> int:
    """The CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def generate(
    cfg: WsReachConfig,
    tasks: int,
    seed: int,
    split: str = "train",
    workers: int | None = None,
    progress: bool = False,
    shard_sink=None,
    chunk: int = CHUNK,
) -> Tasks | None:
    """Generate ``tasks`` tasks; returns them, or streams chunks to ``shard_sink(dict)`` and returns None.

    ``workers`` processes (default: one per CPU) each make whole seeded chunks of ``chunk`` tasks, so the
    result depends on (cfg, tasks, seed, split, chunk) only.
    """
    if split not in SPLITS:
        raise ConfigError(f"dataset split {split!r}: expected one of {sorted(SPLITS)}")
    jobs = [(cfg, seed, SPLITS[split], i, n) for i, n in enumerate(_chunk_plan(tasks, chunk))]
    workers = max(1, min(default_workers() if workers is None else workers, len(jobs)))
    from tqdm import tqdm

    bar = tqdm(total=tasks, unit="task", disable=not progress, file=sys.stderr, smoothing=0.05)
    parts: list[dict[str, np.ndarray]] = []
    ctx = mp.get_context("spawn")
    pool = ctx.Pool(workers) if workers > 1 else None
    try:
        it = pool.imap(_chunk, jobs) if pool is not None else map(_chunk, jobs)
        for part in it:
            bar.update(len(part["kind"]))
            if shard_sink is not None:
                shard_sink(part)
            else:
                parts.append(part)
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
        else:
            _close_worlds()
    if shard_sink is not None:
        return None
    return Tasks(**{k: np.concatenate([p[k] for p in parts]) for k in parts[0]})


def generate_dynamic(tasks: int, seed: int = 0, workers: int | None = None, progress: bool = False) -> Tasks:
    """``tasks`` dual-arm tasks of split ``dynamic`` with their target schedules, from ``seed``."""
    static = generate(WsReachConfig(n_arms=2), tasks, seed, "dynamic", workers, progress)
    rng = np.random.default_rng(np.random.SeedSequence([seed, SPLITS["dynamic"], 1]))
    sched = draw_schedules(
        static.base_pos,
        static.base_quat,
        static.q_start,
        static.q_target,
        static.target_pos,
        static.target_quat,
        rng,
    )
    static.schedule = sched
    return static


def save_tasks(tasks: Tasks, path: Path, cfg: WsReachConfig | None = None) -> None:
    """Write tasks as one compressed .npz (with the config as JSON text when given)."""
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    extra = {"config": np.array(json.dumps(asdict(cfg)))} if cfg is not None else {}
    if tasks.schedule is not None:
        extra.update(tasks.schedule.arrays())
    np.savez_compressed(path, **asdict_arrays(tasks), **extra)


def load_tasks(path: str | Path) -> Tasks:
    """Load tasks from one .npz or a directory of shard_*.npz files."""
    path = Path(path)
    files = sorted(path.glob("shard_*.npz")) if path.is_dir() else [path]
    if not files or not all(f.is_file() for f in files):
        raise ConfigError(f"{path}: expected a WsReach .npz file or a directory of shard_*.npz")
    parts, scheds = [], []
    for f in files:
        with np.load(f) as z:
            try:
                parts.append({k: z[k] for k in TASK_FIELDS})
            except KeyError as exc:
                raise ConfigError(f"{f}: missing array {exc} (expected a WsReach task file)") from None
            if all(k in z for k in SCHEDULE_FIELDS):
                scheds.append({k: z[k] for k in SCHEDULE_FIELDS})
    if scheds and len(scheds) != len(parts):
        raise ConfigError(f"{path}: some shards have target schedules and some do not")
    sched = (
        TargetSchedule(**{k: np.concatenate([s[k] for s in scheds]) for k in SCHEDULE_FIELDS})
        if scheds
        else None
    )
    return Tasks(**{k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, schedule=sched)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlinbt.policy.dataset", description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="train", choices=sorted(SPLITS))
    ap.add_argument("--tasks", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--arms", type=int, default=2)
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: one per CPU)")
    ap.add_argument(
        "--shard-size", type=int, default=100_000, help="tasks per shard_*.npz when --out is a directory"
    )
    ap.add_argument("--out", type=Path, required=True, help="a .npz file, or a directory for shards")
    args = ap.parse_args(argv)
    cfg = WsReachConfig(n_arms=args.arms)
    t0 = time.time()
    if args.split == "dynamic":
        if args.out.suffix != ".npz" or args.arms != 2:
            ap.error("--split dynamic writes one .npz file of dual-arm tasks")
        save_tasks(generate_dynamic(args.tasks, args.seed, args.workers, progress=True), args.out, cfg)
    elif args.out.suffix == ".npz":
        tasks = generate(cfg, args.tasks, args.seed, args.split, args.workers, progress=True)
        save_tasks(tasks, args.out, cfg)
    else:
        args.out.mkdir(parents=True, exist_ok=True)
        buf: list[dict[str, np.ndarray]] = []
        count = [0, 0]

        def sink(part: dict[str, np.ndarray]) -> None:
            buf.append(part)
            count[0] += len(part["kind"])
            if count[0] >= args.shard_size:
                flush()

        def flush() -> None:
            if buf:
                t = Tasks(**{k: np.concatenate([b[k] for b in buf]) for k in buf[0]})
                save_tasks(t, args.out / f"shard_{count[1]:04d}.npz", cfg)
                buf.clear()
                count[0] = 0
                count[1] += 1

        generate(cfg, args.tasks, args.seed, args.split, args.workers, progress=True, shard_sink=sink)
        flush()
    dt = time.time() - t0
    print(f"{args.tasks} tasks in {dt:.1f} s ({args.tasks / dt:.0f} tasks/s) -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

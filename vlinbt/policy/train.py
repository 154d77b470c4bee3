"""Train the reach planner by SAC as a residual over the analytic prior, from the zero residual.

``python -m vlinbt.policy.train --config configs/policy/reach.json [--seed N] [--collectors N]
[--device cpu|cuda] [--resume]``

The actor is residual (``NetConfig.residual``): its output is added to the straight joint step toward
the ``GoalTracker`` goal (the prior, ``evaluate --baseline goal``), and it starts at zero, so the first
rollouts are the prior's. Collectors (``vlinbt.policy.collect.RolloutCollector``, one process and one
thread each, in a ``LocalCollectorPool``) step batched WsReach episodes (static and moving-target tasks,
hard tasks replayed; capsule collision checks) with the current actor while the learner runs a fixed
number of SAC updates (twin critics, the paper's reward terms of ``ReachConfig``) per round, so a run
depends on its config, seed and collector count only. Every ``eval_every_min`` the deterministic actor
runs on held-out val tasks (static, dynamic, single-arm) with the mesh checks; ``curves.csv``/``.png``
get a row (env steps/s, updates/s, success, collisions; the first row is the prior itself), ``best_actor.pt``
keeps the best, ``last.pt`` the training state for ``--resume``. The BC/DAgger term is an option
(``sac.bc_weight`` > 0 with ``collisions: mesh``), not the method.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import multiprocessing as mp
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from vlinbt.cluster.session import add_ray_argument, import_ray
from vlinbt.errors import ConfigError, VlinbtError
from vlinbt.policy.dataset import generate, load_tasks, save_tasks
from vlinbt.policy.evaluate import ActorController, run_tasks
from vlinbt.policy.model import SAC, load_actor, save_actor, widen_inputs, zero_departures
from vlinbt.policy.target_motion import draw_schedules
from vlinbt.policy.task_sampler import WsReachConfig
from vlinbt.policy.train_config import TrainConfig, load_config
from vlinbt.policy.training_run import Replay, load_training_state, plot_curves, ship

__all__ = ["TrainConfig", "LocalCollectorPool", "load_config", "train", "main", "ship", "load_training_state"]

HEADER = [
    "minutes", "updates", "env_steps", "episodes", "env_steps_per_s", "updates_per_s",
    "train/success", "train/collision", "train/hard_share",
    "eval/dual_success", "eval/dual_collision", "eval/dynamic_success", "eval/dynamic_collision",
    "eval/single_success", "loss/critic", "q/mean", "loss/residual",
]  # fmt: skip


# ------------------------------------------------------------------------------------- collector pool
def _worker(conn, config: dict, seed: int, index: int) -> None:
    torch.set_num_threads(1)
    from vlinbt.policy.collect import RolloutCollector

    col = RolloutCollector(config, seed, index)
    conn.send(("ready", None))
    while True:
        cmd, arg = conn.recv()
        if cmd == "actor":
            col.set_actor(arg)
        elif cmd == "collect":
            conn.send(("data", col.collect(arg)))
        else:
            col.close()
            conn.send(("closed", None))
            return


class LocalCollectorPool:
    """``n`` ``RolloutCollector`` processes on this machine (one thread each), indices 0..n-1.

    ``set_actor(state)`` sends weights to all; ``collect(n_steps)`` returns one result per collector;
    ``submit``/``gather`` split it so the learner can update while the collectors step."""

    def __init__(self, config: dict, seed: int, n: int) -> None:
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        for i in range(n):
            a, b = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(b, config, seed, i), daemon=True)
            p.start()
            self.conns.append(a)
            self.procs.append(p)
        for c in self.conns:
            self._recv(c, "ready")
        self._pending = False

    def _recv(self, c, want: str):
        if not c.poll(3600):
            raise VlinbtError("a collector process gave no answer within an hour")
        kind, value = c.recv()
        if kind != want:
            raise VlinbtError(f"collector answered {kind!r}, expected {want!r}")
        return value

    def set_actor(self, state: dict[str, np.ndarray] | None) -> None:
        for c in self.conns:
            c.send(("actor", state))

    def submit(self, n_steps: int) -> None:
        for c in self.conns:
            c.send(("collect", int(n_steps)))
        self._pending = True

    def gather(self) -> list[dict]:
        self._pending = False
        return [self._recv(c, "data") for c in self.conns]

    def collect(self, n_steps: int) -> list[dict]:
        self.submit(n_steps)
        return self.gather()

    def close(self) -> None:
        if self._pending:
            self.gather()
        for c, p in zip(self.conns, self.procs):
            try:
                c.send(("close", None))
                self._recv(c, "closed")
            except (OSError, EOFError, VlinbtError):
                pass
            p.join(10)
            if p.is_alive():
                p.terminate()


# ----------------------------------------------------------------------------------------------- learner
def _deadline(cfg: TrainConfig, start: float) -> float:
    end = start + cfg.max_minutes * 60
    if cfg.stop_at_utc:
        hh, mm = (int(x) for x in cfg.stop_at_utc.split(":"))
        now = dt.datetime.now(dt.timezone.utc)
        stop = now.replace(hour=hh, minute=mm, second=0, microsecond=0)
        if stop < now - dt.timedelta(hours=1):
            stop += dt.timedelta(days=1)
        end = min(end, stop.timestamp())
    return end


def _warm_start(sac: SAC, cfg: TrainConfig) -> None:
    """Initialise a new run's networks from ``init_sac`` / ``init_actor`` (counters start at zero)."""
    if cfg.init_sac:
        path = Path(cfg.init_sac)
        if not path.is_file():
            raise ConfigError(f"init_sac: {path} not found")
        blob = load_training_state(path, "init_sac")
        sac.load_state_dict(blob["sac"])
        print(f"warm start: SAC state from {path} ({blob.get('updates')} updates)", flush=True)
    if cfg.init_actor:
        actor, meta = load_actor(cfg.init_actor)
        sd = actor.state_dict()
        if widen_inputs(sd, sac.net.frame_dim):  # trained on a shorter frame: new blocks start at zero
            print(f"warm start: actor inputs widened {actor.cfg.frame_dim} -> {sac.net.frame_dim}")
        sac.actor.load_state_dict(sd)
        if sac.net.residual and not actor.cfg.residual:
            zero_departures(sac.actor)
            print("warm start: a direct actor's mean rows zeroed for the residual actor (starts straight)")
        sac.actor_opt = torch.optim.Adam(sac.actor.parameters(), lr=cfg.sac.actor_lr)
        print(f"warm start: actor from {cfg.init_actor} ({meta.get('updates')} updates)", flush=True)


def _val_tasks(cfg: TrainConfig):
    """Held-out val tasks, fixed by seed: static dual, dynamic dual (val tasks given target schedules),
    single-arm."""
    tcfg = WsReachConfig(**{**asdict(cfg.tasks), "n_arms": 2})
    n_dyn = cfg.eval_dynamic_tasks
    cache = Path(cfg.run_dir) / f"val_tasks_seed{cfg.seed}_{cfg.eval_dual_tasks}_{n_dyn}"
    if (cache.parent / (cache.name + "_static.npz")).is_file():
        static = load_tasks(cache.parent / (cache.name + "_static.npz"))
        dp = cache.parent / (cache.name + "_dynamic.npz")
        dyn = load_tasks(dp) if dp.is_file() else None
        return static, dyn, static.subset(slice(0, cfg.eval_single_tasks)).arms(1)
    val = generate(tcfg, cfg.eval_dual_tasks + n_dyn, cfg.seed, "val", workers=1)
    static = val.subset(slice(0, cfg.eval_dual_tasks))
    dyn = None
    if n_dyn:
        dyn = val.subset(slice(cfg.eval_dual_tasks, cfg.eval_dual_tasks + n_dyn))
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 24, 2]))
        dyn.schedule = draw_schedules(
            dyn.base_pos, dyn.base_quat, dyn.q_start, dyn.q_target, dyn.target_pos, dyn.target_quat, rng
        )
        save_tasks(dyn, cache.parent / (cache.name + "_dynamic.npz"))
    save_tasks(static, cache.parent / (cache.name + "_static.npz"))
    single = static.subset(slice(0, cfg.eval_single_tasks)).arms(1)
    return static, dyn, single


def _actor_state(sac: SAC) -> dict[str, np.ndarray]:
    return {k: v.detach().cpu().numpy() for k, v in sac.actor.state_dict().items()}


def train(
    cfg: TrainConfig, resume: bool = False, config_path: str = "", collectors: int = 1, pool_factory=None
) -> Path:
    """Run training until the time budget ends; returns the path of the best actor checkpoint.

    ``pool_factory(config_dict, seed, n)`` makes the collector pool (default ``LocalCollectorPool``): an
    object with ``set_actor(state)`` and ``collect(n_steps) -> list[dict]`` (and optionally ``submit`` /
    ``gather``, ``collect`` split in two so the collectors step while the learner updates) and
    ``close()``. Each round the learner runs ``updates_per_round`` updates on the data of earlier
    rounds, so the run is the same whichever kind of pool steps it."""
    from vlinbt.policy.collect import task_pool

    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    device = cfg.device
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device {device!r}: no CUDA device here (use cpu)")
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.json").write_text(json.dumps(asdict(cfg), indent=2))
    t_start = time.time()
    deadline = _deadline(cfg, t_start)
    sac = SAC(cfg.net, cfg.sac)
    if cfg.net.residual:
        zero_departures(sac.actor)  # the zero residual: the prior
    updates, env_steps, episodes, best, minutes_offset = 0, 0, 0, (-1.0, -1.0), 0.0
    resumed = resume and (run / "last.pt").is_file()
    if resumed:
        blob = load_training_state(run / "last.pt", "--resume")
        sac.load_state_dict(blob["sac"])
        updates, env_steps, best = blob["updates"], blob["samples"], tuple(blob["best"])
        episodes, minutes_offset = blob.get("episodes", 0), blob["minutes"]
        print(f"resumed at {updates} updates, {env_steps} env steps, {minutes_offset:.1f} min", flush=True)
    else:
        _warm_start(sac, cfg)
    sac.to(device)
    print(f"task pool: {cfg.static_pool} static + {cfg.dynamic_pool} dynamic train tasks", flush=True)
    task_pool(cfg)  # drawn (or read) once here, before the collectors read it
    val, val_dyn, val1 = _val_tasks(cfg)
    pool = (pool_factory or LocalCollectorPool)(asdict(cfg), cfg.seed, collectors)
    fresh = updates == 0 and not (cfg.init_sac or cfg.init_actor)
    pool.set_actor(None if fresh else _actor_state(sac))
    buf = Replay(cfg.buffer_size)
    csv_path = run / "curves.csv"
    if not (resumed and csv_path.is_file()):
        with csv_path.open("w", newline="") as f:
            csv.writer(f).writerow(HEADER)
    recent: dict[str, list] = {"success": [], "collision": [], "hard": []}
    losses: dict[str, list[float]] = {}
    from tqdm import tqdm

    bar = tqdm(total=int(deadline - t_start), unit="s", file=sys.stderr, disable=not sys.stderr.isatty())
    last_bar = time.time()
    rate = {"t": time.time(), "steps": env_steps, "updates": updates}

    def minutes() -> float:
        return minutes_offset + (time.time() - t_start) / 60.0

    def evaluate_and_log() -> None:
        nonlocal best
        sac.actor.eval()
        actor = sac.actor.to("cpu")
        d = run_tasks(val, lambda e, n: ActorController(actor), 100, cfg.reach)
        y = run_tasks(val_dyn, lambda e, n: ActorController(actor), 100, cfg.reach) if val_dyn else None
        s = run_tasks(val1, lambda e, n: ActorController(actor), 100, cfg.reach)
        sac.actor.to(device).train()
        now = time.time()
        span = max(now - rate["t"], 1e-9)
        sps, ups = (env_steps - rate["steps"]) / span, (updates - rate["updates"]) / span
        rate.update(t=now, steps=env_steps, updates=updates)
        mean = {k: float(np.mean(v)) if v else float("nan") for k, v in losses.items()}
        tail = {k: v[-1000:] for k, v in recent.items()}
        nan = float("nan")
        row = [
            f"{minutes():.2f}", updates, env_steps, episodes, f"{sps:.0f}", f"{ups:.2f}",
            f"{np.mean(tail['success']) if tail['success'] else nan:.3f}",
            f"{np.mean(tail['collision']) if tail['collision'] else nan:.3f}",
            f"{np.mean(tail['hard']) if tail['hard'] else nan:.3f}",
            f"{d['success_rate']:.3f}", f"{d['collision_rate']:.3f}",
            f"{y['success_rate'] if y else nan:.3f}", f"{y['collision_rate'] if y else nan:.3f}",
            f"{s['success_rate']:.3f}", f"{mean.get('loss/critic', nan):.5f}",
            f"{mean.get('q/mean', nan):.4f}", f"{mean.get('loss/residual', nan):.5f}",
        ]  # fmt: skip
        losses.clear()
        with csv_path.open("a", newline="") as f:
            csv.writer(f).writerow(row)
        tuned = "".join(
            f" {k}={mean[k]:.4g}" for k in ("alpha", "entropy") if k in mean
        )  # a tuned temperature
        print(" ".join(f"{h}={v}" for h, v in zip(HEADER, row)) + tuned, flush=True)
        score = ((d["success_rate"] + (y["success_rate"] if y else d["success_rate"])) / 2, s["success_rate"])
        meta = {"minutes": minutes(), "updates": updates, "samples": env_steps, "val_dual": d,
                "val_dynamic": y, "val_single": s, "config": config_path}  # fmt: skip
        save_actor(run / "last_actor.pt", sac.actor.to("cpu"), meta)
        if score > best:
            best = score
            save_actor(run / "best_actor.pt", sac.actor, meta)
        sac.actor.to(device)
        blob = {"sac": sac.state_dict(), "updates": updates, "samples": env_steps, "episodes": episodes,
                "best": list(best), "minutes": minutes()}  # fmt: skip
        torch.save(blob, run / "last.pt.tmp")
        (run / "last.pt.tmp").replace(run / "last.pt")
        plot_curves(csv_path, run / "curves.png")
        rate["t"] = time.time()  # evaluation time is not training time

    next_eval = time.time()  # the first row: the actor as it starts (the prior on a fresh run)
    # A pool with submit/gather steps while the learner updates; one with only collect steps after.
    overlap = hasattr(pool, "submit") and hasattr(pool, "gather")
    try:
        while time.time() < deadline:
            if overlap:
                pool.submit(cfg.round_steps)
            if time.time() >= next_eval:
                evaluate_and_log()
                next_eval = time.time() + cfg.eval_every_min * 60
            if buf.n >= cfg.min_buffer:
                m = minutes()
                for _ in range(cfg.updates_per_round):
                    b = {k: v.to(device) for k, v in buf.sample(rng, cfg.batch_size).items()}
                    out = sac.update(
                        b,
                        critic=m >= cfg.critic_start_min,
                        q_weight=cfg.sac.q_weight if m >= cfg.sac_start_min else 0.0,
                        actor=updates >= cfg.actor_start_updates,
                    )
                    for k, v in out.items():
                        losses.setdefault(k, []).append(v)
                    updates += 1
            for res in pool.gather() if overlap else pool.collect(cfg.round_steps):
                buf.add(res)
                env_steps += int(res["env_steps"])
                episodes += len(res["ep_success"])
                recent["success"] += res["ep_success"].tolist()
                recent["collision"] += res["ep_collision"].tolist()
                recent["hard"] += res["ep_hard"].tolist()
            for k in recent:
                del recent[k][:-5000]
            pool.set_actor(_actor_state(sac))
            if time.time() - last_bar > (5 if not bar.disable else 120):
                bar.update(int(time.time() - last_bar))
                bar.set_postfix(upd=updates, steps=env_steps, ep=episodes)
                if bar.disable:  # not a terminal: a status line every two minutes instead of the bar
                    print(f"progress: {minutes():.1f} min, {updates} updates, {env_steps} env steps, "
                          f"{episodes} episodes", flush=True)  # fmt: skip
                last_bar = time.time()
        evaluate_and_log()
    finally:
        bar.close()
        pool.close()
    print(
        f"done: {updates} updates, {env_steps} env steps, best val (mean success, single) {best}", flush=True
    )
    return run / "best_actor.pt"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlinbt.policy.train", description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--seed", type=int, default=None, help="override the config's seed")
    ap.add_argument("--collectors", type=int, default=1, help="local collector processes (default 1)")
    add_ray_argument(ap)  # the collectors as Ray actors (vlinbt.cluster.collectors); the learner stays here
    ap.add_argument("--device", default=None, help="learner device (cpu, cuda); overrides the config")
    ap.add_argument("--run-dir", default=None, help="override the config's run_dir")
    ap.add_argument("--max-minutes", type=float, default=None, help="override the config's max_minutes")
    ap.add_argument("--resume", action="store_true", help="continue from RUN_DIR/last.pt")
    ap.add_argument(
        "--ship", action="store_true", help="only copy RUN_DIR/best_actor.pt to the shipped checkpoint"
    )
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
        over = {k: v for k, v in (("seed", args.seed), ("device", args.device), ("run_dir", args.run_dir),
                                  ("max_minutes", args.max_minutes)) if v is not None}  # fmt: skip
        cfg = replace(cfg, **over)
        if args.collectors < 1:
            raise ConfigError(f"--collectors {args.collectors}: expected at least 1")
        if args.ship:
            print(ship(cfg.run_dir, args.config))
            return 0
        pool_factory = None
        if args.ray is not None:
            import_ray()  # without the cluster extra: the install line
            from vlinbt.cluster.collectors import RayCollectorPool

            def pool_factory(config: dict, seed: int, n: int) -> RayCollectorPool:
                return RayCollectorPool(config, seed, n, args.ray)

        train(cfg, args.resume, args.config, collectors=args.collectors, pool_factory=pool_factory)
    except VlinbtError as exc:
        print(f"vlinbt.policy.train: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Train the reach planner: expert demonstrations -> BC/DAgger -> SAC with a BC term (decentralised MA-SAC).

``python -m vlinbt.policy.train --config configs/policy/train.json [--resume]``

Two processes, one thread each: a collector steps batches of dual- and single-arm WsReach episodes,
executes either the collision-aware IK expert (demonstration episodes) or the current student actor
(sampled actions), and labels every visited state with the expert's action (DAgger); the learner fills a
replay buffer with per-arm transitions and runs SAC updates whose actor loss is BC on the expert labels
plus, after ``sac_start_min``, the normalised SAC objective. Every ``eval_every_min`` the learner runs the
deterministic actor on held-out val tasks, appends to ``curves.csv``, and keeps ``best_actor.pt``
(highest dual-arm success, then single-arm). It stops by itself at ``max_minutes`` or ``stop_at_utc``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import datetime as dt
import json
import multiprocessing as mp
import queue
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch

from vlinbt.errors import ConfigError, VlinbtError
from vlinbt.policy.dataset import generate
from vlinbt.policy.env import ReachConfig, VecReach
from vlinbt.policy.evaluate import ActorController, run_tasks
from vlinbt.policy.expert import CollisionAwareExpert
from vlinbt.policy.features import FRAME_DIM, HISTORY
from vlinbt.policy.model import (
    SAC,
    Actor,
    NetConfig,
    SACConfig,
    load_actor,
    save_actor,
    widen_inputs,
    zero_departures,
)
from vlinbt.policy.task_sampler import TaskGenerator, WsReachConfig
from vlinbt.policy.training_run import Replay, load_training_state, plot_curves, ship
from vlinbt.sim.panda import MAX_DELTA_Q

__all__ = ["TrainConfig", "load_config", "train", "main", "ship", "load_training_state"]


@dataclass
class TrainConfig:
    """Everything a training run needs; JSON files in configs/policy/ fill these fields."""

    run_dir: str = "runs/policy/default"
    seed: int = 0
    dual_envs: int = 12
    """Dual-arm episodes the collector steps together."""
    single_envs: int = 4
    """Single-arm episodes the collector steps together."""
    buffer_size: int = 250_000
    """Per-arm transitions kept (oldest dropped)."""
    batch_size: int = 256
    min_buffer: int = 5_000
    """Transitions before learning starts."""
    expert_frac_start: float = 1.0
    """Share of episodes the expert executes at the start (pure demonstrations)."""
    expert_frac_end: float = 0.2
    """... decaying linearly to this share (keeps complete successful demonstrations coming)."""
    expert_decay_min: float = 20.0
    """Minutes over which the expert share decays."""
    critic_start_min: float = 10.0
    """Minutes before critic updates begin (BC first: it is cheaper and does most of the work)."""
    sac_start_min: float = 30.0
    """Minutes before the SAC objective enters the actor loss."""
    weights_every: int = 200
    """Updates between weight pushes to the collector."""
    eval_every_min: float = 4.0
    eval_dual_tasks: int = 100
    eval_single_tasks: int = 50
    max_minutes: float = 80.0
    stop_at_utc: str = ""
    """HH:MM (UTC, today): hard stop, whichever comes first with max_minutes."""
    init_sac: str = ""
    """Warm start (new run): a run's ``last.pt`` whose actor, critics and optimisers start this run."""
    init_actor: str = ""
    """Warm start (new run): an actor checkpoint (``save_actor`` format) loaded over the actor."""
    expert: dict = field(default_factory=dict)
    """Keyword options of the teacher, ``CollisionAwareExpert`` (e.g. ``{"plan": false, "repair": false,
    "yield_rule": "farther"}``: no RRT detours, no repaired goal branches, right of way by distance)."""
    sac: SACConfig = field(default_factory=SACConfig)
    net: NetConfig = field(default_factory=NetConfig)
    reach: ReachConfig = field(default_factory=ReachConfig)
    tasks: WsReachConfig = field(default_factory=WsReachConfig)


def _fill(cls, data: dict, where: str):
    names = {f.name: f for f in fields(cls)}
    kw = {}
    for k, v in data.items():
        if k not in names:
            raise ConfigError(f"{where}: unknown key {k!r} (expected one of {sorted(names)})")
        sub = {"sac": SACConfig, "net": NetConfig, "reach": ReachConfig, "tasks": WsReachConfig}.get(k)
        if sub is not None and cls is TrainConfig:
            kw[k] = _fill(sub, v, f"{where}.{k}")
        elif isinstance(v, list):
            kw[k] = tuple(v)
        else:
            kw[k] = v
    return cls(**kw)


def load_config(path: str | Path) -> TrainConfig:
    """Read a JSON training config; ConfigError names the file and the bad key."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    cfg = _fill(TrainConfig, data, str(path))
    if "rng" in cfg.expert:
        raise ConfigError(f"{path}: expert: rng is the trainer's (set seed instead)")
    try:  # a bad option or value fails here, naming the file, not later in the collector process
        CollisionAwareExpert(1, 2, **cfg.expert)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: expert: {exc}") from None
    return cfg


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


# ----------------------------------------------------------------------------------------------- collector
def _collector(cfg: TrainConfig, data_q: mp.Queue, weights_q: mp.Queue, stop: mp.Event, t0: float) -> None:
    torch.set_num_threads(1)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 99]))
    gens = {
        n: TaskGenerator(
            WsReachConfig(**{**asdict(cfg.tasks), "n_arms": n}), np.random.default_rng(rng.integers(1 << 31))
        )
        for n in (1, 2)
    }
    groups = []
    for n, e in ((2, cfg.dual_envs), (1, cfg.single_envs)):
        if e > 0:
            groups.append((n, VecReach(e, n, cfg.reach), CollisionAwareExpert(e, n, rng=rng, **cfg.expert)))
    actor = Actor(cfg.net)
    actor.eval()
    expert_ep = {}
    episodes = 0

    def expert_share() -> float:
        frac = min(1.0, (time.time() - t0) / 60.0 / max(cfg.expert_decay_min, 1e-6))
        return cfg.expert_frac_start + (cfg.expert_frac_end - cfg.expert_frac_start) * frac

    def new_task(n: int, env: VecReach, ex: CollisionAwareExpert, i: int) -> None:
        task = gens[n].task()
        one = type("T", (), {k: v[None] for k, v in task.items()})
        env.set_task(i, one, 0)
        ex.reset(np.array([i]))
        expert_ep[(n, i)] = rng.uniform() < expert_share()

    for n, env, ex in groups:
        for i in range(env.n_envs):
            new_task(n, env, ex, i)
    have_weights = False
    while not stop.is_set():
        try:
            while True:
                actor.load_state_dict(weights_q.get_nowait())
                have_weights = True
        except queue.Empty:
            pass
        for n, env, ex in groups:
            obs = env.obs()
            a_exp = ex.act(env) / MAX_DELTA_Q
            if have_weights:
                with torch.no_grad():
                    a_stu = actor.sample(torch.from_numpy(obs.reshape(-1, HISTORY, FRAME_DIM)))[0].numpy()
                a_stu = a_stu.reshape(env.n_envs, n, 7).astype(float)
            else:
                a_stu = a_exp
            use_exp = np.array([expert_ep[(n, i)] for i in range(env.n_envs)])
            a = np.where(use_exp[:, None, None], a_exp, a_stu)
            nobs, r, done, info = env.step(a * MAX_DELTA_Q)
            batch = {
                "obs": obs.reshape(-1, HISTORY, FRAME_DIM),
                "next": nobs[:, :, -1].reshape(-1, FRAME_DIM),
                "act": a.reshape(-1, 7).astype(np.float32),
                "expert": a_exp.reshape(-1, 7).astype(np.float32),
                "rew": r.reshape(-1),
                # Overtime is a time limit, not a terminal state: bootstrap through it.
                "done": np.repeat((info["success"] | info["collision"]).astype(np.float32), n),
            }
            stats = None
            fin = np.flatnonzero(done)
            if len(fin):
                stats = {
                    "arms": n,
                    "success": info["success"][fin].tolist(),
                    "expert": use_exp[fin].tolist(),
                    "collision": info["collision"][fin].tolist(),
                }
            data_q.put((batch, stats))
            for i in fin:
                episodes += 1
                new_task(n, env, ex, i)
    for _, env, _ in groups:
        env.close()


# ----------------------------------------------------------------------------------------------- learner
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


def train(cfg: TrainConfig, resume: bool = False, config_path: str = "") -> Path:
    """Run training until the time budget ends; returns the path of the best actor checkpoint."""
    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.json").write_text(json.dumps(asdict(cfg), indent=2))
    t_start = time.time()
    deadline = _deadline(cfg, t_start)
    sac = SAC(cfg.net, cfg.sac)
    updates, samples, best = 0, 0, (-1.0, -1.0)
    minutes_offset = 0.0
    if not (resume and (run / "last.pt").is_file()):
        _warm_start(sac, cfg)
    if resume and (run / "last.pt").is_file():
        blob = load_training_state(run / "last.pt", "--resume")
        sac.load_state_dict(blob["sac"])
        updates, samples, best = blob["updates"], blob["samples"], tuple(blob["best"])
        minutes_offset = blob["minutes"]
        print(f"resumed at {updates} updates, {minutes_offset:.1f} min", flush=True)
    # Held-out tasks: the val split, fixed by seed, never trained on.
    val = generate(
        WsReachConfig(**{**asdict(cfg.tasks), "n_arms": 2}), cfg.eval_dual_tasks, cfg.seed, "val", workers=1
    )
    val1 = val.subset(slice(0, cfg.eval_single_tasks)).arms(1)
    ctx = mp.get_context("spawn")
    data_q, weights_q, stop = ctx.Queue(maxsize=64), ctx.Queue(), ctx.Event()
    t0_collector = t_start - minutes_offset * 60
    proc = ctx.Process(target=_collector, args=(cfg, data_q, weights_q, stop, t0_collector), daemon=True)
    proc.start()
    if updates or cfg.init_sac or cfg.init_actor:
        weights_q.put(sac.actor.state_dict())
    buf = Replay(cfg.buffer_size)
    csv_path = run / "curves.csv"
    header = [
        "minutes", "updates", "samples", "episodes", "train/expert_success", "train/student_success",
        "eval/dual_success", "eval/dual_collision", "eval/single_success", "eval/median_pos_error_m",
        "loss/bc", "loss/critic", "q/mean",
    ]  # fmt: skip
    if not (resume and csv_path.is_file()):
        with csv_path.open("w", newline="") as f:
            csv.writer(f).writerow(header)
    ep_stats = {"expert": [], "student": []}
    losses: dict[str, list[float]] = {}
    next_eval = time.time() + cfg.eval_every_min * 60
    episodes = 0
    from tqdm import tqdm

    bar = tqdm(total=int(deadline - time.time()), unit="s", file=sys.stderr, mininterval=10)
    last_bar = time.time()

    def minutes() -> float:
        return minutes_offset + (time.time() - t_start) / 60.0

    def evaluate_and_log() -> None:
        nonlocal best
        sac.actor.eval()
        d = run_tasks(val, lambda e, n: ActorController(sac.actor), 100, cfg.reach)
        s = run_tasks(val1, lambda e, n: ActorController(sac.actor), 100, cfg.reach)
        sac.actor.train()
        mean = {k: float(np.mean(v)) if v else float("nan") for k, v in losses.items()}
        ex = ep_stats["expert"][-500:]
        st = ep_stats["student"][-500:]
        row = [
            f"{minutes():.2f}", updates, samples, episodes,
            f"{np.mean(ex) if ex else float('nan'):.3f}", f"{np.mean(st) if st else float('nan'):.3f}",
            f"{d['success_rate']:.3f}", f"{d['collision_rate']:.3f}", f"{s['success_rate']:.3f}",
            f"{d['median_pos_error_m']:.4f}",
            f"{mean.get('loss/bc', float('nan')):.5f}", f"{mean.get('loss/critic', float('nan')):.5f}",
            f"{mean.get('q/mean', float('nan')):.4f}",
        ]  # fmt: skip
        losses.clear()
        with csv_path.open("a", newline="") as f:
            csv.writer(f).writerow(row)
        print(" ".join(f"{h}={v}" for h, v in zip(header, row)), flush=True)
        score = (d["success_rate"], s["success_rate"])
        meta = {
            "minutes": minutes(),
            "updates": updates,
            "samples": samples,
            "val_dual": d,
            "val_single": s,
            "config": config_path,
        }
        save_actor(run / "last_actor.pt", sac.actor, meta)
        if score > best:
            best = score
            save_actor(run / "best_actor.pt", sac.actor, meta)
        torch.save(
            {
                "sac": sac.state_dict(),
                "updates": updates,
                "samples": samples,
                "best": list(best),
                "minutes": minutes(),
            },
            run / "last.pt",
        )
        plot_curves(csv_path, run / "curves.png")

    try:
        while time.time() < deadline:
            got = 0
            while True:
                try:
                    batch, stats = data_q.get(timeout=0.0 if got or buf.n >= cfg.min_buffer else 1.0)
                except queue.Empty:
                    break
                buf.add(batch)
                samples += len(batch["rew"])
                got += 1
                if stats is not None:
                    for ok, ex in zip(stats["success"], stats["expert"]):
                        ep_stats["expert" if ex else "student"].append(float(ok))
                        episodes += 1
                if got > 32:
                    break
            if buf.n < cfg.min_buffer:
                continue
            m = minutes()
            for _ in range(8):
                b = buf.sample(rng, cfg.batch_size)
                out = sac.update(
                    b,
                    critic=m >= cfg.critic_start_min,
                    q_weight=cfg.sac.q_weight if m >= cfg.sac_start_min else 0.0,
                )
                for k, v in out.items():
                    losses.setdefault(k, []).append(v)
                updates += 1
                if updates % cfg.weights_every == 0:
                    weights_q.put(sac.actor.state_dict())
            if time.time() >= next_eval:
                evaluate_and_log()
                next_eval = time.time() + cfg.eval_every_min * 60
            if time.time() - last_bar > 10:
                bar.update(int(time.time() - last_bar))
                bar.set_postfix(
                    upd=updates, smp=samples, bc=f"{np.mean(losses.get('loss/bc', [np.nan])[-50:]):.4f}"
                )
                last_bar = time.time()
        evaluate_and_log()
    finally:
        stop.set()
        bar.close()
        # Drain so the collector's queue feeder can exit, then wait for it.
        end = time.time() + 20
        while proc.is_alive() and time.time() < end:
            with contextlib.suppress(queue.Empty):
                data_q.get(timeout=0.5)
        if proc.is_alive():
            proc.terminate()
        proc.join(5)
    print(f"done: {updates} updates, {samples} samples, best (dual, single) val success {best}", flush=True)
    return run / "best_actor.pt"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlinbt.policy.train", description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--resume", action="store_true", help="continue from RUN_DIR/last.pt")
    ap.add_argument(
        "--ship", action="store_true", help="only copy RUN_DIR/best_actor.pt to the shipped checkpoint"
    )
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
        if args.ship:
            print(ship(cfg.run_dir, args.config))
            return 0
    except VlinbtError as exc:
        print(f"vlinbt.policy.train: {exc}", file=sys.stderr)
        return 2
    train(cfg, args.resume, args.config)
    return 0


if __name__ == "__main__":
    sys.exit(main())

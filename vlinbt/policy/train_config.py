"""The training run's configuration: ``TrainConfig`` and its JSON loader (files in configs/policy/)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

from vlinbt.errors import ConfigError
from vlinbt.policy.env import ReachConfig
from vlinbt.policy.model import NetConfig, SACConfig
from vlinbt.policy.task_sampler import WsReachConfig

__all__ = ["TrainConfig", "load_config", "config_from_dict"]


@dataclass
class TrainConfig:
    """Everything a training run needs; JSON files in configs/policy/ fill these fields."""

    run_dir: str = "runs/policy/default"
    seed: int = 0
    device: str = "cpu"
    """Where the learner's networks live (``cuda`` when present); collectors always run on CPU."""
    dual_envs: int = 128
    """Dual-arm episodes one collector steps together."""
    single_envs: int = 32
    """Single-arm episodes one collector steps together."""
    collisions: str = "capsule"
    """Collision checks of the training env (``VecReach``): ``capsule`` (capsule broad phase, meshes on
    the flagged scenes: the meshes' answers), ``mesh`` or ``capsule_only`` (a proxy)."""
    static_pool: int = 3000
    """Static training tasks drawn once per run (``task_sampler``; cached in RUN_DIR)."""
    dynamic_pool: int = 300
    """Training tasks with moving targets (``target_motion.draw_schedules``) drawn once per run."""
    dynamic_frac: float = 0.3
    """Share of dual-arm episodes drawn from the dynamic pool."""
    hard_frac: float = 0.3
    """Share of episodes replaying a hard task: one the current policy failed or passed within
    ``hard_margin`` of contact (capsule clearance)."""
    hard_margin: float = 0.02
    hard_keep: int = 2000
    """Hard tasks remembered per collector (oldest forgotten)."""
    round_steps: int = 1024
    """Env steps each collector runs per round (between two weight pushes)."""
    updates_per_round: int = 24
    """Learner updates per round (the learner runs them while the collectors step)."""
    actor_start_updates: int = 3000
    """Critic-only updates before the actor moves (the zero residual is kept until the critic knows it)."""
    buffer_size: int = 250_000
    """Per-arm transitions kept (oldest dropped)."""
    batch_size: int = 256
    min_buffer: int = 5_000
    """Transitions before learning starts."""
    expert_frac_start: float = 0.0
    """BC/DAgger option (``sac.bc_weight`` > 0): share of episodes the expert executes at the start ..."""
    expert_frac_end: float = 0.0
    """... decaying linearly to this share."""
    expert_decay_min: float = 20.0
    """Minutes over which the expert share decays."""
    critic_start_min: float = 0.0
    """Minutes before critic updates begin."""
    sac_start_min: float = 0.0
    """Minutes before the SAC objective enters the actor loss."""
    weights_every: int = 200
    """(legacy BC/DAgger runs; the RL recipe pushes weights every round)"""
    eval_every_min: float = 5.0
    eval_dual_tasks: int = 100
    eval_dynamic_tasks: int = 100
    eval_single_tasks: int = 50
    max_minutes: float = 80.0
    stop_at_utc: str = ""
    """HH:MM (UTC, today): hard stop, whichever comes first with max_minutes."""
    init_sac: str = ""
    """Warm start (new run): a run's ``last.pt`` whose actor, critics and optimisers start this run."""
    init_actor: str = ""
    """Warm start (new run): an actor checkpoint (``save_actor`` format) loaded over the actor."""
    expert: dict = field(default_factory=dict)
    """Keyword options of the teacher, ``CollisionAwareExpert`` (BC/DAgger option only)."""
    sac: SACConfig = field(default_factory=SACConfig)
    net: NetConfig = field(default_factory=NetConfig)
    reach: ReachConfig = field(default_factory=ReachConfig)
    tasks: WsReachConfig = field(default_factory=WsReachConfig)


_SUB = {"sac": SACConfig, "net": NetConfig, "reach": ReachConfig, "tasks": WsReachConfig}


def _fill(cls, data: dict, where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected an object, got {type(data).__name__}")
    names = {f.name: f for f in fields(cls)}
    kw = {}
    for k, v in data.items():
        if k not in names:
            raise ConfigError(f"{where}: unknown key {k!r} (expected one of {sorted(names)})")
        sub = _SUB.get(k)
        if sub is not None and cls is TrainConfig:
            kw[k] = v if isinstance(v, sub) else _fill(sub, v, f"{where}.{k}")
        elif isinstance(v, list):
            kw[k] = tuple(v)
        else:
            kw[k] = v
    return cls(**kw)


def config_from_dict(data: dict, where: str = "config") -> TrainConfig:
    """A TrainConfig from a plain dict (``dataclasses.asdict`` of one, or a JSON file's object)."""
    cfg = _fill(TrainConfig, data, where)
    if cfg.collisions not in ("capsule", "mesh", "capsule_only"):
        raise ConfigError(
            f"{where}: collisions: expected 'capsule', 'mesh' or 'capsule_only', got {cfg.collisions!r}"
        )
    if cfg.sac.bc_weight > 0 and cfg.collisions == "capsule_only":
        raise ConfigError(
            f"{where}: the BC/DAgger option (sac.bc_weight > 0) needs collisions 'mesh' (the expert checks meshes)"
        )
    return cfg


def load_config(path: str | Path) -> TrainConfig:
    """Read a JSON training config; ConfigError names the file and the bad key."""
    from vlinbt.policy.expert import CollisionAwareExpert

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    cfg = config_from_dict(data, str(path))
    if "rng" in cfg.expert:
        raise ConfigError(f"{path}: expert: rng is the trainer's (set seed instead)")
    try:  # a bad option or value fails here, naming the file, not later in the collector process
        CollisionAwareExpert(1, 2, **cfg.expert)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: expert: {exc}") from None
    return cfg

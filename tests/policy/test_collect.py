"""RolloutCollector: the interface a collector pool calls, deterministic by (config, seed, index)."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest

from vlinbt.errors import ConfigError
from vlinbt.policy.collect import EPISODE_KEYS, TRANSITION_KEYS, RolloutCollector
from vlinbt.policy.features import FRAME_DIM, HISTORY
from vlinbt.policy.model import NetConfig, SACConfig
from vlinbt.policy.train import load_config
from vlinbt.policy.train_config import TrainConfig, config_from_dict


def _cfg(tmp_path) -> dict:
    cfg = TrainConfig(
        run_dir=str(tmp_path), dual_envs=4, single_envs=2, static_pool=8, dynamic_pool=2,
        sac=SACConfig(bc_weight=0.0), net=NetConfig(residual=True, embed=16, hidden=16),
    )  # fmt: skip
    return asdict(cfg)


def test_collect_returns_transitions_and_is_deterministic(tmp_path):
    cfg = _cfg(tmp_path)
    a, b = RolloutCollector(cfg, 3, 0), RolloutCollector(cfg, 3, 0)
    a.set_actor(None)
    b.set_actor(None)
    ra, rb = a.collect(30), b.collect(30)
    assert int(ra["env_steps"]) >= 30 and ra["env_steps"].shape == ()
    n = ra["rew"].shape[0]
    assert ra["obs"].shape == (n, HISTORY, FRAME_DIM) and ra["next"].shape == (n, FRAME_DIM)
    assert ra["act"].shape == (n, 7) and np.abs(ra["act"]).max() <= 1.0
    assert set(TRANSITION_KEYS + EPISODE_KEYS) <= set(ra)
    for k in TRANSITION_KEYS:
        assert np.array_equal(ra[k], rb[k]), k
    other = RolloutCollector(cfg, 3, 1).collect(30)  # another index: other episodes
    assert not np.array_equal(other["obs"], ra["obs"])
    state = {k: v.numpy() * 0.5 for k, v in a.actor.state_dict().items()}
    a.set_actor(state)
    a.set_actor(None)  # back to the zero residual
    assert all(np.array_equal(v.numpy(), a._zero[k].numpy()) for k, v in a.actor.state_dict().items())
    for c in (a, b):
        c.close()


def test_a_primed_collector_collects_what_an_unprimed_one_does(tmp_path):
    """Searching the pool's starts first (in batches) changes nothing but where the starts come from."""
    cfg = _cfg(tmp_path)
    primed, plain = RolloutCollector(cfg, 3, 0), RolloutCollector(cfg, 3, 0, prime=False)
    ra, rb = primed.collect(40), plain.collect(40)
    for k in TRANSITION_KEYS + EPISODE_KEYS:
        assert np.array_equal(ra[k], rb[k]), k
    for g in primed.groups:  # every episode, the first ones included, started from the cache
        assert len(g.env._starts) == 10 and g.env.starts_reused >= g.env.n_envs
    assert primed.prime_s > 0.0 and plain.prime_s < primed.prime_s
    for c in (primed, plain):
        c.close()


def test_reach_config_loads_and_bad_values_name_the_key(tmp_path):
    cfg = load_config("configs/policy/reach.json")
    assert cfg.net.residual and cfg.sac.bc_weight == 0.0 and cfg.collisions == "capsule"
    with pytest.raises(ConfigError, match="collisions"):
        config_from_dict({"collisions": "spheres"})
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"sac": {"nope": 1}}))
    with pytest.raises(ConfigError, match=r"bad\.json\.sac: unknown key 'nope'"):
        load_config(bad)

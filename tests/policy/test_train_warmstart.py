"""A new training run can start from an earlier actor / SAC state (init_actor, init_sac)."""

from __future__ import annotations

import pytest
import torch

from vlinbt.errors import ConfigError
from vlinbt.policy.model import SAC, NetConfig, SACConfig, save_actor
from vlinbt.policy.train import TrainConfig, _warm_start


def _same(a: dict, b: dict) -> bool:
    return all(torch.equal(a[k], b[k]) for k in a)


def test_init_actor_and_init_sac_load_the_given_weights(tmp_path):
    torch.manual_seed(0)
    src = SAC(NetConfig(), SACConfig())
    torch.save({"sac": src.state_dict(), "updates": 7}, tmp_path / "last.pt")
    other = SAC(NetConfig(), SACConfig())
    save_actor(tmp_path / "actor.pt", other.actor)
    dst = SAC(NetConfig(), SACConfig())
    assert not _same(dst.critic.state_dict(), src.critic.state_dict())
    _warm_start(dst, TrainConfig(init_sac=str(tmp_path / "last.pt"), init_actor=str(tmp_path / "actor.pt")))
    assert _same(dst.critic.state_dict(), src.critic.state_dict())
    assert _same(dst.actor.state_dict(), other.actor.state_dict())  # init_actor is applied last


def test_missing_init_sac_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="init_sac"):
        _warm_start(SAC(NetConfig(), SACConfig()), TrainConfig(init_sac=str(tmp_path / "nope.pt")))


def test_expert_options_reach_the_teacher_and_unknown_ones_name_the_file(tmp_path):
    import json

    from vlinbt.policy.train import load_config

    good = tmp_path / "good.json"
    good.write_text(json.dumps({"expert": {"plan": False, "repair": False, "yield_rule": "farther"}}))
    assert load_config(good).expert == {"plan": False, "repair": False, "yield_rule": "farther"}
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"expert": {"plan": False, "detour": True}}))
    with pytest.raises(ConfigError, match=r"bad\.json: expert: .*detour"):
        load_config(bad)
    bad.write_text(json.dumps({"expert": {"yield_rule": "oldest"}}))
    with pytest.raises(ConfigError, match=r"bad\.json: expert: yield_rule 'oldest'"):
        load_config(bad)


def test_a_residual_run_warm_started_from_a_direct_actor_starts_straight(tmp_path):
    """init_actor of a direct actor into a residual run keeps the encoder and hidden layers and zeroes
    the mean rows, so the first student episodes follow the observed straight goal step."""
    torch.manual_seed(1)
    src = SAC(NetConfig(), SACConfig())
    save_actor(tmp_path / "actor.pt", src.actor)
    dst = SAC(NetConfig(residual=True), SACConfig())
    _warm_start(dst, TrainConfig(init_actor=str(tmp_path / "actor.pt"), net=NetConfig(residual=True)))
    a, b = dst.actor.state_dict(), src.actor.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a if not k.startswith("body.4"))
    assert not dst.actor.body[-1].weight[:7].any() and not dst.actor.body[-1].bias[:7].any()
    assert torch.equal(dst.actor.body[-1].weight[7:], src.actor.body[-1].weight[7:])  # log-std rows kept

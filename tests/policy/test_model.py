"""SAC updates learn, and actor checkpoints round-trip or fail with a CheckpointError naming the file."""

from __future__ import annotations

import pytest
import torch

from vlinbt.errors import CheckpointError
from vlinbt.policy.features import FRAME_DIM, HISTORY
from vlinbt.policy.model import SAC, Actor, NetConfig, SACConfig, load_actor, save_actor


def _batch(b: int = 32) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {
        "obs": torch.randn(b, HISTORY, FRAME_DIM, generator=g),
        "next_obs": torch.randn(b, HISTORY, FRAME_DIM, generator=g),
        "act": torch.rand(b, 7, generator=g) * 2 - 1,
        "expert": torch.rand(b, 7, generator=g) * 2 - 1,
        "rew": torch.randn(b, generator=g),
        "done": torch.zeros(b),
    }


def test_one_sac_update_changes_actor_and_critic_and_moves_target_slowly():
    sac = SAC(NetConfig(embed=32, hidden=32), SACConfig(q_weight=0.5))
    before = [p.clone() for p in (*sac.actor.parameters(), *sac.critic.parameters())]
    target_before = [p.clone() for p in sac.critic_target.parameters()]
    out = sac.update(_batch())
    after = list((*sac.actor.parameters(), *sac.critic.parameters()))
    assert all(not torch.equal(a, b) for a, b in zip(before, after) if a.numel() > 1)
    moved = [float((a - b).abs().max()) for a, b in zip(target_before, sac.critic_target.parameters())]
    assert max(moved) > 0
    assert {"loss/critic", "loss/bc", "loss/actor", "q/mean"} <= set(out)


def test_bc_updates_pull_the_actor_mean_toward_the_expert():
    sac = SAC(NetConfig(embed=32, hidden=32), SACConfig(actor_lr=3e-3))
    b = _batch()
    first = sac.update(b, critic=False)["loss/bc"]
    for _ in range(100):
        last = sac.update(b, critic=False)["loss/bc"]
    assert last < 0.3 * first


def test_actor_checkpoint_round_trip_gives_identical_actions(tmp_path):
    actor = Actor(NetConfig(embed=32, hidden=32))
    path = tmp_path / "a.pt"
    save_actor(path, actor, {"note": "x"})
    loaded, meta = load_actor(path)
    obs = _batch(4)["obs"]
    assert torch.equal(actor.mean_action(obs), loaded.mean_action(obs))
    assert meta == {"note": "x"}


def test_missing_checkpoint_raises_checkpoint_error_naming_the_path(tmp_path):
    with pytest.raises(CheckpointError, match="nope.pt.*not found"):
        load_actor(tmp_path / "nope.pt")


def test_corrupt_checkpoint_raises_checkpoint_error(tmp_path):
    path = tmp_path / "bad.pt"
    path.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="bad.pt"):
        load_actor(path)


def test_checkpoint_of_another_format_is_rejected(tmp_path):
    path = tmp_path / "other.pt"
    torch.save({"weights": 1}, path)
    with pytest.raises(CheckpointError, match="expected format"):
        load_actor(path)


def test_weights_of_the_wrong_shape_are_rejected(tmp_path):
    path = tmp_path / "shape.pt"
    save_actor(path, Actor(NetConfig(embed=32, hidden=32)))
    blob = torch.load(path, weights_only=True)
    blob["net"]["hidden"] = 64  # claims a wider network than the weights hold
    torch.save(blob, path)
    with pytest.raises(CheckpointError, match="do not fit"):
        load_actor(path)


def test_observation_size_mismatch_is_rejected(tmp_path):
    path = tmp_path / "obs.pt"
    save_actor(path, Actor(NetConfig(embed=32, hidden=32)))
    blob = torch.load(path, weights_only=True)
    blob["net"]["frame_dim"] = FRAME_DIM + 1
    torch.save(blob, path)
    with pytest.raises(CheckpointError, match="observation shape"):
        load_actor(path)


def test_numpy_inference_path_matches_the_torch_actor():
    from vlinbt.policy.inference import NumpyActor

    actor = Actor(NetConfig(embed=32, hidden=32))
    with torch.no_grad():
        actor.body[-1].weight.mul_(20)  # push outputs away from zero so a mismatch would show
    obs = _batch(6)["obs"]
    np_out = NumpyActor(actor).mean_action(obs.numpy())
    assert float(abs(np_out - actor.mean_action(obs).detach().numpy()).max()) < 1e-5


def test_widening_the_observation_keeps_the_learned_function():
    from vlinbt.policy.model import widen_inputs

    old = Actor(NetConfig(frame_dim=FRAME_DIM - 5, embed=32, hidden=32))
    sd = {k: v.clone() for k, v in old.state_dict().items()}
    assert widen_inputs(sd, FRAME_DIM)
    new = Actor(NetConfig(embed=32, hidden=32))
    new.load_state_dict(sd)
    obs = _batch(4)["obs"]
    assert torch.allclose(new.mean_action(obs), old.mean_action(obs[..., : FRAME_DIM - 5]), atol=1e-6)


def test_off_line_labels_weigh_more_in_the_bc_loss():
    """Labels that leave the observed straight goal step (the avoidance decisions) get bc_avoid_weight."""
    from vlinbt.policy.features import OBS

    b = _batch(32)
    straight = b["obs"][:, -1, OBS.goal_step].clamp(-1, 1)
    b["obs"][:, -1, OBS.goal_step] = straight
    b["expert"] = straight.clone()
    b["expert"][:8] = -straight[:8]  # a quarter of the labels are decisions off the straight line
    plain = SAC(NetConfig(embed=32, hidden=32), SACConfig())
    weighted = SAC(NetConfig(embed=32, hidden=32), SACConfig(bc_avoid_weight=4.0))
    weighted.actor.load_state_dict(plain.actor.state_dict())
    with torch.no_grad():
        mean = plain.actor.mean_action(b["obs"])
    per = ((mean - b["expert"]) ** 2).sum(-1)
    w = torch.ones(32)
    w[:8] = 5.0
    out = weighted.update(b, critic=False)
    assert out["bc/off_line_share"] == pytest.approx(0.25)
    assert out["loss/actor"] == pytest.approx(float((w * per).sum() / w.sum()), rel=1e-5)
    assert out["loss/bc"] == pytest.approx(float(per.mean()), rel=1e-5)


def _goal_step_batch(b: int = 8) -> torch.Tensor:
    """Observations whose straight goal step is a valid one (largest joint +-1), as the tracker writes it."""
    from vlinbt.policy.features import OBS

    obs = _batch(b)["obs"]
    step = torch.randn(b, 7, generator=torch.Generator().manual_seed(3))
    step = step / step.abs().amax(-1, keepdim=True)
    obs[:, :, OBS.goal_step] = step[:, None]
    return obs


def test_a_residual_actor_with_zeroed_departures_goes_straight_to_the_goal():
    """The skip connection: a residual actor whose mean rows are zero outputs the observed straight
    goal step (x 0.995), whatever its encoder computes; a direct actor with the same weights does not."""
    from vlinbt.policy.features import OBS
    from vlinbt.policy.model import zero_departures

    obs = _goal_step_batch()
    res = Actor(NetConfig(embed=32, hidden=32, residual=True))
    zero_departures(res)
    straight = obs[:, -1, OBS.goal_step]
    torch.testing.assert_close(res.mean_action(obs), 0.995 * straight, atol=1e-5, rtol=0)
    direct = Actor(NetConfig(embed=32, hidden=32))
    direct.load_state_dict(res.state_dict())
    assert float((direct.mean_action(obs) - 0.995 * straight).abs().max()) > 0.5


def test_numpy_inference_path_matches_a_residual_actor_and_the_flag_round_trips(tmp_path):
    from vlinbt.policy.inference import NumpyActor

    actor = Actor(NetConfig(embed=32, hidden=32, residual=True))
    with torch.no_grad():
        actor.body[-1].weight.mul_(20)
    obs = _goal_step_batch(6)
    np_out = NumpyActor(actor).mean_action(obs.numpy())
    assert float(abs(np_out - actor.mean_action(obs).detach().numpy()).max()) < 1e-5
    save_actor(tmp_path / "r.pt", actor)
    back, _ = load_actor(tmp_path / "r.pt")
    assert back.cfg.residual
    torch.testing.assert_close(back.mean_action(obs), actor.mean_action(obs))


def test_a_residual_actor_needs_the_goal_block():
    from vlinbt.policy.features import OBS

    with pytest.raises(ValueError, match="IK goal block"):
        Actor(NetConfig(frame_dim=OBS.goal_step.start, residual=True))


@pytest.mark.parametrize("start_log_std, direction", [(-3.0, 1), (0.5, -1)])
def test_a_tuned_temperature_moves_toward_the_target_entropy(start_log_std, direction):
    """Entropy below the target (a narrow actor) raises alpha; above it (a wide one) lowers it."""
    cfg = SACConfig(q_weight=1.0, alpha=0.01, target_entropy=-3.5, alpha_lr=1e-2, init_log_std=start_log_std)
    sac = SAC(NetConfig(embed=32, hidden=32), cfg)
    assert float(sac.actor.body[-1].bias[7:].mean()) == pytest.approx(start_log_std)
    for _ in range(20):
        out = sac.update(_batch())
    assert direction * (out["alpha"] - 0.01) > 0
    assert {"alpha", "entropy"} <= set(out)


def test_the_tuned_temperature_round_trips_with_the_run_state():
    cfg = SACConfig(q_weight=1.0, alpha=0.01, target_entropy=-3.5, alpha_lr=1e-2)
    sac = SAC(NetConfig(embed=32, hidden=32), cfg)
    for _ in range(5):
        sac.update(_batch())
    again = SAC(NetConfig(embed=32, hidden=32), cfg)
    again.load_state_dict(sac.state_dict())
    assert again.alpha == pytest.approx(sac.alpha) and again.alpha != pytest.approx(0.01)
    fixed = SAC(NetConfig(embed=32, hidden=32), SACConfig(alpha=0.002))
    fixed.update(_batch())
    assert fixed.alpha == pytest.approx(0.002)  # no target: the temperature stays put

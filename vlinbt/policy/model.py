"""Networks of the reach planner: LSTM state encoder, SAC actor, twin critics; shipped-checkpoint IO.

Each arm is one agent with shared parameters (decentralised MA-SAC): the encoder reads that arm's
two-frame history (oldest first) and yields a 256-d embedding; the actor maps it to a tanh-squashed
Gaussian over normalised joint steps (x MAX_DELTA_Q); the critics have their own encoder.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from vlinbt.errors import CheckpointError
from vlinbt.policy.features import FRAME_DIM, HISTORY, OBS

__all__ = [
    "NetConfig",
    "SACConfig",
    "Encoder",
    "Actor",
    "Critic",
    "SAC",
    "CHECKPOINT_FORMAT",
    "save_actor",
    "load_actor",
    "widen_inputs",
    "goal_prior",
    "zero_departures",
]

CHECKPOINT_FORMAT = "vlinbt-reach-actor-v1"
LOG_STD_MIN, LOG_STD_MAX = -6.0, 1.0
_OFF_LINE = 0.05  # normalised joint step: a label this far from the straight goal step is a decision
_PRIOR_SCALE = 0.995  # keeps atanh finite where the straight step's largest joint is exactly 1


@dataclass
class NetConfig:
    """Network sizes (stored in every checkpoint, checked on load)."""

    frame_dim: int = FRAME_DIM
    history: int = HISTORY
    embed: int = 256
    """LSTM hidden size = state embedding per arm."""
    hidden: int = 256
    """Width of the two MLP layers of actor and critics."""
    act_dim: int = 7
    residual: bool = False
    """Offset the Gaussian's mean by ``goal_prior`` (the observed straight goal step, pre-tanh): a skip
    connection from that input to the output, so the network learns departures from the straight line
    (residual policy learning) and a zero output goes straight to the tracker's IK goal. Needs a frame
    with the IK goal block; checkpoints without the key are direct actors."""


def goal_prior(obs):
    """atanh(0.995 x the current frame's straight goal step): the pre-tanh mean that makes a residual
    actor's zero output the straight step (works on torch tensors and numpy arrays)."""
    step = obs[:, -1, OBS.goal_step] * _PRIOR_SCALE
    return torch.atanh(step) if isinstance(step, torch.Tensor) else np.arctanh(step)


@dataclass
class SACConfig:
    """SAC with a behaviour-cloning term (TD3+BC style) so fine-tuning keeps the demonstrated skill."""

    gamma: float = 0.98
    tau: float = 0.005
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha: float = 0.001
    """Entropy temperature (Ha et al. use 0.001); the fixed value, or the start when ``target_entropy``
    is set."""
    target_entropy: float | None = None
    """Tune the temperature (standard SAC: minimise -log(alpha) x (log pi + target)) so the policy's
    entropy stays near this many nats per arm action; None keeps ``alpha`` fixed."""
    alpha_lr: float = 3e-4
    init_log_std: float = -3.0
    """The actor's starting exploration, log std of the pre-tanh Gaussian (the bias of its std rows)."""
    bc_weight: float = 1.0
    """Weight of the MSE between the actor's mean and the expert label."""
    q_weight: float = 0.0
    """Weight of the normalised SAC objective in the actor loss (0 = pure BC/DAgger)."""
    bc_avoid_weight: float = 0.0
    """Extra BC weight on labels that leave the straight line to the observed IK goal (retract, hold,
    detour: the rare decisions that avoid collisions); 0 = every label counts the same."""
    prior_weight: float = 0.0
    """Weight of the mean squared residual (the residual actor's pre-tanh departure from the prior):
    keeps the learned actor near the analytic prior where the critic sees no gain."""
    q_normalise: bool = True
    """Divide the SAC objective by the batch's mean |Q| (TD3+BC style; invariant to the reward scale)."""


class Encoder(nn.Module):
    """LSTM over an arm's frame history -> embedding (B, embed).

    It reads the first ``frame_dim`` columns of each frame: a network trained before blocks were
    appended to the layout (``OBS.widths``) takes current observations unchanged.
    """

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.frame_dim = cfg.frame_dim
        self.lstm = nn.LSTM(cfg.frame_dim, cfg.embed, batch_first=True)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        out, _ = self.lstm(obs[..., : self.frame_dim])
        return out[:, -1]


def _mlp(i: int, h: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, o))


class Actor(nn.Module):
    """obs (B, history, frame_dim) -> tanh-Gaussian over normalised actions in [-1, 1]^7."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        if cfg.residual and not OBS.holds(OBS.goal_step, cfg.frame_dim):
            raise ValueError(f"a residual actor needs the IK goal block (frame_dim > {OBS.goal_step.start})")
        self.cfg = cfg
        self.enc = Encoder(cfg)
        self.body = _mlp(cfg.embed, cfg.hidden, 2 * cfg.act_dim)
        with torch.no_grad():  # start nearly deterministic: exploration noise comes from SAC's std later
            self.body[-1].bias[cfg.act_dim :].fill_(-3.0)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, log_std = self.body(self.enc(obs)).chunk(2, dim=-1)
        if self.cfg.residual:
            mu = mu + goal_prior(obs)
        return mu, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic normalised action tanh(mu)."""
        return torch.tanh(self.forward(obs)[0])

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action, log-prob, tanh(mu)) with the reparameterisation trick."""
        mu, log_std = self.forward(obs)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / std) ** 2 - log_std - 0.9189385).sum(-1)
        logp = logp - torch.log(1 - a.pow(2) + 1e-6).sum(-1)
        return a, logp, torch.tanh(mu)


class Critic(nn.Module):
    """Twin Q heads over one critic encoder: (obs, action) -> (q1, q2)."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.enc = Encoder(cfg)
        self.q1 = _mlp(cfg.embed + cfg.act_dim, cfg.hidden, 1)
        self.q2 = _mlp(cfg.embed + cfg.act_dim, cfg.hidden, 1)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([self.enc(obs), act], dim=-1)
        return self.q1(x)[:, 0], self.q2(x)[:, 0]


class SAC:
    """Actor, twin critics with a Polyak target, and one update step on a batch of arm transitions."""

    def __init__(self, net: NetConfig, cfg: SACConfig) -> None:
        self.net, self.cfg = net, cfg
        self.actor = Actor(net)
        with torch.no_grad():
            self.actor.body[-1].bias[net.act_dim :].fill_(cfg.init_log_std)
        self.critic = Critic(net)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr)
        self.log_alpha = torch.tensor(float(np.log(cfg.alpha)), requires_grad=cfg.target_entropy is not None)
        self.alpha_opt = (
            torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr) if cfg.target_entropy is not None else None
        )

    @property
    def alpha(self) -> float:
        """The entropy temperature now (``cfg.alpha`` unless it is tuned)."""
        return float(self.log_alpha.detach().exp())

    def update(
        self,
        batch: dict[str, torch.Tensor],
        *,
        critic: bool = True,
        q_weight: float | None = None,
        actor: bool = True,
    ) -> dict[str, float]:
        """One gradient step (``actor=False``: the critic's only). Batch keys: obs, act, rew, next_obs,
        done, expert (actions normalised)."""
        c = self.cfg
        qw = c.q_weight if q_weight is None else q_weight
        out: dict[str, float] = {}
        if critic:
            with torch.no_grad():
                a2, logp2, _ = self.actor.sample(batch["next_obs"])
                t1, t2 = self.critic_target(batch["next_obs"], a2)
                y = batch["rew"] + c.gamma * (1 - batch["done"]) * (torch.min(t1, t2) - self.alpha * logp2)
            q1, q2 = self.critic(batch["obs"], batch["act"])
            lc = ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean()
            self.critic_opt.zero_grad()
            lc.backward()
            self.critic_opt.step()
            with torch.no_grad():
                for p, pt in zip(self.critic.parameters(), self.critic_target.parameters()):
                    pt.mul_(1 - c.tau).add_(p, alpha=c.tau)
            out["loss/critic"] = float(lc.detach())
        if not actor or (qw <= 0 and c.bc_weight <= 0 and c.prior_weight <= 0):
            return out  # critic-only update (the actor waits for the critic)
        a, logp, mean = self.actor.sample(batch["obs"])
        per = ((mean - batch["expert"]) ** 2).sum(-1)
        bc = per.mean()
        loss = torch.zeros((), device=bc.device)
        if c.bc_weight > 0 and c.bc_avoid_weight > 0 and OBS.holds(OBS.goal_step, self.net.frame_dim):
            straight = batch["obs"][:, -1, OBS.goal_step]
            off = ((batch["expert"] - straight).abs().amax(-1) > _OFF_LINE).float()
            w = 1.0 + c.bc_avoid_weight * off
            loss = c.bc_weight * (w * per).sum() / w.sum()
            out["bc/off_line_share"] = float(off.mean())
        elif c.bc_weight > 0:
            loss = c.bc_weight * bc
        if c.prior_weight > 0 and self.net.residual:
            mu = self.actor.forward(batch["obs"])[0]
            res = ((mu - goal_prior(batch["obs"])) ** 2).sum(-1).mean()
            loss = loss + c.prior_weight * res
            out["loss/residual"] = float(res.detach())
        if qw > 0:
            q1, q2 = self.critic(batch["obs"], a)
            q = torch.min(q1, q2)
            obj = (self.alpha * logp - q).mean()
            if c.q_normalise:
                obj = obj / q.abs().mean().detach().clamp(min=1e-3)
            loss = loss + qw * obj
            out["q/mean"] = float(q.mean().detach())
        if loss.requires_grad:
            self.actor_opt.zero_grad()
            loss.backward()
            self.actor_opt.step()
        if self.alpha_opt is not None:
            la = -(self.log_alpha * (logp.detach() + c.target_entropy)).mean()
            self.alpha_opt.zero_grad()
            la.backward()
            self.alpha_opt.step()
            out["alpha"] = self.alpha
            out["entropy"] = float(-logp.detach().mean())
        out["loss/bc"] = float(bc.detach())
        out["loss/actor"] = float(loss.detach())
        return out

    def to(self, device: str) -> SAC:
        """Move the networks (and so the optimisers' future state) to ``device``."""
        for m in (self.actor, self.critic, self.critic_target):
            m.to(device)
        if self.log_alpha.device != torch.device(device):
            self.log_alpha = self.log_alpha.detach().to(device).requires_grad_(self.alpha_opt is not None)
            if self.alpha_opt is not None:
                self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=self.cfg.alpha_lr)
        return self

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "log_alpha": float(self.log_alpha.detach()),
            "alpha_opt": self.alpha_opt.state_dict() if self.alpha_opt is not None else None,
        }

    def load_state_dict(self, sd: dict) -> None:
        """Restore a run; observation blocks added since are zero-initialised (optimisers then restart)."""
        widened = False
        for k in ("actor", "critic", "critic_target"):
            widened |= widen_inputs(sd[k], self.net.frame_dim)
        self.actor.load_state_dict(sd["actor"])
        self.critic.load_state_dict(sd["critic"])
        self.critic_target.load_state_dict(sd["critic_target"])
        if not widened:
            self.actor_opt.load_state_dict(sd["actor_opt"])
            self.critic_opt.load_state_dict(sd["critic_opt"])
        if "log_alpha" in sd:  # runs saved before the temperature was tuned keep cfg.alpha
            with torch.no_grad():
                self.log_alpha.fill_(sd["log_alpha"])
            if self.alpha_opt is not None and sd.get("alpha_opt") is not None:
                self.alpha_opt.load_state_dict(sd["alpha_opt"])


def widen_inputs(state: dict, frame_dim: int) -> bool:
    """Zero-pad LSTM input weights of a state dict to ``frame_dim`` inputs (new blocks appended last).

    The widened network computes exactly the old function (new inputs start with zero weight), so a
    run can gain observation blocks without losing what it learned. Returns whether anything changed.
    """
    changed = False
    for key, w in list(state.items()):
        if key.endswith("lstm.weight_ih_l0") and w.shape[1] < frame_dim:
            pad = torch.zeros(w.shape[0], frame_dim - w.shape[1], dtype=w.dtype)
            state[key] = torch.cat([w, pad], dim=1)
            changed = True
    return changed


def zero_departures(actor: Actor) -> None:
    """Zero the output rows of the mean in a residual actor's last layer: it then goes straight to
    the IK goal whatever it was trained on before (a warm start from a direct actor keeps its
    encoder and hidden layers)."""
    with torch.no_grad():
        last = actor.body[-1]
        last.weight[: actor.cfg.act_dim].zero_()
        last.bias[: actor.cfg.act_dim].zero_()


def save_actor(path: str | Path, actor: Actor, meta: dict | None = None) -> None:
    """Write the deployable actor (a few MB): format tag, network config, weights, metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": CHECKPOINT_FORMAT,
        "net": asdict(actor.cfg),
        "actor": actor.state_dict(),
        "meta": meta or {},
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)  # atomic: a reader never sees half a file


def load_actor(path: str | Path) -> tuple[Actor, dict]:
    """Read a checkpoint written by ``save_actor``; CheckpointError names the path and what was expected."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(
            f"{path}: checkpoint not found (expected a {CHECKPOINT_FORMAT} file written by save_actor)"
        )
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for truncated/garbage files
        raise CheckpointError(
            f"{path}: not a readable torch checkpoint ({type(exc).__name__}: {exc})"
        ) from None
    if not isinstance(blob, dict) or blob.get("format") != CHECKPOINT_FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise CheckpointError(f"{path}: expected format {CHECKPOINT_FORMAT!r}, found {got!r}")
    try:
        net = NetConfig(**blob["net"])
    except TypeError as exc:
        raise CheckpointError(f"{path}: bad 'net' config ({exc})") from None
    if net.frame_dim not in OBS.widths or net.history != HISTORY:
        raise CheckpointError(
            f"{path}: observation shape ({net.history}, {net.frame_dim}) does not match this code's "
            f"({HISTORY}, one of {OBS.widths}, current {FRAME_DIM}); retrain or use a matching checkpoint"
        )
    actor = Actor(net)
    try:
        actor.load_state_dict(blob["actor"])
    except (RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path}: actor weights do not fit the network ({first})") from None
    actor.eval()
    return actor, blob.get("meta", {})

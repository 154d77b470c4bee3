"""What a training run writes and reads besides the networks' updates: the replay buffer of per-arm
transitions, the training state file (``last.pt``), the curves plot, and shipping a run's best actor as
the default checkpoint.
"""

from __future__ import annotations

import csv
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import torch

from vlinbt.errors import CheckpointError
from vlinbt.policy.features import FRAME_DIM, HISTORY
from vlinbt.policy.inference import DEFAULT_CHECKPOINT
from vlinbt.policy.model import load_actor

__all__ = ["Replay", "load_training_state", "plot_curves", "ship"]


class Replay:
    """Per-arm transitions; next_obs is rebuilt from obs[1:] + the stored next frame."""

    def __init__(self, size: int) -> None:
        self.size, self.n, self.ptr = size, 0, 0
        self.obs = np.zeros((size, HISTORY, FRAME_DIM), np.float32)
        self.next = np.zeros((size, FRAME_DIM), np.float32)
        self.act = np.zeros((size, 7), np.float32)
        self.expert = np.zeros((size, 7), np.float32)
        self.rew = np.zeros(size, np.float32)
        self.done = np.zeros(size, np.float32)

    def add(self, b: dict[str, np.ndarray]) -> None:
        k = len(b["rew"])
        idx = (self.ptr + np.arange(k)) % self.size
        self.obs[idx], self.next[idx], self.act[idx] = b["obs"], b["next"], b["act"]
        self.expert[idx], self.rew[idx], self.done[idx] = (
            np.clip(b["expert"], -0.995, 0.995),
            b["rew"],
            b["done"],
        )
        self.ptr = (self.ptr + k) % self.size
        self.n = min(self.n + k, self.size)

    def sample(self, rng: np.random.Generator, bs: int) -> dict[str, torch.Tensor]:
        i = rng.integers(0, self.n, bs)
        obs = self.obs[i]
        nxt = np.concatenate([obs[:, 1:], self.next[i][:, None]], axis=1)
        t = torch.from_numpy
        return {
            "obs": t(obs),
            "next_obs": t(nxt),
            "act": t(self.act[i]),
            "expert": t(self.expert[i]),
            "rew": t(self.rew[i]),
            "done": t(self.done[i]),
        }


def plot_curves(csv_path: Path, png_path: Path) -> None:
    """Success and collision rates (left) and losses and throughput (right) of a run's curves.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(csv_path.open()))
    if not rows:
        return
    x = [float(r["minutes"]) for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    rates = [k for k in rows[0] if k.startswith("eval/") or k in ("train/success", "train/collision")]
    for key in rates:
        ax[0].plot(x, [float(r[key]) for r in rows], label=key, marker=".")
    ax[0].set_xlabel("minutes")
    ax[0].set_ylim(0, 1.02)
    ax[0].legend(fontsize=7)
    ax[0].grid(alpha=0.3)
    for key in ("loss/bc", "loss/critic", "loss/residual", "env_steps_per_s", "updates_per_s"):
        if key in rows[0]:
            ys = [float(r[key]) for r in rows]
            if any(np.isfinite(ys)) and max(y for y in ys if np.isfinite(y)) > 0:
                ax[1].semilogy(x, [max(y, 1e-6) for y in ys], label=key, marker=".")
    ax[1].set_xlabel("minutes")
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png_path, dpi=90)
    plt.close(fig)


def load_training_state(path: Path, what: str) -> dict:
    """A training state file (``last.pt``: SAC networks, optimisers, counters) loaded with
    ``weights_only=True``: tensors and plain values only, so a crafted file cannot run code. Anything else
    is a CheckpointError naming ``what`` and the file."""
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(
            f"{what}: {path} holds more than tensors and plain values; refused to load it ({first})"
        ) from None
    except (OSError, RuntimeError, EOFError, ValueError) as exc:
        raise CheckpointError(f"{what}: cannot read {path} ({type(exc).__name__}: {exc})"[:400]) from None
    if not isinstance(blob, dict) or not isinstance(blob.get("sac"), dict):
        raise CheckpointError(f"{what}: {path} is not a training state (no 'sac' entry)")
    return blob


def ship(run_dir: str, config_path: str, dest: Path | None = None) -> Path:
    """Copy RUN_DIR/best_actor.pt to the shipped checkpoint with a JSON sidecar (config, command, metrics)."""
    dest = dest or DEFAULT_CHECKPOINT
    src = Path(run_dir) / "best_actor.pt"
    _, meta = load_actor(src)  # refuses a corrupt file before it replaces the shipped one
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dest)
    shutil.copyfile(config_path, dest.parent / "train.json")
    sidecar = {
        "checkpoint": dest.name,
        "produced_by": f"python -m vlinbt.policy.train --config {config_path}",
        "shipped_by": f"python -m vlinbt.policy.train --config {config_path} --ship",
        "config_file": "train.json",
        "run_dir": run_dir,
        "selected": "highest held-out val success (dual, then single) among periodic evaluations",
        **{k: meta.get(k) for k in ("minutes", "updates", "samples", "val_dual", "val_single")},
    }
    dest.with_suffix(".json").write_text(json.dumps(sidecar, indent=2) + "\n")
    return dest

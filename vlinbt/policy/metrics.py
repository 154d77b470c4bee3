"""The figures every reach controller's evaluation reports (``vlinbt.policy.evaluate``, the RRT baseline)."""

from __future__ import annotations

import numpy as np

__all__ = ["outcome_metrics"]


def outcome_metrics(n, n_arms, succ, coll, pos_err, ang_err, steps) -> dict:
    """The figures every controller's evaluation reports, from per-task outcome arrays (``steps``: the
    episode's length, the step of success for a successful one)."""
    succ = np.asarray(succ, dtype=bool)
    steps = np.asarray(steps, dtype=float)
    return {
        "tasks": int(n),
        "arms": int(n_arms),
        "success_rate": float(succ.mean()),
        "collision_rate": float(coll.mean()),
        "median_pos_error_m": float(np.median(pos_err)),
        "mean_pos_error_m": float(pos_err.mean()),
        "median_orient_error_rad": float(np.median(ang_err)),
        "mean_steps": float(steps.mean()),
        # Over the successful episodes only (None when none succeeded).
        "mean_steps_to_success": float(steps[succ].mean()) if succ.any() else None,
    }

"""The two analytic local reach controllers, baselines for the learned actor: ``DLSController``
(damped least squares on the pose error) and ``IKInterpController`` (PyBullet-style one-shot IK, then
joint interpolation). Both work in each arm's base frame on batches of arms.
"""

from __future__ import annotations

import numpy as np

from vlinbt.policy import kinematics as kin
from vlinbt.policy.joint_paths import scale_step

__all__ = ["DLSController", "IKInterpController"]


class DLSController:
    """Damped-least-squares Jacobian control on the grasp pose error."""

    def __init__(self, gain: float = 1.0, damping: float = 0.05) -> None:
        self.gain, self.damping = gain, damping

    def act(self, q: np.ndarray, p_t: np.ndarray, r_t: np.ndarray) -> np.ndarray:
        jac, p, r = kin.jacobian(q)
        ep, er = kin.pose_error(p, r, p_t, r_t)
        e = np.concatenate([ep, er], axis=1) * self.gain
        jjt = jac @ jac.transpose(0, 2, 1) + np.eye(6) * self.damping**2
        dq = (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, e[..., None]))[..., 0]
        return scale_step(dq)


class IKInterpController:
    """One IK solve per goal (seeded at the start joints), then straight joint interpolation toward it."""

    def __init__(self, rows: int, iters: int = 100) -> None:
        self.iters = iters
        self.goal = np.zeros((rows, 7))
        self.has_goal = np.zeros(rows, dtype=bool)
        self.last_target = np.full((rows, 3), np.nan)

    def reset(self, rows: np.ndarray | slice) -> None:
        self.has_goal[rows] = False

    def act(self, q: np.ndarray, p_t: np.ndarray, r_t: np.ndarray) -> np.ndarray:
        moved = np.linalg.norm(p_t - self.last_target, axis=1) > 1e-6
        need = ~self.has_goal | moved | np.isnan(self.last_target[:, 0])
        if np.any(need):
            g, _, _ = kin.solve_ik(p_t[need], r_t[need], q[need], iters=self.iters, null_gain=0.0)
            self.goal[need] = g
            self.has_goal[need] = True
            self.last_target[need] = p_t[need]
        return scale_step(self.goal - q)

"""Learned reach planning for the Pandas: WsReach dataset, Gymnasium env, SAC + LSTM, inference, RRT baseline.

Importing this package registers ``gymnasium.make("vlinbt/WsReach-v0")``. The behaviours use only
``ReachPolicy`` from ``vlinbt.policy.inference`` (behind ``vlinbt.ports.MotionPlanner``, through
``vlinbt.motion``).
"""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_ID"]

ENV_ID = "vlinbt/WsReach-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="vlinbt.policy.env:WsReachEnv")

"""``Robots``: what behaviours and motion planners may know and command of the arms (``vlinbt.ports.RobotIO``).

Proprioception (joint states, grasp-frame pose), joint and gripper targets, each arm's own inverse
kinematics and contact sensing; nothing else of the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from vlinbt.sim import panda

__all__ = ["Contact", "Robots"]


@dataclass
class Contact:
    """A contact that counts as a collision: which arm link touches what (``other``'s link)."""

    arm: str
    link: int
    other: str
    other_link: int


class Robots:
    """What the behaviours may know and command of the arms: proprioception and joint/gripper targets."""

    def __init__(self, world):  # the vlinbt.sim.world.World it is a face of
        self._w = world
        self.names = list(world.arm_names)

    def state(self, arm: str) -> panda.ArmState:
        """Joints, grasp-frame pose and link positions; read once per physics step and shared (read-only
        arrays: a caller that wants to change one takes a copy)."""
        w = self._w
        cached = w._state_this_step(arm)
        if cached is not None:
            return cached
        s = panda.read_arm_state(w.client, w.bodies[arm])
        for v in (s.base_pos, s.base_quat, s.q, s.ee_pos, s.ee_quat, s.link_positions):
            v.setflags(write=False)
        w._states[arm] = (w.step_count, s)
        return s

    def states(self) -> list[panda.ArmState]:
        return [self.state(a) for a in self.names]

    def set_joint_targets(self, arm: str, q) -> None:
        self._w._command(arm, np.clip(np.asarray(q, float), panda.JOINT_LOWER, panda.JOINT_UPPER))

    def move_by(self, arm: str, dq) -> None:
        """Command the measured joints plus a bounded change (the policy's action)."""
        dq = np.clip(np.asarray(dq, float), -panda.MAX_DELTA_Q, panda.MAX_DELTA_Q)
        self.set_joint_targets(arm, self.state(arm).q + dq)

    def hold(self, arm: str) -> None:
        self.set_joint_targets(arm, self.state(arm).q)

    def set_gripper(self, arm: str, width: float) -> None:
        """Target opening between the fingers (0 closed .. 0.08 open)."""
        self._w._finger_target[arm] = float(np.clip(width / 2.0, 0.0, panda.FINGER_OPEN))
        self._w._apply_commands([arm])

    def finger_width(self, arm: str) -> float:
        return self.state(arm).finger_width

    def finger_force(self, arm: str) -> float:
        """Summed normal force on the two fingers from anything else (a tactile reading)."""
        body = self._w.bodies[arm]
        total = 0.0
        for f in panda.FINGER_JOINTS:
            for cp in p.getContactPoints(bodyA=body, linkIndexA=f, physicsClientId=self._w.client):
                if cp[2] != body:
                    total += cp[9]
        return total

    def inverse_kinematics(self, arm: str, pos, quat, iterations: int = 60) -> np.ndarray:
        """Joint configuration placing this arm's grasp frame at (pos, quat), from its own kinematic
        model seeded at the current joints (the arm's controller knows its model; this is no world state)."""
        w, body = self._w, self._w.bodies[arm]
        q0 = self.state(arm).q
        sol = p.calculateInverseKinematics(
            body,
            panda.EE_LINK,
            list(pos),
            list(quat),
            lowerLimits=panda.JOINT_LOWER.tolist() + [0, 0],
            upperLimits=panda.JOINT_UPPER.tolist() + [0.04, 0.04],
            jointRanges=(panda.JOINT_UPPER - panda.JOINT_LOWER).tolist() + [0.04, 0.04],
            restPoses=q0.tolist() + [0.02, 0.02],
            maxNumIterations=iterations,
            residualThreshold=1e-5,
            physicsClientId=w.client,
        )
        return np.clip(np.array(sol[:7]), panda.JOINT_LOWER, panda.JOINT_UPPER)

    def collisions(self) -> list[Contact]:
        """Contact sensing for every arm: the contacts that count as collisions (see World.collisions)."""
        return self._w.collisions()

    def contacts(self, arm: str) -> list[str]:
        """Contact sensing: "link N - what" for each colliding contact of this arm (see World.collisions)."""
        return [f"link {c.link} - {c.other}" for c in self._w.collisions() if c.arm == arm]

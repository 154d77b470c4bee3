"""A headless PyBullet world of Pandas on a desk plane, used only to check collisions.

Poses come from ``vlinbt.policy.kinematics`` (numpy); PyBullet answers one question: does any arm touch
itself, another arm or the desk (z = 0)? Several independent copies of the scene share one client, so
that one ``CollisionWorld`` checks a whole batch of environments.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from vlinbt.policy.kinematics import matrix_to_quat
from vlinbt.sim.panda import ARM_JOINTS, STRUCTURAL_SELF_PAIRS, load_panda

__all__ = ["CollisionWorld", "IGNORED_SELF_PAIRS", "LineChecker", "shared_line_checker"]

# the Panda's structural self-overlap (panda_link7 / panda_hand) is not a collision; load_panda already
# leaves it out of collision detection, this keeps a body loaded without that filter right too
IGNORED_SELF_PAIRS = frozenset(STRUCTURAL_SELF_PAIRS) | {(b, a) for a, b in STRUCTURAL_SELF_PAIRS}
_JOINTS = list(ARM_JOINTS)


class CollisionWorld:
    """``copies`` independent scenes of ``n_arms`` Pandas each, checked in one DIRECT client.

    Each Panda's collision meshes cost ~50 MB in PyBullet, so only one physical scene exists; the copies
    are logical (their bases and joints are stored) and ``collisions`` loads each copy in turn. Checking
    is linear in the number of bodies either way, so this costs no speed.
    """

    def __init__(self, n_arms: int, copies: int = 1) -> None:
        self.n_arms = n_arms
        self.copies = copies
        self.client = p.connect(p.DIRECT)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        self.plane = p.createMultiBody(0, plane, physicsClientId=self.client)
        self.body = [load_panda(self.client, [0, 0.4 * a, 0], [0, 0, 0, 1]) for a in range(n_arms)]
        self.bodies = np.tile(np.array(self.body), (copies, 1))  # same physical body for every copy
        self._arm_of = {b: a for a, b in enumerate(self.body)}
        info = p.getDynamicsInfo(self.body[0], -1, physicsClientId=self.client)
        self._inertial = (list(info[3]), list(info[4]))
        self.present = np.ones((copies, n_arms), dtype=bool)
        self._base = [[None] * n_arms for _ in range(copies)]  # inertial-frame (pos, quat) per arm
        self._q = np.zeros((copies, n_arms, 7))
        self._loaded = -1  # which copy the physical bodies show now
        for c in range(copies):
            self.set_bases(
                c, np.array([[0, 0.4 * a, 0] for a in range(n_arms)]), np.tile([0, 0, 0, 1.0], (n_arms, 1))
            )
        self._load(0)

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        if self.client >= 0:
            p.disconnect(self.client)
            self.client = -1

    def set_bases(
        self, copy: int, base_pos: np.ndarray, base_quat: np.ndarray, n_active: int | None = None
    ) -> None:
        """Place the arms of one copy; arms beyond ``n_active`` are parked far away and never collide."""
        n_active = self.n_arms if n_active is None else n_active
        for a in range(self.n_arms):
            if a < n_active:
                pos, quat = list(np.asarray(base_pos[a], float)), list(np.asarray(base_quat[a], float))
            else:
                pos, quat = [0.0, 0.0, -50.0 - 5.0 * a], [0.0, 0.0, 0.0, 1.0]
            # resetBasePositionAndOrientation places the base's inertial frame, which in panda.urdf
            # sits 5 cm above the link frame; convert so the link frame lands on the requested pose.
            self._base[copy][a] = p.multiplyTransforms(pos, quat, self._inertial[0], self._inertial[1])
            self.present[copy, a] = a < n_active
        if copy == self._loaded:
            self._load(copy, force=True)

    def set_q(self, copy: int, arm: int, q: np.ndarray) -> None:
        """Set one arm's joints (fingers stay open)."""
        self._q[copy, arm] = q
        if copy == self._loaded:
            self._apply_q(arm, q)

    def _apply_q(self, arm: int, q: np.ndarray) -> None:
        # One multi-DoF call per arm is ~5x cheaper than seven resetJointState calls.
        p.resetJointStatesMultiDof(
            self.body[arm], _JOINTS, [[float(v)] for v in q], physicsClientId=self.client
        )

    def _load(self, copy: int, force: bool = False) -> None:
        if copy == self._loaded and not force:
            return
        for a in range(self.n_arms):
            pos, quat = self._base[copy][a]
            p.resetBasePositionAndOrientation(self.body[a], pos, quat, physicsClientId=self.client)
            self._apply_q(a, self._q[copy, a])
        self._loaded = copy

    def _hits(self) -> np.ndarray:
        p.performCollisionDetection(physicsClientId=self.client)
        hit = np.zeros(self.n_arms, dtype=bool)
        for cp in p.getContactPoints(physicsClientId=self.client):
            if cp[8] >= 0.0:  # within the contact margin but not touching
                continue
            a_body, b_body, a_link, b_link = cp[1], cp[2], cp[3], cp[4]
            if a_body == self.plane or b_body == self.plane:
                arm_body, arm_link = (b_body, b_link) if a_body == self.plane else (a_body, a_link)
                if arm_link == -1:  # the base stands on the desk
                    continue
                hit[self._arm_of[arm_body]] = True
            elif a_body == b_body:
                if (a_link, b_link) in IGNORED_SELF_PAIRS:
                    continue
                hit[self._arm_of[a_body]] = True
            else:
                hit[self._arm_of[a_body]] = True
                hit[self._arm_of[b_body]] = True
        return hit

    def collisions(self, copies: np.ndarray | None = None) -> np.ndarray:
        """Per copy and arm, whether that arm is in collision now: (copies, n_arms) bool.

        With ``copies`` given, only those are checked (the other rows are False).
        """
        hit = np.zeros((self.copies, self.n_arms), dtype=bool)
        order = range(self.copies) if copies is None else np.asarray(copies).ravel()
        for c in order:
            self._load(int(c), force=int(c) != self._loaded)
            hit[c] = self._hits()
        return hit


class LineChecker:
    """Mesh collision checks of straight joint lines: does an arm moving from q0 to g touch itself, the
    desk or another arm moving along its own line at the same pace?

    ``GoalTracker`` uses it to verify the IK branch it chose (as a planning scene checks a motion with the
    robot's collision meshes). The line is sampled every ``spacing`` rad of the largest joint (at most
    ``max_samples`` samples); the other arm is where it is after the same number of control steps.
    """

    def __init__(self, spacing: float = 0.1, max_samples: int = 40) -> None:
        self.spacing, self.max_samples = spacing, max_samples
        self.world = CollisionWorld(2, 1)
        self.checks = 0

    def close(self) -> None:
        self.world.close()

    def hits(
        self,
        base: np.ndarray,
        q0: np.ndarray,
        g: np.ndarray,
        other: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> bool:
        """True if the line q0 -> g of the arm at ``base`` (4, 4) collides; ``other``: (base (4, 4),
        q0 (7,), g (7,)) of the other arm (g = q0: it holds still), or None."""
        bases = [base] if other is None else [base, other[0]]
        pos = np.array([b[:3, 3] for b in bases] + [[0.0, 0.0, -50.0]] * (2 - len(bases)))
        quat = np.array(
            [matrix_to_quat(b[:3, :3]) for b in bases] + [[0.0, 0.0, 0.0, 1.0]] * (2 - len(bases))
        )
        self.world.set_bases(0, pos, quat, n_active=len(bases))
        d = g - q0
        span = float(np.abs(d).max())
        m = int(np.clip(np.ceil(span / self.spacing), 1, self.max_samples))
        if other is not None:
            do = other[2] - other[1]
            span_o = max(float(np.abs(do).max()), 1e-9)
        for f in np.linspace(0.0, 1.0, m + 1)[1:]:
            self.world.set_q(0, 0, q0 + d * f)
            if other is not None:  # as far along its line as the same number of control steps takes it
                self.world.set_q(0, 1, other[1] + do * min(1.0, f * span / span_o))
            self.checks += 1
            if self.world.collisions()[0, 0]:
                return True
        return False


_SHARED: list[LineChecker] = []


def shared_line_checker() -> LineChecker:
    """One ``LineChecker`` per process (its PyBullet client holds two Pandas' meshes, ~100 MB)."""
    if not _SHARED:
        _SHARED.append(LineChecker())
    return _SHARED[0]

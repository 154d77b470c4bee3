"""The moves the executor makes itself: the prelude that parks every arm out of the shared workspace and
the overhead view, the back-off after a collision, and the hand kept clear of the other arms while its
chain waits for them."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import py_trees

from vlinbt.behaviours import Reach, TargetSpec
from vlinbt.behaviours.clearance import KeepClear
from vlinbt.geometry import top_down_quat
from vlinbt.ports import RobotIO
from vlinbt.sim.world import ArmConfig
from vlinbt.tree_builder import AwaitSteps

__all__ = ["park_poses", "park_all", "back_off", "keep_clear_while_waiting"]

PARK_FORWARD_M = 0.25  # ahead of the base
PARK_OUTWARD_M = 0.17  # toward the arm's own side of the desk
PARK_HEIGHT_M = 0.38


def park_poses(arms: list[ArmConfig]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per arm a grasp-frame pose (position, quaternion xyzw) ahead of and outward of its base, gripper down."""
    return {
        a.name: (
            np.array(
                [
                    a.base[0] + PARK_FORWARD_M,
                    a.base[1] + (PARK_OUTWARD_M if a.base[1] > 0 else -PARK_OUTWARD_M),
                    PARK_HEIGHT_M,
                ]
            ),
            top_down_quat(0.0),
        )
        for a in arms
    }


def park_all(arms: list[str]) -> py_trees.behaviour.Behaviour:
    """Every arm to its parking pose (``RunContext.park_poses``) at once."""
    return py_trees.composites.Parallel(
        "park arms",
        policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True),
        children=[
            Reach(f"park {a}", a, TargetSpec("park", True), tolerance=0.05, orient_tolerance=0.3)
            for a in arms
        ],
    )


def back_off(robots: RobotIO, step: Callable[[], None], lift_m: float = 0.05, ticks: int = 12) -> None:
    """After a collision, move each touching arm straight up a little (``step()`` advances one control
    step) so the next plan starts free."""
    r = robots
    arms = {c.arm for c in r.collisions()}
    goals = {a: (r.state(a).ee_pos + np.array([0.0, 0.0, lift_m]), r.state(a).ee_quat) for a in arms}
    for _ in range(ticks):
        for a, (pos, quat) in goals.items():
            r.move_by(a, r.inverse_kinematics(a, pos, quat) - r.state(a).q)
        step()
    for a in arms:
        r.hold(a)


def keep_clear_while_waiting(root: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour:
    """Each wait of an arm's chain for other chains' steps (``AwaitSteps``) in ``root`` runs beside a
    ``KeepClear`` of its arm, in a Parallel that ends when the wait does: an arm that waits keeps its hand
    out of the way of the arms it waits for. Returns ``root`` (changed in place; a bare wait is wrapped
    and returned)."""
    waits = [n for n in root.iterate() if isinstance(n, AwaitSteps)]
    for wait in waits:
        parent = wait.parent
        both = py_trees.composites.Parallel(
            f"{wait.arm} waits clear",
            policy=py_trees.common.ParallelPolicy.SuccessOnSelected([wait], synchronise=True),
        )
        if parent is not None:
            parent.replace_child(wait, both)
        both.add_children([wait, KeepClear(f"keep {wait.arm} clear", wait.arm)])
        if parent is None:
            return both
    return root

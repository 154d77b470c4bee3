"""Two arms pressed together count as a collision in the run report, though the solver holds them ~1e-5 m
apart and the robots' contact sensing (1 mm deep or more) misses them; each pressed pair counts once."""

from __future__ import annotations

import numpy as np

from vlinbt.executor.collisions import count_collisions
from vlinbt.executor.report import RunReport
from vlinbt.scenario import load_scenario
from vlinbt.sim import World
from vlinbt.sim.panda import HOME_Q
from vlinbt.sim.world import ARM_PRESS_N


class _Events:
    def __init__(self) -> None:
        self.texts: list[str] = []

    def event(self, kind: str, text: str, level: str = "INFO") -> None:
        self.texts.append(f"{kind}: {text}")


def test_arms_driven_into_each_other_are_pressed_together_and_counted_once():
    sc = load_scenario("dynamic_pick_place", seed=0)
    # the wrist's structural overlap left out of physics: the swing then meets without a 1 mm deep contact
    sc.world.wrist_overlap_contact = False
    w = World(sc.world)
    try:
        q = HOME_Q.copy()
        for _ in range(90):  # both arms swung toward each other, then held there
            q[0] = min(q[0] + 0.03, 1.3)
            w.robots.set_joint_targets("right", q)
            w.robots.set_joint_targets("left", q * np.array([-1, 1, 1, 1, 1, 1, 1]))
            w.step(8)
        presses = w.ground_truth().arm_presses()
        assert w.collisions() == [] and presses, (w.collisions(), presses)
        assert all(a == "left" and o == "right" and f >= 50 * ARM_PRESS_N for a, _, o, _, f in presses), (
            presses
        )
        report, events, seen = RunReport("dynamic_pick_place", 0, "", False), _Events(), set()
        for _ in range(3):  # the same pressed pairs, tick after tick: counted once
            count_collisions(report, events, w.robots, w.ground_truth(), seen)
            w.step(8)
        assert report.collisions == report.arm_presses == len(presses)
        assert all("pressed on right" in t for t in events.texts), events.texts
    finally:
        w.close()

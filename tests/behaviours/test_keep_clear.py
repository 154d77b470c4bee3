"""A waiting arm keeps its hand out of the other arm's way (``KeepClear``, run beside each wait of a chain).

Real PyBullet and the default motion planner: the waiting hand moves toward its own side until it is
HAND_CLEAR_M from the other hand and from where that hand is headed, and stands still when it is clear; in
stow_remote (seed 5) the left arm, holding the remote beside the middle drawer while the right arm opens it,
used to stand where the right hand, rising off the pull tab, met it."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from vlinbt.behaviours import Reach, RunContext, TargetSpec
from vlinbt.behaviours.clearance import HAND_CLEAR_M, KeepClear, clear_shift
from vlinbt.executor import Executor, RunOptions
from vlinbt.motion import make_motion_planner
from vlinbt.scenario import load_scenario
from vlinbt.sim.world import World


@pytest.fixture(scope="module")
def world():
    sc = load_scenario("stow_remote", seed=0)
    w = World(sc.world, seed=0)
    yield w
    w.close()


def _context(world) -> RunContext:
    return RunContext(
        robots=world.robots,
        perception=None,
        motion=make_motion_planner("line", world.robots),
        clock=lambda: world.sim_time,
        tick=lambda: 0,
        control_dt=8 / 240,
    )


def _run(world, ctx, leaf, seconds: float) -> Status:
    leaf.setup(context=ctx)
    t_end = world.sim_time + seconds
    while world.sim_time < t_end:
        world.step(8)
        leaf.tick_once()
        if leaf.status != Status.RUNNING:
            break
    return leaf.status


def _reach(world, ctx, arm: str, x: float, y: float, z: float) -> None:
    leaf = Reach(f"to {arm}", arm, TargetSpec("pose", [x, y, z, 0.0]), tolerance=0.01, timeout_s=6.0)
    assert _run(world, ctx, leaf, 7.0) == Status.SUCCESS, leaf.feedback_message


def _horizontal_gap(p, a, b) -> float:
    ab = b[:2] - a[:2]
    t = min(1.0, max(0.0, float((p[:2] - a[:2]) @ ab) / float(ab @ ab)))
    return float(np.hypot(*(p[:2] - a[:2] - t * ab)))


def test_a_waiting_hand_moves_out_of_the_other_hands_path_and_then_stands_still(world):
    ctx = _context(world)
    _reach(world, ctx, "left", 0.33, 0.15, 0.14)
    _reach(world, ctx, "right", 0.52, -0.02, 0.12)
    ctx.headed["right"] = np.array([0.37, -0.02, 0.09])  # where its pull will bring it
    right = world.robots.state("right").ee_pos.copy()
    before = world.robots.state("left").ee_pos.copy()
    assert _horizontal_gap(before, right, ctx.headed["right"]) < HAND_CLEAR_M - 0.05  # in the way
    keep = KeepClear("keep left clear", "left")
    assert _run(world, ctx, keep, 3.0) == Status.RUNNING  # it never ends by itself
    after = world.robots.state("left").ee_pos.copy()
    assert _horizontal_gap(after, right, ctx.headed["right"]) >= HAND_CLEAR_M - 0.01
    assert after[1] > before[1] + 0.05  # toward its own side (the left arm's base is at +y)
    assert abs(after[2] - before[2]) < 0.02  # at its height
    assert not world.robots.collisions()
    # clear now: waiting on, it does not move
    assert float(np.linalg.norm(clear_shift(ctx, "left", after))) < 0.011
    keep.stop(Status.INVALID)
    again = KeepClear("keep left clear", "left")
    _run(world, ctx, again, 1.0)
    assert float(np.linalg.norm(world.robots.state("left").ee_pos - after)) < 0.006


@pytest.mark.slow
def test_stow_remote_rises_off_the_pull_tab_without_touching_the_waiting_arm():
    sc = load_scenario("stow_remote", seed=5)
    rep = Executor(sc, RunOptions(seed=5, telemetry=False)).run()
    assert rep.collisions == 0, rep.replans
    assert not rep.replans, rep.replans
    assert rep.success and all(g["holds"] for g in rep.goal)


def test_a_stalled_slide_out_from_under_a_tab_rises_from_where_it_stopped():
    """slide_first: a held item dragged on the desk can hold the hand short of the slide's goal; pressing on
    across twists the item in the hand, so after SLIDE_STALL_S without progress the lift rises from there."""
    from types import SimpleNamespace

    from vlinbt.behaviours.reach import SLIDE_LIFT_M, SLIDE_STALL_S
    from vlinbt.geometry import top_down_quat

    leaf = Reach("lift", "left", TargetSpec("lift", 0.15), slide_first=True)
    leaf.ctx = SimpleNamespace(motion=SimpleNamespace(closed_loop=True))
    leaf.start = SimpleNamespace(ee_pos=np.array([0.30, 0.15, 0.02]), ee_quat=top_down_quat(0.0))
    leaf._slide_best = (float("inf"), 0.0)
    goal = (np.array([0.274, 0.15, 0.17]), top_down_quat(0.0))
    stuck = np.array([0.28, 0.145, 0.03])  # 8 mm short of the goal's x, y, and staying there
    for t in np.arange(0.0, SLIDE_STALL_S, 0.1):
        across, _ = leaf._slide(stuck, goal, float(t))
        assert across[2] <= 0.02 + SLIDE_LIFT_M + 1e-9  # still sliding
    up, _ = leaf._slide(stuck, goal, SLIDE_STALL_S + 0.05)
    assert up[2] > 0.03 + 0.01 and up[0] == pytest.approx(0.274)  # rising, over the goal's x, y

"""Motion leaves in a real PyBullet world: the settle rule of Reach and where a held item is let go."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest

from vlinbt.behaviours import Reach, TargetSpec
from vlinbt.behaviours.context import Grip, RunContext
from vlinbt.behaviours.guards import LOST_IN_VIEW_S
from vlinbt.geometry import quat_rotate
from vlinbt.motion import IkServo
from vlinbt.perception import Perception, PerceptionConfig
from vlinbt.scenario import load_scenario
from vlinbt.sim import World

pytestmark = pytest.mark.slow  # runs leaves in the simulated office

Status = py_trees.common.Status


@pytest.fixture
def office():
    sc = load_scenario("dynamic_pick_place", seed=0)
    world = World(sc.world)
    per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
    ticks = {"n": 0}
    ctx = RunContext(
        robots=world.robots,
        perception=per,
        motion=IkServo(world.robots),
        clock=lambda: world.sim_time,
        tick=lambda: ticks["n"],
        control_dt=1 / 30,
        limits=dict(sc.limits),
    )
    while world.sim_time < 0.4:
        world.step(8)
        per.update(world.sim_time)
    yield world, per, ctx, ticks
    world.close()


def _run(world, per, ctx, ticks, leaf, seconds: float) -> Status:
    leaf.setup(context=ctx)
    end = world.sim_time + seconds
    while world.sim_time < end:
        world.step(8)
        per.update(world.sim_time)
        ticks["n"] += 1
        leaf.tick_once()
        if leaf.status != Status.RUNNING:
            break
    return leaf.status


def _goal_below_reach(world):
    """A grasp frame 5 mm above the desk under the right hand: the fingertips touch the desk on the way
    (fingers on the desk are contact, not a collision) and push the hand off the goal."""
    s = world.robots.state("right")
    return [float(s.ee_pos[0]), float(s.ee_pos[1]), 0.005, 0.0]


def _settling_reach(world, **kw) -> Reach:
    """A Reach onto ``_goal_below_reach`` with a settle rule loose enough for the desk to stop it."""
    args = dict(tolerance=0.002, settle_tolerance=0.03, settle_z=0.02, orient_tolerance=0.2)
    args.update(kw)  # orient_tolerance 0.2: the desk tilts the hand by about 7 degrees
    return Reach("down", "right", TargetSpec("pose", _goal_below_reach(world)), **args)


def test_reach_settles_when_something_stops_the_hand_short(office):
    world, per, ctx, ticks = office
    leaf = _settling_reach(world)
    goal = leaf.target.subject
    assert _run(world, per, ctx, ticks, leaf, 8.0) == Status.SUCCESS
    assert "settled" in leaf.feedback_message
    hand = world.robots.state("right").ee_pos
    # the fingertips on the desk hold the hand about 2 cm off (stick-slip: it may break free later)
    assert np.hypot(*(hand[:2] - goal[:2])) < 0.03 and abs(hand[2] - goal[2]) < 0.02
    assert np.linalg.norm(hand - goal[:3]) > 0.002  # short of the tight tolerance: it settled
    assert world.sim_time < 7.0  # settled, not timed out (reach_timeout_s 8)


def test_reach_without_the_settle_rule_times_out_there(office):
    world, per, ctx, ticks = office
    leaf = Reach(
        "down", "right", TargetSpec("pose", _goal_below_reach(world)), tolerance=0.002, timeout_s=3.0
    )
    assert _run(world, per, ctx, ticks, leaf, 5.0) == Status.FAILURE
    assert ctx.failure is not None and ctx.failure.reason == "motion-timeout"


def test_settling_may_accept_more_tilt_than_the_tight_tolerance(office):
    """The desk tilts the hand by about 7 degrees: with orient_tolerance 0.1 rad only a looser
    settle_orient_tolerance lets the hand settle there (placing an item that rests on its support)."""
    world, per, ctx, ticks = office
    leaf = _settling_reach(world, orient_tolerance=0.1, settle_orient_tolerance=0.25, timeout_s=4.0)
    assert _run(world, per, ctx, ticks, leaf, 5.0) == Status.SUCCESS
    assert "settled" in leaf.feedback_message
    with pytest.raises(ValueError, match="settle_orient_tolerance"):
        Reach(
            "x",
            "right",
            TargetSpec("pose", [0.4, 0, 0.2, 0]),
            orient_tolerance=0.1,
            settle_orient_tolerance=0.05,
        )


def test_a_goal_that_creeps_less_than_the_settle_tolerance_keeps_the_settle_clock(office):
    """A held item pushed onto a pad drags the pad, and the guard moves the goal with it every few ticks;
    such retargets must not restart the settle clock, else the hand never settles (find_mouse seed 37)."""
    world, per, ctx, ticks = office
    leaf = _settling_reach(world, timeout_s=6.0)
    leaf.setup(context=ctx)
    moved = 0
    while world.sim_time < 8.0 and leaf.status in (Status.INVALID, Status.RUNNING):
        world.step(8)
        per.update(world.sim_time)
        ticks["n"] += 1
        leaf.tick_once()
        if ticks["n"] % 3 == 0 and leaf.status == Status.RUNNING:
            leaf.target.subject[0] += 0.001  # 1 mm every 3 ticks: 1 cm/s
            moved += int(leaf.retarget())
    assert moved > 5
    assert leaf.status == Status.SUCCESS and "settled" in leaf.feedback_message


def test_a_settle_tolerance_below_the_tolerance_is_refused():
    with pytest.raises(ValueError, match="settle_tolerance"):
        Reach("x", "right", TargetSpec("pose", [0.4, 0, 0.2, 0]), tolerance=0.01, settle_tolerance=0.005)


def test_the_release_pose_puts_the_item_centre_over_the_target(office):
    """Along the fingers the offset CheckGrasp saw; across them where the fingers say the item is now."""
    import pybullet as p

    from vlinbt.sim.panda import FINGER_JOINTS

    world, per, ctx, ticks = office
    start = world.robots.state("right")
    spec = TargetSpec("place_on", "box", item="remote")
    plain = spec.resolve(ctx, "right", start)
    ctx.grips["right"] = Grip("remote", 0.012, 0.0, offset_in_hand=(0.01, -0.02))
    body = world.bodies["right"]
    for j, opening in zip(FINGER_JOINTS, (0.03, 0.01)):  # the item 1 cm off centre, along the hand's +y
        p.resetJointState(body, j, opening, physicsClientId=world.client)
    world.invalidate_state()
    assert world.robots.state("right").grip_centre_y == pytest.approx(0.01)
    shifted = spec.resolve(ctx, "right", start)
    q = shifted[1]
    # the item centre = grasp frame + offset along the hand's x and y at the release orientation
    item_centre = shifted[0] + 0.01 * quat_rotate(q, [1.0, 0.0, 0.0]) + 0.01 * quat_rotate(q, [0.0, 1.0, 0.0])
    assert np.allclose(item_centre[:2], plain[0][:2], atol=1e-9)
    assert np.allclose(q, plain[1])  # the offset moves the hand, it does not turn it


def test_a_descent_from_above_stays_high_until_over_the_goal(office):
    """descend_lead: the hand crosses at its height and comes down over the goal, not on a diagonal."""
    world, per, ctx, ticks = office
    s = world.robots.state("right")
    start = s.ee_pos.copy()
    goal = [float(start[0]) + 0.06, float(start[1]) + 0.06, float(start[2]) - 0.12, 0.0]
    leaf = Reach("down onto", "right", TargetSpec("pose", goal), tolerance=0.01, descend_lead=0.03)
    path = []
    orig = leaf._step_toward
    leaf._step_toward = lambda g, *dp: (path.append(world.robots.state("right").ee_pos.copy()), orig(g, *dp))
    assert _run(world, per, ctx, ticks, leaf, 8.0) == Status.SUCCESS
    path = np.array(path)
    off = np.hypot(path[:, 0] - goal[0], path[:, 1] - goal[1])
    far = off > 0.025
    assert far.sum() >= 2  # it did travel across first
    assert (path[far, 2] > start[2] - 0.015).all()  # without descending while off to the side
    assert path[:, 2].min() < start[2] - 0.08  # and then came down


def test_descend_parameters_are_checked():
    with pytest.raises(ValueError, match="descend_lead"):
        Reach("x", "right", TargetSpec("pose", [0.4, 0, 0.2, 0]), descend_lead=0.0)
    with pytest.raises(ValueError, match="approach_speed"):
        Reach("x", "right", TargetSpec("pose", [0.4, 0, 0.2, 0]), approach_speed=0.0)


def test_an_approach_speed_slows_the_hand_as_it_closes_in(office):
    """approach_speed: within the zone the hand's step shrinks with the distance left (the IK servo alone
    keeps a near-constant speed to the goal), and it still arrives."""
    world, per, ctx, ticks = office
    s = world.robots.state("right")
    goal = [float(s.ee_pos[0]), float(s.ee_pos[1]), float(s.ee_pos[2]) - 0.08, 0.0]
    steps = {}
    for name, kw in [("servo", {}), ("slowed", {"approach_speed": 0.06, "approach_zone": 0.03})]:
        world.robots.hold("right")
        leaf = Reach(name, "right", TargetSpec("pose", goal), tolerance=0.003, timeout_s=20.0, **kw)
        track = []
        orig = leaf._step_toward
        leaf._step_toward = lambda g, *dp, o=orig, t=track: (
            t.append(world.robots.state("right").ee_pos.copy()),
            o(g, *dp),
        )
        assert _run(world, per, ctx, ticks, leaf, 20.0) == Status.SUCCESS, name
        track = np.array(track)
        left = np.linalg.norm(track - np.array(goal[:3]), axis=1)
        moved = np.linalg.norm(np.diff(track, axis=0), axis=1)
        steps[name] = (left[:-1], moved)
        # back up for the next run
        back = Reach("back", "right", TargetSpec("pose", [*s.ee_pos.tolist(), 0.0]), tolerance=0.005)
        assert _run(world, per, ctx, ticks, back, 10.0) == Status.SUCCESS
    left, moved = steps["slowed"]
    inner = (left < 0.03) & (left > 0.004)
    assert inner.sum() >= 10  # many small steps where the servo alone takes one or two
    # the cap for the distance left (a commanded step lands over the next tick; 50% for the lag). The first
    # step in the zone still carries the speed the hand came in with: the servo's setpoint is continuous,
    # so it slows down over a tick (2.9 mm against a 1.8 mm cap, measured)
    cap = np.maximum(0.005, 0.06 * left / 0.03) / 30
    assert (moved[inner][1:] <= 1.5 * cap[inner][1:] + 1e-4).all()
    assert moved[inner][0] <= 2.0 * cap[inner][0]
    s_left, s_moved = steps["servo"]
    assert s_moved[s_left < 0.03].min() > 5 * moved[inner].max()


def _hide(world, name: str) -> None:
    """Take an object out of every camera's view (under the floor, at rest)."""
    import pybullet as p

    body = world.bodies[name]
    p.resetBasePositionAndOrientation(body, [0.4, 0.0, -1.0], [0, 0, 0, 1], physicsClientId=world.client)
    p.changeDynamics(body, -1, mass=0.0, physicsClientId=world.client)  # stays there


def _guarded_grasp(ctx):
    from vlinbt.behaviours.guards import TargetGuard

    guard = TargetGuard(Reach("at remote", "right", TargetSpec("grasp", "remote"), timeout_s=30.0))
    guard.setup(context=ctx)
    guard.decorated.setup(context=ctx)
    return guard


class _SlowServo(IkServo):
    """IkServo at a fifth of its speed: a reach that is still under way when its target is declared lost."""

    def act(self, arms, targets):
        return [dq * 0.2 for dq in super().act(arms, targets)]


def _blind(per) -> None:
    """No camera frame any more: nothing looks where the target was (as when every view of it is blocked)."""
    per.camera_names = []


def test_a_guard_fails_target_lost_soon_when_the_cameras_look_where_the_target_was(office):
    world, per, ctx, ticks = office
    _hide(world, "remote")
    ctx.motion = _SlowServo(world.robots)
    guard = _guarded_grasp(ctx)
    t0 = world.sim_time
    assert _run(world, per, ctx, ticks, guard, 6.0) == Status.FAILURE
    assert ctx.failure.reason == "target-lost" and "not where it was estimated" in ctx.failure.text
    # the cameras' looks contradict the estimate: no waiting out the allowance for it to come back
    assert LOST_IN_VIEW_S < world.sim_time - t0 < LOST_IN_VIEW_S + 0.5 < ctx.limits["target_lost_s"]


def test_a_guard_fails_target_lost_when_the_target_stays_out_of_view(office):
    world, per, ctx, ticks = office
    _hide(world, "remote")
    _blind(per)
    # at full speed the hand reaches the remote's last seen pose within the allowance, and succeeds there
    ctx.motion = _SlowServo(world.robots)
    guard = _guarded_grasp(ctx)
    t0 = world.sim_time
    assert _run(world, per, ctx, ticks, guard, 6.0) == Status.FAILURE
    assert ctx.failure.reason == "target-lost"
    lost_s = ctx.limits["target_lost_s"]
    # stale after perception's expiry, then the allowance: never before the allowance from the start
    assert lost_s < world.sim_time - t0 < lost_s + 1.5


def test_a_target_last_seen_before_the_guard_started_gets_its_full_allowance(office):
    world, per, ctx, ticks = office
    _hide(world, "remote")
    _blind(per)
    for _ in range(round(3.0 * 30)):  # out of view for 3 s before the subtask starts (a replan's wait)
        world.step(8)
        per.update(world.sim_time)
    assert not per.estimate("remote").visible
    ctx.motion = _SlowServo(world.robots)  # still reaching for the last seen pose when the allowance ends
    guard = _guarded_grasp(ctx)
    t0 = world.sim_time
    assert _run(world, per, ctx, ticks, guard, 6.0) == Status.FAILURE
    assert ctx.failure.reason == "target-lost"
    assert world.sim_time - t0 >= ctx.limits["target_lost_s"]  # not at its first tick


def test_a_target_the_cameras_saw_gone_before_the_guard_started_fails_at_its_first_tick(office):
    """The re-grasp at a stale estimate: the cameras looked and did not see it, so no new allowance."""
    world, per, ctx, ticks = office
    _hide(world, "remote")
    for _ in range(round(1.0 * 30)):
        world.step(8)
        per.update(world.sim_time)
    assert per.unseen_in_view_s("remote") > LOST_IN_VIEW_S
    guard = _guarded_grasp(ctx)
    t0 = world.sim_time
    assert _run(world, per, ctx, ticks, guard, 6.0) == Status.FAILURE
    assert ctx.failure.reason == "target-lost"
    assert world.sim_time - t0 <= 0.05  # one control tick


def test_placing_on_the_desk_picks_a_free_spot_between_the_arms(office):
    world, per, ctx, ticks = office
    ctx.grips["right"] = Grip("remote", 0.012, 0.0)
    spec = TargetSpec("place_on", "desk", item="remote")
    assert spec.watch is None  # no guard: the desk does not move
    pose = spec.resolve(ctx, "right", world.robots.state("right"))
    assert pose is not None  # the desk is no perceived object, yet the spot resolves
    pos = pose[0]
    bases = [world.robots.state(a).base_pos for a in ("left", "right")]
    assert abs(pos[1] - np.mean([b[1] for b in bases])) <= 0.12 + 1e-9  # between the arms
    assert 0.0 < pos[2] < 0.05  # just above the desk top
    for name in ("box",):  # clear of what is on the desk (the held remote does not count)
        assert np.hypot(*(pos[:2] - per.pose(name)[0][:2])) >= 0.14 - 1e-9


def test_an_open_loop_planner_is_given_the_goal_not_the_carrot(office):
    """A planner that plans once per goal would re-plan on every carrot move: it gets the goal itself."""
    world, per, ctx, ticks = office

    class OpenLoop:
        closed_loop = False

        def __init__(self):
            self.targets = []

        def reset(self, arm=None):
            pass

        def act(self, arms, targets):
            self.targets.append(targets[1])
            return [np.zeros(7) for _ in arms]

    ctx.motion = OpenLoop()
    s = world.robots.state("right")
    goal = [float(s.ee_pos[0]), float(s.ee_pos[1]), float(s.ee_pos[2]) - 0.12, 0.0]
    leaf = Reach("down", "right", TargetSpec("pose", goal), descend_lead=0.03, timeout_s=0.5)
    _run(world, per, ctx, ticks, leaf, 0.3)
    assert ctx.motion.targets and all(np.allclose(t[0], goal[:3]) for t in ctx.motion.targets)


def test_out_of_a_drawer_draws_the_held_item_clear_of_the_cabinet_top():
    """An item in an open drawer can lie partly under the cabinet's top; the ``out_of`` target moves the hand
    out along the drawer until the item's footprint is OUT_OF_CLEAR_M in front of the cabinet, and leaves a
    hand whose item is clear where it is."""
    import dataclasses
    import math

    import pybullet as p

    from vlinbt.behaviours.targets import OUT_OF_CLEAR_M
    from vlinbt.geometry import top_down_quat

    sc = load_scenario("find_mouse", seed=10)
    world = World(sc.world)
    try:
        per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
        drawer = sc.hidden_in
        # the drawer pulled out 17 cm as OpenDrawer does, the mouse 12.5 cm behind the drawer's front, where
        # anything pushed to the back of a drawer lies
        cab, mouse = world.bodies["cabinet"], world.bodies["mouse"]
        p.resetJointState(cab, world.drawer_links[drawer], 0.17, physicsClientId=world.client)
        pos, quat = p.getBasePositionAndOrientation(mouse, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(
            mouse, [0.62 - 0.17 + 0.125, pos[1], pos[2]], quat, physicsClientId=world.client
        )
        while world.sim_time < 0.6:
            world.step(8)
            per.update(world.sim_time)
        ctx = RunContext(
            robots=world.robots,
            perception=per,
            motion=IkServo(world.robots),
            clock=lambda: world.sim_time,
            tick=lambda: 0,
            control_dt=1 / 30,
            limits=dict(sc.limits),
        )
        est, d = per.estimate("mouse"), per.drawer(drawer)
        assert est is not None and d is not None and d.opening > 0.15
        front = per.config.furniture.cabinet_of(drawer).xy[0]
        reach_x = abs(est.size[0] / 2 * math.cos(est.yaw)) + abs(est.size[1] / 2 * math.sin(est.yaw))
        assert est.position[0] + reach_x > front  # the problem is real here: it lies under the top
        hand = np.array([est.position[0], est.position[1], 0.095])
        start = dataclasses.replace(world.robots.state("right"), ee_pos=hand, ee_quat=top_down_quat(est.yaw))
        ctx.grips["right"] = Grip("mouse", 0.02, 0.0)
        pos, quat = TargetSpec("out_of", drawer).resolve(ctx, "right", start)
        assert pos[0] + reach_x == pytest.approx(front - OUT_OF_CLEAR_M, abs=1e-9)
        assert np.allclose(pos[1:], hand[1:]) and np.allclose(quat, start.ee_quat)
        # the drawer's own front is not pushed into: the item's near end stays inside the drawer
        assert pos[0] - reach_x > front - d.opening
        clear = dataclasses.replace(start, ee_pos=hand - np.array([0.05, 0.0, 0.0]))
        assert np.allclose(TargetSpec("out_of", drawer).resolve(ctx, "right", clear)[0], clear.ee_pos)
    finally:
        world.close()

"""Perception in a real PyBullet office: detection, localisation, drawers, hidden objects, change events,
robustness to bad frames and occlusion. Ground truth is read here only to score."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p
import pytest

from vlinbt.bench.perception import bench_world_config, hover_arm, open_drawer
from vlinbt.geometry import quat_from_yaw, quat_rotate, top_down_quat, yaw_of_quat
from vlinbt.perception import (
    ChangeEvent,
    DrawerEstimate,
    Perception,
    PerceptionConfig,
    SegmentationOracleDetector,
)
from vlinbt.scenario import load_scenario
from vlinbt.sim import panda
from vlinbt.sim.world import CameraFaults, Disturbance, ObjectPlacement, World

pytestmark = pytest.mark.slow  # renders and steps the simulated office

DESK = [
    ObjectPlacement("mouse", "mouse", (0.28, -0.12), 0.7),
    ObjectPlacement("remote", "remote", (0.42, -0.28), -1.1),
    ObjectPlacement("mouse_pad", "mouse_pad", (0.22, 0.18), 0.35),
    ObjectPlacement("box", "box", (0.45, 0.2), -0.5),
]


def make(objects, faults: CameraFaults | None = None, **config) -> tuple[World, Perception]:
    wc = bench_world_config(list(objects))
    if faults is not None:
        wc = dataclasses.replace(wc, camera_faults=faults)
    world = World(wc, seed=0)
    cfg = PerceptionConfig(objects={o.name: o.cls for o in objects}, **config)
    return world, Perception(world.cameras, cfg)


def teleport(world: World, name: str, dxyz=(0.0, 0.0, 0.0), xyz=None, yaw: float | None = None) -> None:
    """Test-only: put a body elsewhere, at rest."""
    body, c = world.bodies[name], world.client
    pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=c)
    pos = np.array(pos if xyz is None else xyz, float) + np.asarray(dxyz, float)
    quat = quat if yaw is None else quat_from_yaw(yaw).tolist()
    p.resetBasePositionAndOrientation(body, pos.tolist(), quat, physicsClientId=c)
    p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=c)


def run_for(world: World, per: Perception, seconds: float) -> None:
    """Step physics and perception together at the control rate (30 Hz), as the executor does."""
    for _ in range(round(seconds * 30)):
        world.step(8)
        per.update(world.sim_time)


def yaw_err_deg(a: float, b: float) -> float:
    return abs(float(np.rad2deg((a - b + np.pi / 2) % np.pi - np.pi / 2)))


@pytest.fixture
def desk():
    world, per = make(DESK)
    per.update(world.sim_time)
    yield world, per
    world.close()


def test_each_desk_object_is_found_within_5mm_and_3deg(desk):
    world, per = desk
    gt = world.ground_truth()
    for o in DESK:
        est = per.estimate(o.name)
        assert est is not None and est.visible, o.name
        pos, quat = gt.pose(o.name)
        assert np.linalg.norm(est.position - pos) < 0.0025, (o.name, est.position, pos)
        assert yaw_err_deg(est.yaw, yaw_of_quat(quat)) < 3.0, o.name
        assert est.cls == o.cls and est.on == "desk" and est.inside is None
        assert 0.0 < est.confidence <= 1.0


def test_touching_objects_are_both_found():
    objects = [
        ObjectPlacement("mouse", "mouse", (0.35, -0.1), 0.0),
        ObjectPlacement("remote", "remote", (0.35, -0.1 - 0.029 - 0.024 - 0.001), 0.0),
    ]
    world, per = make(objects)
    try:
        per.update(world.sim_time)
        for o in objects:
            est = per.estimate(o.name)
            assert est is not None
            assert np.linalg.norm(est.position - world.ground_truth().pose(o.name)[0]) < 0.005
    finally:
        world.close()


def test_mouse_in_closed_drawer_is_unseen_then_found_once_the_drawer_opens():
    sc = load_scenario("find_mouse", seed=0)
    world = World(sc.world, seed=0)
    per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
    hidden = sc.hidden_in
    try:
        run_for(world, per, 0.3)
        est = per.estimate("mouse")
        assert est is None or not est.visible
        assert per.seen_in("mouse", hidden) is None  # the drawer has not been seen open
        assert not per.drawer(hidden).is_open

        open_drawer(world, hidden, 0.18, riders=("mouse",))
        run_for(world, per, 0.3)
        est = per.estimate("mouse")
        assert est is not None and est.visible
        assert est.inside == hidden and est.on is None
        assert np.linalg.norm(est.position[:2] - world.ground_truth().pose("mouse")[0][:2]) < 0.01
        assert per.seen_in("mouse", hidden) is True
        assert per.drawer(hidden).is_open
    finally:
        world.close()


def test_an_opened_empty_drawer_says_the_mouse_is_not_in_it():
    sc = load_scenario("find_mouse", seed=0)
    world = World(sc.world, seed=0)
    per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
    empty = next(d for d in ("drawer_left", "drawer_middle", "drawer_right") if d != sc.hidden_in)
    try:
        run_for(world, per, 0.2)
        assert per.seen_in("mouse", empty) is None
        open_drawer(world, empty, 0.18)
        run_for(world, per, 0.3)
        assert per.seen_in("mouse", empty) is False
        assert per.seen_in("mouse", sc.hidden_in) is None  # still closed: cannot tell
    finally:
        world.close()


@pytest.mark.parametrize("opening", [0.0, 0.06, 0.18])
def test_drawer_opening_is_measured_from_its_handle(opening):
    world, per = make(DESK[:1])
    try:
        if opening:
            open_drawer(world, "drawer_middle", opening)
        per.update(world.sim_time)
        d = per.drawer("drawer_middle")
        assert isinstance(d, DrawerEstimate) and d.visible
        assert abs(d.opening - world.ground_truth().drawer_opening("drawer_middle")) < 0.004
        assert d.is_open == (opening > 0)
        assert (
            np.linalg.norm(d.handle_position - world.ground_truth().handle_position("drawer_middle")) < 0.005
        )
        assert (d.interior_center is not None) == d.is_open
        assert per.drawer("drawer_left").opening < 0.004
    finally:
        world.close()


def test_opening_a_drawer_raises_an_opened_event():
    world, per = make(DESK[:1])
    try:
        run_for(world, per, 0.2)
        last = per.events.last_id
        open_drawer(world, "drawer_left", 0.15)
        run_for(world, per, 0.2)
        kinds = [(e.name, e.kind) for e in per.events_since(last)]
        assert ("drawer_left", "opened") in kinds
    finally:
        world.close()


def test_moving_the_remote_3cm_raises_one_change_event(desk):
    world, per = desk
    run_for(world, per, 0.2)
    last = per.events.last_id
    teleport(world, "remote", dxyz=(0.03, 0.0, 0.0))
    run_for(world, per, 0.3)
    moved = [e for e in per.events_since(last) if e.kind == "moved"]
    assert [e.name for e in moved] == ["remote"]
    assert isinstance(moved[0], ChangeEvent) and moved[0].id > last
    assert moved[0].distance == pytest.approx(0.03, abs=0.004)
    assert np.linalg.norm(per.estimate("remote").position - world.ground_truth().pose("remote")[0]) < 0.005


def test_a_move_below_the_threshold_raises_no_event(desk):
    world, per = desk
    run_for(world, per, 0.2)
    last = per.events.last_id
    teleport(world, "mouse", dxyz=(0.005, 0.0, 0.0))
    run_for(world, per, 0.5)
    assert per.events_since(last) == []
    assert np.linalg.norm(per.estimate("mouse").position - world.ground_truth().pose("mouse")[0]) < 0.003


def test_event_ids_increase_monotonically(desk):
    world, per = desk
    teleport(world, "remote", dxyz=(0.0, 0.04, 0.0))
    run_for(world, per, 0.2)
    teleport(world, "mouse", dxyz=(-0.04, 0.0, 0.0))
    run_for(world, per, 0.2)
    ids = [e.id for e in per.events_since(0)]
    assert ids == sorted(ids) and len(set(ids)) == len(ids) and len(ids) >= 6


def test_camera_dropout_makes_estimates_stale_without_crashing():
    world, per = make(DESK, faults=CameraFaults(dropouts=[(0.5, 10.0)]))
    try:
        run_for(world, per, 0.15)
        assert per.estimate("remote").visible
        run_for(world, per, 1.3)  # blank frames from 0.5 s on
        est = per.estimate("remote")
        assert est is not None and not est.visible and est.confidence < 0.5
        assert est.stamp < 0.5
        assert any(e.kind == "lost" and e.name == "remote" for e in per.events_since(0))
        d = per.drawer("drawer_left")
        assert d is not None and not d.visible
    finally:
        world.close()


def test_nan_and_zero_depth_frames_are_ignored(desk):
    world, per = desk
    before = per.estimate("remote")
    frame = world.cameras.render("overhead")
    frame.depth[:] = np.nan
    per.process(frame)
    frame.depth[:] = 0.0
    per.process(frame)
    frame.rgb[:] = 0
    per.process(frame)
    after = per.estimate("remote")
    assert np.allclose(after.position, before.position) and after.stamp == before.stamp


def test_an_object_that_leaves_the_view_goes_stale(desk):
    world, per = desk
    teleport(world, "remote", xyz=(2.5, 0.0, 0.011))
    run_for(world, per, 1.2)
    est = per.estimate("remote")
    assert not est.visible
    assert any(e.kind == "lost" and e.name == "remote" for e in per.events_since(0))
    assert per.estimate("mouse").visible


def _hover(world: World, arm: str, xyz, yaw: float) -> None:
    body = world.bodies[arm]
    q = p.calculateInverseKinematics(
        body, panda.EE_LINK, list(xyz), top_down_quat(yaw).tolist(), physicsClientId=world.client
    )
    panda.reset_arm(world.client, body, np.array(q[:7]))
    world.invalidate_state()
    world.robots.set_joint_targets(arm, np.array(q[:7]))


def test_an_arm_over_the_remote_neither_moves_its_estimate_nor_raises_events():
    objects = [
        ObjectPlacement("remote", "remote", (0.42, -0.2), 0.4),
        ObjectPlacement("mouse", "mouse", (0.3, -0.2), 1.2),
    ]
    world, per = make(objects)
    try:
        run_for(world, per, 0.2)
        last = per.events.last_id
        for z in (0.3, 0.15, 0.08):
            _hover(world, "right", (0.42, -0.2, z), 0.4 + np.pi / 2)
            run_for(world, per, 0.2)
        assert [e for e in per.events_since(last) if e.kind == "moved"] == []
        for o in objects:
            est = per.estimate(o.name)
            assert np.linalg.norm(est.position - world.ground_truth().pose(o.name)[0]) < 0.005
    finally:
        world.close()


def test_a_lifted_remote_is_tracked_as_it_moves():
    world, per = make([ObjectPlacement("remote", "remote", (0.35, -0.1), 0.2)])
    try:
        run_for(world, per, 0.1)
        p.changeDynamics(
            world.bodies["remote"], -1, mass=0, physicsClientId=world.client
        )  # hold it in the air
        for k in range(5):
            teleport(world, "remote", xyz=(0.35, -0.1 + 0.02 * k, 0.2))
            run_for(world, per, 0.1)
            est = per.estimate("remote")
            assert est.visible and est.on is None
            assert np.linalg.norm(est.position - world.ground_truth().pose("remote")[0]) < 0.006
    finally:
        world.close()


def test_remote_in_the_box_is_seen_inside_it():
    objects = [
        ObjectPlacement("box", "box", (0.35, 0.1), 0.3),
        ObjectPlacement("remote", "remote", (0.35, -0.2), 0.3),
    ]
    world, per = make(objects)
    try:
        teleport(world, "remote", xyz=(0.35, 0.1, 0.03))
        world.step(120)
        run_for(world, per, 0.2)
        assert per.estimate("remote").inside == "box"
        assert per.seen_in("remote", "box") is True
        assert per.estimate("box").on == "desk"
    finally:
        world.close()


def test_mouse_on_the_pad_rests_on_the_pad():
    objects = [
        ObjectPlacement("mouse_pad", "mouse_pad", (0.3, 0.1), 0.0),
        ObjectPlacement("mouse", "mouse", (0.3, -0.2), 0.5),
    ]
    world, per = make(objects)
    try:
        teleport(world, "mouse", xyz=(0.31, 0.1, 0.025))
        world.step(120)
        run_for(world, per, 0.2)
        est = per.estimate("mouse")
        assert est.on == "mouse_pad" and est.inside is None
        assert np.linalg.norm(est.position - world.ground_truth().pose("mouse")[0]) < 0.005
    finally:
        world.close()


def test_grasp_closes_across_the_short_axis_and_checks_width(desk):
    _, per = desk
    for name in ("mouse", "remote"):
        est = per.estimate(name)
        g = est.grasp
        long_axis = np.array([np.cos(est.yaw), np.sin(est.yaw), 0.0])
        finger_axis = quat_rotate(g.quat, [0.0, 1.0, 0.0])
        approach = quat_rotate(g.quat, [0.0, 0.0, 1.0])
        assert abs(finger_axis @ long_axis) < 1e-6  # fingers close across the long side
        assert approach @ np.array([0.0, 0.0, -1.0]) > 0.999  # top-down
        assert g.width == pytest.approx(est.size[1]) and g.feasible and g.width <= g.opening <= 0.08
        top = est.position[2] + est.size[2] / 2
        assert 0.009 <= top - g.position[2] <= 0.015
        assert g.position[2] >= top - est.size[2] + 0.005
    assert not per.estimate("box").grasp.feasible  # 18 cm across: wider than the gripper opens


def test_handle_grasp_closes_along_world_y_on_the_stem(desk):
    world, per = desk
    d = per.drawer("drawer_right")
    g = d.handle_grasp
    assert abs(quat_rotate(g.quat, [0.0, 1.0, 0.0])[1]) > 0.999
    handle = world.ground_truth().handle_position("drawer_right")
    # between the cross bar and the drawer front, at the stem's height
    assert handle[0] + 0.007 < g.position[0] < handle[0] + 0.057
    assert abs(g.position[1] - handle[1]) < 0.003 and 0.075 < g.position[2] < 0.105


def test_revision_moves_only_with_news(desk):
    world, per = desk
    world.step(8)
    frames = per.update(world.sim_time)  # 1/30 s after the first frames: no camera is due yet
    assert frames == []
    rev = per.revision
    assert per.estimate("remote") is per.estimate("remote")  # one snapshot per update, shared
    for _ in range(3):
        world.step(8)
        frames = per.update(world.sim_time)
        if frames:
            break
    assert frames and per.revision == rev + len(frames)
    assert per.pose("remote")[0] is per.tracks["remote"].position


def test_cameras_run_at_their_own_rates(desk):
    world, per = desk
    taken: dict[str, int] = {}
    skipped_before = dict(per.skipped)
    for _ in range(30):  # one second at 30 Hz
        world.step(8)
        for f in per.update(world.sim_time):
            taken[f.camera] = taken.get(f.camera, 0) + 1
    expected = {name: round(world.cameras.spec(name).rate_hz) for name in world.cameras.names}
    assert expected["overhead"] == 10 and expected["wrist_left"] < 10
    # a due wrist frame that would show nothing new is counted, not rendered
    skipped = {n: per.skipped[n] - skipped_before[n] for n in expected}
    assert {n: taken.get(n, 0) + skipped[n] for n in expected} == expected


def test_a_wrist_camera_looks_only_where_perception_lacks_a_confirmation():
    mouse = DESK[0]
    # one overhead frame, then 2 s without; no close-up rule (the next test has it)
    world, per = make(DESK, camera_rates_hz={"overhead": 0.5}, wrist_on_demand=True, wrist_close_m=0.0)
    try:
        x, y = mouse.xy
        hover_arm(world, "right", (x, y, 0.35), mouse.yaw)  # the right wrist camera looks down at the mouse
        world.step(8)
        taken = [f.camera for f in per.update(world.sim_time)]
        assert taken == ["overhead"]  # every estimate was just confirmed: no wrist frame is needed
        assert per.skipped["wrist_right"] == 1 and per.skipped["wrist_left"] == 1
        seen_by: dict[str, list[str]] = {}
        for _ in range(15):  # half a second: the overhead's estimates age past wrist_unconfirmed_s
            world.step(8)
            for f in per.update(world.sim_time):
                seen_by.setdefault(f.camera, []).append(per.tracks["mouse"].camera)
        assert "overhead" not in seen_by and len(seen_by["wrist_right"]) >= 2
        assert "wrist_right" in seen_by["wrist_right"]  # the wrist camera confirmed the mouse
        assert per.estimate("mouse").visible
    finally:
        world.close()
    world, per = make(DESK)  # the default: every due frame
    try:
        world.step(8)
        assert [f.camera for f in per.update(world.sim_time)] == ["overhead", "wrist_left", "wrist_right"]
        assert set(per.skipped.values()) == {0}
    finally:
        world.close()


@pytest.mark.parametrize("height, looks", [(0.35, True), (0.75, False)])
def test_a_wrist_camera_close_over_a_confirmed_object_looks_at_it(height, looks):
    mouse = DESK[0]
    world, per = make(DESK, wrist_on_demand=True)  # close-ups within wrist_close_m
    try:
        assert 0.0 < per.config.wrist_close_m < 0.6
        x, y = mouse.xy
        hover_arm(world, "right", (x, y, height), mouse.yaw)  # the right wrist camera looks down at the mouse
        world.step(8)
        taken = [f.camera for f in per.update(world.sim_time)]  # the overhead confirms every estimate
        assert ("wrist_right" in taken) is looks, taken
        assert per.skipped["wrist_right"] == (0 if looks else 1)
    finally:
        world.close()


def test_segmentation_oracle_ablation_finds_the_same_poses():
    world = World(bench_world_config(DESK), seed=0)
    try:
        cfg = PerceptionConfig(objects={o.name: o.cls for o in DESK})
        oracle = SegmentationOracleDetector(
            cfg.catalogue, {o.name: world.bodies[o.name] for o in DESK}, cfg.objects
        )
        per = Perception(world.cameras, cfg, detector=oracle)
        per.update(world.sim_time)
        for o in DESK:
            assert (
                np.linalg.norm(per.estimate(o.name).position - world.ground_truth().pose(o.name)[0]) < 0.005
            )
    finally:
        world.close()


def test_a_scripted_push_is_reported_once_it_happens():
    wc = dataclasses.replace(
        bench_world_config(DESK), disturbances=[Disturbance("remote", at_s=0.6, move_by=(0.0, 0.03, 0.3))]
    )
    world = World(wc, seed=0)
    per = Perception(world.cameras, PerceptionConfig(objects={o.name: o.cls for o in DESK}))
    try:
        run_for(world, per, 0.2)
        assert [e for e in per.events_since(0) if e.kind == "moved"] == []
        run_for(world, per, 0.4)
        moved = [e for e in per.events_since(0) if e.kind == "moved"]
        assert [e.name for e in moved] == ["remote"] and moved[0].stamp >= 0.6
        est, (pos, quat) = per.estimate("remote"), world.ground_truth().pose("remote")
        assert np.linalg.norm(est.position - pos) < 0.004 and yaw_err_deg(est.yaw, yaw_of_quat(quat)) < 3.0
    finally:
        world.close()


def test_a_lower_resolution_camera_still_localises_within_5mm():
    wc = bench_world_config(DESK)
    cams = [dataclasses.replace(c, width=160, height=120) if c.name == "overhead" else c for c in wc.cameras]
    world = World(dataclasses.replace(wc, cameras=cams), seed=0)
    cfg = PerceptionConfig(objects={o.name: o.cls for o in DESK}, cameras=["overhead"])
    per = Perception(world.cameras, cfg)
    try:
        frames = per.update(world.sim_time)
        assert frames[0].rgb.shape == (120, 160, 3)
        for o in DESK:
            est = per.estimate(o.name)
            assert np.linalg.norm(est.position - world.ground_truth().pose(o.name)[0]) < 0.005, o.name
    finally:
        world.close()

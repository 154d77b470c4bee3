"""The simulated office: loads, steps deterministically, drawers slide, objects rest, collisions and
disturbances happen when they should, and the camera calibration is right."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from vlinbt.ports import RobotIO
from vlinbt.scenario import load_scenario
from vlinbt.sim import Disturbance, World
from vlinbt.sim.camera import project
from vlinbt.sim.panda import HOME_Q

pytestmark = pytest.mark.slow  # steps the simulated office


@pytest.fixture
def dynamic_world():
    w = World(load_scenario("dynamic_pick_place", seed=0).world)
    yield w
    w.close()


def _pull(w: World, drawer: str, force_n: float, steps: int) -> None:
    """Pull a drawer toward the robots by an external force on its link, as a grasping arm would."""
    cab, j = w.bodies["cabinet"], w.drawer_links[drawer]
    for _ in range(steps):
        pos = p.getLinkState(cab, j, physicsClientId=w.client)[0]
        p.applyExternalForce(cab, j, [-force_n, 0, 0], pos, p.WORLD_FRAME, physicsClientId=w.client)
        w.step(1)


def _trajectory(seed: int) -> np.ndarray:
    sc = load_scenario("dynamic_pick_place", seed=seed)
    w = World(sc.world)
    try:
        q = HOME_Q.copy()
        out = []
        for _ in range(60):
            q[0] += 0.01
            q[1] += 0.005
            w.robots.set_joint_targets("right", q)
            w.step(8)
            out.append(np.concatenate([w.robots.state("right").ee_pos, w.ground_truth().pose("remote")[0]]))
        return np.array(out)
    finally:
        w.close()


def test_world_is_deterministic_for_a_seed():
    a, b = _trajectory(3), _trajectory(3)
    assert np.array_equal(a, b)
    c = _trajectory(4)
    assert not np.allclose(a[:, 3:], c[:, 3:])  # the seed jitters the remote's start pose


def test_objects_rest_stably_on_the_desk(dynamic_world):
    gt = dynamic_world.ground_truth()
    before = {n: gt.pose(n)[0] for n in ("remote", "box")}
    dynamic_world.step(480)
    for n, pos in before.items():
        assert np.linalg.norm(gt.pose(n)[0] - pos) < 2e-3, n
    assert gt.pose("remote")[0][2] == pytest.approx(0.011, abs=2e-3)


def test_hidden_mouse_lies_in_its_drawer_and_moves_with_it():
    sc = load_scenario("find_mouse", seed=1)
    w = World(sc.world)
    try:
        gt = w.ground_truth()
        drawer = sc.hidden_in
        assert gt.inside("mouse", drawer)
        x0 = gt.pose("mouse")[0][0]
        _pull(w, drawer, 15.0, 480)
        assert gt.drawer_opening(drawer) == pytest.approx(
            w.drawer_cabinet[drawer].travel, abs=0.005
        )  # its stop
        assert gt.pose("mouse")[0][0] < x0 - 0.15  # the mouse came out with the drawer
        assert gt.inside("mouse", drawer)
        others = [d for d in w.drawer_links if d != drawer]
        assert all(gt.drawer_opening(d) < 0.002 for d in others)
    finally:
        w.close()


def _hand_speeds(control_hz: int) -> np.ndarray:
    """Per-physics-step hand speed while joint 0 is commanded 0.02 rad further each control period."""
    sc = load_scenario("dynamic_pick_place", seed=0)
    sc.world.control_hz = control_hz
    w = World(sc.world)
    try:
        q, out = HOME_Q.copy(), []
        prev = w.robots.state("right").ee_pos.copy()
        for period in range(20):
            q[0] -= 0.02
            w.robots.set_joint_targets("right", q)
            for _ in range(8):
                w.step(1)
                ee = w.robots.state("right").ee_pos.copy()
                if period >= 5:  # up to speed
                    out.append(np.linalg.norm(ee - prev) / w.dt)
                prev = ee
        return np.array(out)
    finally:
        w.close()


def test_a_joint_command_is_followed_at_an_even_speed_over_its_control_period():
    """Each command is interpolated over the period's physics steps. Sent as a step (control_hz 0) the
    servo lunged and stalled: the same mean speed, in pulses of 0.05-0.52 m/s, which jerked a pulled
    drawer out from under the mouse in it."""
    smooth, stepped = _hand_speeds(30), _hand_speeds(0)
    assert smooth.mean() == pytest.approx(stepped.mean(), rel=0.02)  # the same motion overall
    assert smooth.max() / smooth.min() < 1.1  # measured 1.0001
    assert stepped.max() / stepped.min() > 5.0  # measured 10.4


def test_stuck_drawer_does_not_open():
    sc = load_scenario("find_mouse", seed=0)
    sc.world.stuck_drawers = ("drawer_left",)
    w = World(sc.world)
    try:
        _pull(w, "drawer_left", 40.0, 240)
        assert w.ground_truth().drawer_opening("drawer_left") < 0.005
    finally:
        w.close()


def test_arm_arm_collision_is_detected(dynamic_world):
    w = dynamic_world
    assert w.collisions() == []
    # swing both arms toward each other
    q = HOME_Q.copy()
    for _ in range(90):
        q[0] = min(q[0] + 0.03, 1.3)
        w.robots.set_joint_targets("right", q)
        w.robots.set_joint_targets("left", q * np.array([-1, 1, 1, 1, 1, 1, 1]))
        w.step(8)
        if w.collisions():
            break
    hits = w.collisions()
    assert any(c.other in ("left", "right") and c.other != c.arm for c in hits)
    assert w.robots.contacts("left") or w.robots.contacts("right")


def test_robots_face_is_the_robot_io_port(dynamic_world):
    assert isinstance(dynamic_world.robots, RobotIO)
    assert dynamic_world.robots.names == ["left", "right"]


def test_gripper_opens_closes_and_reports_finger_state(dynamic_world):
    r = dynamic_world.robots
    assert r.finger_width("left") == pytest.approx(0.08, abs=2e-3)
    r.set_gripper("left", 0.0)
    dynamic_world.step(120)
    assert r.finger_width("left") < 0.003
    assert r.finger_force("left") == pytest.approx(0.0, abs=1e-6)


def test_disturbance_moves_object_at_scripted_time():
    sc = load_scenario("dynamic_pick_place", seed=0)
    sc.world.disturbances = [Disturbance("remote", at_s=1.0, move_by=(0.05, 0.0, 0.0))]
    w = World(sc.world)
    try:
        gt = w.ground_truth()
        x0 = gt.pose("remote")[0][0]
        while w.sim_time < 0.95:
            w.step(1)
        assert gt.pose("remote")[0][0] == pytest.approx(x0, abs=1e-3)
        while w.sim_time < 1.05:
            w.step(1)
        assert gt.pose("remote")[0][0] == pytest.approx(x0 + 0.05, abs=2e-3)
        assert w.config.disturbances[0].fired_at == pytest.approx(1.0, abs=w.dt * 1.5)
    finally:
        w.close()


def test_camera_intrinsics_project_a_known_point_onto_the_expected_pixel(dynamic_world):
    w = dynamic_world
    marker = np.array([0.30, -0.20, 0.05])
    col = p.createVisualShape(p.GEOM_SPHERE, radius=0.02, rgbaColor=[0, 1, 0, 1], physicsClientId=w.client)
    p.createMultiBody(0, -1, col, marker.tolist(), physicsClientId=w.client)
    frame = w.cameras.render("overhead")
    g = frame.rgb.astype(int)
    green = (g[:, :, 1] > 100) & (g[:, :, 1] > 2 * g[:, :, 0]) & (g[:, :, 1] > 2 * g[:, :, 2])
    vs, us = np.nonzero(green)
    assert len(us) > 10
    expected = project(frame.K, frame.cam_pos, frame.cam_rot, marker)
    assert np.hypot(us.mean() + 0.5 - expected[0], vs.mean() + 0.5 - expected[1]) < 1.0
    # depth at the marker's centre pixel is the distance along the optical axis (to its near surface)
    d = frame.depth[int(expected[1]), int(expected[0])]
    axial = (frame.cam_rot.T @ (marker - frame.cam_pos))[2]
    assert d == pytest.approx(axial - 0.02, abs=0.004)


def test_restricted_faces_do_not_expose_ground_truth(dynamic_world):
    for face in (dynamic_world.robots, dynamic_world.cameras):
        public = [n for n in dir(face) if not n.startswith("_")]
        assert not any(n in public for n in ("pose", "bodies", "ground_truth", "client"))


def test_arm_state_is_read_once_per_physics_step_and_cannot_be_changed_in_place(dynamic_world):
    w = dynamic_world
    a = w.robots.state("right")
    assert w.robots.state("right") is a  # shared within the step: leaves, guards and the executor
    with pytest.raises(ValueError):
        a.q[0] += 0.1  # a consumer changing the shared reading would corrupt everyone else's
    q = HOME_Q.copy()
    q[0] += 0.2
    w.robots.set_joint_targets("right", q)
    w.step(24)
    b = w.robots.state("right")
    assert b is not a and abs(b.q[0] - a.q[0]) > 0.01  # a physics step gives a fresh reading
    # a reset outside step() is seen only after invalidate_state()
    from vlinbt.sim.panda import reset_arm

    reset_arm(w.client, w.bodies["right"], HOME_Q)
    assert w.robots.state("right") is b
    w.invalidate_state()
    assert np.allclose(w.robots.state("right").q, HOME_Q, atol=1e-6)


def test_the_render_panda_has_the_stock_physics_and_light_visuals():
    from vlinbt.sim.assets import make_panda
    from vlinbt.sim.panda import RENDER_URDF, load_panda

    # the committed file is what the generator makes from the installed pybullet_data
    assert RENDER_URDF.read_text() == make_panda.render_urdf((make_panda.SOURCE / "panda.urdf").read_text())
    cid = p.connect(p.DIRECT)
    try:
        fast = load_panda(cid, [0, 0, 0], [0, 0, 0, 1])
        stock = load_panda(cid, [0, 1, 0], [0, 0, 0, 1], full_visuals=True)
        n = p.getNumJoints(stock, physicsClientId=cid)
        assert p.getNumJoints(fast, physicsClientId=cid) == n
        for link in range(-1, n):
            a = p.getDynamicsInfo(fast, link, physicsClientId=cid)
            b = p.getDynamicsInfo(stock, link, physicsClientId=cid)
            assert a[:3] == b[:3]  # mass, friction, inertia
            ca = p.getCollisionShapeData(fast, link, physicsClientId=cid)
            cb = p.getCollisionShapeData(stock, link, physicsClientId=cid)
            assert [(s[2], s[3], s[5], s[6]) for s in ca] == [(s[2], s[3], s[5], s[6]) for s in cb]
        for j in range(n):
            assert (
                p.getJointInfo(fast, j, physicsClientId=cid)[8:10]
                == p.getJointInfo(stock, j, physicsClientId=cid)[8:10]
            )  # joint limits
        meshes = [v[4].decode() for v in p.getVisualShapeData(fast, physicsClientId=cid)]
        assert meshes and all("collision" in m for m in meshes if m)
    finally:
        p.disconnect(cid)


def test_a_held_item_stays_centred_between_the_fingers_when_pushed_sideways(dynamic_world):
    """The fingers are coupled (gear constraint), as the Panda's one-motor gripper is: a sideways push on a
    held item, like the inertia of carrying it, does not slide it from finger to finger. With two free
    finger motors at their force limit it slid 1-2 cm (one finger at its joint limit)."""
    w, arm, c = dynamic_world, "right", dynamic_world.client
    st = w.robots.state(arm)
    hand_y = np.array(p.getMatrixFromQuaternion(st.ee_quat.tolist())).reshape(3, 3)[:, 1]
    half = 0.02
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=c)
    item = p.createMultiBody(0.1, shape, basePosition=(st.ee_pos + 0.01 * hand_y).tolist(), physicsClientId=c)
    w.robots.set_gripper(arm, 0.0)
    w.step(240)
    grasped = w.robots.state(arm)
    assert grasped.finger_width == pytest.approx(2 * half, abs=3e-3)  # holding the cube
    for _ in range(240):  # 8 N along the hand's y for a second
        pos = p.getBasePositionAndOrientation(item, physicsClientId=c)[0]
        p.applyExternalForce(item, -1, (8.0 * hand_y).tolist(), pos, p.WORLD_FRAME, physicsClientId=c)
        w.step(1)
    after = w.robots.state(arm)
    assert after.finger_width == pytest.approx(2 * half, abs=3e-3)
    assert abs(after.grip_centre_y - grasped.grip_centre_y) < 0.003
    assert abs(after.finger_q[0] - after.finger_q[1]) < 0.006

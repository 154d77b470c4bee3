"""Robots, camera frames, objects, targets and trajectories, from real PyBullet, read back from the file."""

from __future__ import annotations

import cv2
import numpy as np
import pybullet as p
import pybullet_data
import pytest

from vlinbt.policy.kinematics import matrix_to_quat
from vlinbt.sim.camera import intrinsics_matrix
from vlinbt.sim.panda import EE_LINK, HOME_Q, load_panda, reset_arm
from vlinbt.telemetry import Telemetry, read_recording, verify_recording

pytestmark = pytest.mark.slow  # renders and steps the simulated office

BASES = {
    "left": ([0.0, 0.35, 0.0], [0.0, 0.0, 0.0, 1.0]),
    "right": ([0.0, -0.35, 0.0], [0.0, 0.0, 0.7071068, 0.7071068]),
}


@pytest.fixture
def world():
    cid = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    p.loadURDF("plane.urdf", physicsClientId=cid)
    arms = {arm: load_panda(cid, pos, quat) for arm, (pos, quat) in BASES.items()}
    yield cid, arms
    p.disconnect(cid)


NEAR, FAR = 0.05, 5.0  # the test cameras' clip distances (m)


def _optical_pose(eye, target) -> tuple[np.ndarray, np.ndarray]:
    """Position and xyzw orientation of a camera's optical frame (x right, y down, z forward) looking
    from ``eye`` at ``target`` with the world's z up, as perception's frames give it."""
    eye = np.asarray(eye, dtype=float)
    forward = np.asarray(target, dtype=float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return eye, matrix_to_quat(np.column_stack([right, -up, forward]))


def _metric_depth(zbuffer) -> np.ndarray:
    """Depth along the optical axis (float32 metres) from PyBullet's [0, 1] depth buffer."""
    z = np.asarray(zbuffer, dtype=np.float64)
    return (FAR * NEAR / (FAR - (FAR - NEAR) * z)).astype(np.float32)


def _trajectory_point(tele, arm: str, tick: int, point) -> None:
    """One end-effector point queued at ``tick`` (sim time ``tick / 30``), as a tick trace queues them."""
    tele.batches.trajectory_points(
        arm, np.array([point], dtype=float), np.array([tick]), np.array([tick / 30.0])
    )


def _compose(a, b):
    return p.multiplyTransforms(a[0], a[1], b[0], b[1])


def _world_pose(rows_at_tick: dict[str, tuple[str, tuple]], frame: str, world: str = "tf#/world"):
    """Chain the logged parent->child transforms from ``frame`` up to the world frame."""
    chain = []
    while frame != world:
        parent, pose = rows_at_tick[frame]
        chain.append(pose)
        frame = parent
    pose = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    for step in reversed(chain):
        pose = _compose(pose, step)
    return np.array(pose[0]), np.array(pose[1])


def _transforms_at(rec, arm: str, tick: int) -> dict[str, tuple[str, tuple]]:
    """child frame -> (parent frame, (translation, quaternion)) as the viewer resolves them at ``tick``."""
    out: dict[str, tuple[str, tuple]] = {}
    for row in rec.rows(f"world/robots/{arm}/joints", "Transform3D:child_frame"):
        if row.tick is not None and row.tick <= tick:
            d = row.data
            out[d["Transform3D:child_frame"][0]] = (
                d["Transform3D:parent_frame"][0],
                (tuple(d["Transform3D:translation"][0]), tuple(d["Transform3D:quaternion"][0])),
            )
    return out


def test_robot_link_transforms_reproduce_pybullet_poses_each_tick(tmp_path, world):
    cid, arms = world
    rrd = tmp_path / "robots.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=2)
    expected = {}
    for t in range(4):
        q = HOME_Q.copy()
        q[0] += 0.3 * t
        q[3] += 0.1 * t
        reset_arm(cid, arms["left"], q)
        tele.set_time(t, t / 30.0)
        for arm, body in arms.items():
            tele.robot(arm, cid, body)
        expected[t] = p.getLinkState(
            arms["left"], EE_LINK, computeForwardKinematics=True, physicsClientId=cid
        )[4:6]
    right_ee = p.getLinkState(arms["right"], EE_LINK, computeForwardKinematics=True, physicsClientId=cid)[4:6]
    tele.close()
    ok, said = verify_recording(rrd)
    assert ok, said

    rec = read_recording(rrd)
    for t in range(4):
        pos, quat = _world_pose(_transforms_at(rec, "left", t), "left/panda_grasptarget")
        np.testing.assert_allclose(pos, expected[t][0], atol=1e-4)
        assert abs(float(np.dot(quat, expected[t][1]))) == pytest.approx(1.0, abs=1e-4)
    pos, _ = _world_pose(_transforms_at(rec, "right", 3), "right/panda_grasptarget")
    np.testing.assert_allclose(pos, right_ee[0], atol=1e-4)
    # Only moving joints get rows: joint 1 every tick, the fixed hand joint once.
    left_rows = rec.rows("world/robots/left/joints", "Transform3D:child_frame")
    per_child = {}
    for r in left_rows:
        per_child.setdefault(r.data["Transform3D:child_frame"][0], []).append(r.tick)
    assert per_child["left/panda_link1"] == [0, 1, 2, 3]
    assert per_child["left/panda_hand"] == [0]
    # The right arm never moved: one row per link, logged once, not every tick.
    right_rows = rec.rows("world/robots/right/joints", "Transform3D:child_frame")
    assert {r.tick for r in right_rows} == {0}


def test_camera_frames_are_kept_only_when_the_view_changed_or_two_seconds_on(tmp_path, world):
    cid, arms = world
    width, height = 160, 120
    view = p.computeViewMatrix([1.4, 0.0, 0.9], [0.0, 0.0, 0.3], [0, 0, 1])
    proj = p.computeProjectionMatrixFOV(60, width / height, NEAR, FAR)
    k = intrinsics_matrix(width, height, 60)
    pos, quat = _optical_pose([1.4, 0.0, 0.9], [0.0, 0.0, 0.3])

    def frame():
        _, _, rgba, zbuf, _ = p.getCameraImage(width, height, view, proj, physicsClientId=cid)
        return np.reshape(rgba, (height, width, 4)).astype(np.uint8), _metric_depth(
            np.reshape(zbuf, (height, width))
        )

    rrd = tmp_path / "still.rrd"
    tele = Telemetry(rrd_path=rrd)
    assert tele.camera_frames == "changed"
    still = frame()
    for tick in range(4):  # nothing moves: the first frame is kept, the next three are the same picture
        tele.set_time(tick, tick / 10)
        tele.camera("front", *still, k, pos, quat)
    reset_arm(cid, arms["left"], HOME_Q + 0.5)  # an arm moves in view
    tele.set_time(4, 0.4)
    tele.camera("front", *frame(), k, pos, quat)
    tele.set_time(5, 0.5)
    tele.camera("front", *frame(), k, pos, quat)  # still again
    tele.set_time(30, 3.0)
    tele.camera("front", *frame(), k, pos, quat)  # 2 s after the last kept frame: kept anyway
    tele.close()
    rec = read_recording(rrd)
    assert [r.tick for r in rec.rows("world/cameras/front/rgb", "EncodedImage:blob")] == [0, 4, 30]
    assert [r.tick for r in rec.rows("world/cameras/front/depth", "DepthImage:buffer")] == [0, 4, 30]


def test_full_rate_frames_come_from_the_environment(monkeypatch, tmp_path):
    from vlinbt.errors import ConfigError
    from vlinbt.telemetry.recorder import CAMERA_FRAMES_ENV

    monkeypatch.setenv(CAMERA_FRAMES_ENV, "all")
    assert Telemetry(enabled=False).camera_frames == "all"
    monkeypatch.delenv(CAMERA_FRAMES_ENV)
    assert Telemetry(enabled=False).camera_frames == "changed"
    with pytest.raises(ConfigError, match="camera_frames"):
        Telemetry(enabled=False, camera_frames="some")


def test_a_render_panda_is_drawn_with_the_meshes_it_was_loaded_with(tmp_path, world):
    from vlinbt.sim.panda import RENDER_URDF

    cid, arms = world
    stock = load_panda(cid, [1.0, 0.0, 0.0], [0, 0, 0, 1], full_visuals=True)
    rrd = tmp_path / "meshes.rrd"
    with Telemetry(rrd_path=rrd) as tele:
        tele.set_time(0, 0.0)
        tele.robot("left", cid, arms["left"])
        tele.robot("stock", cid, stock)
    rec = read_recording(rrd)

    def blob(arm: str) -> bytes:
        mesh = f"world/robots/{arm}/panda/visual_geometries/panda_link3/visual_0"
        return rec.rows(mesh, "Asset3D:blob")[0].data["Asset3D:blob"][0].tobytes()

    own = (RENDER_URDF.parent / "meshes" / "collision" / "link3.obj").read_bytes()
    assert blob("left") == own  # the mesh the simulator renders
    assert blob("stock") != own and len(blob("stock")) > 2 * len(own)  # pybullet_data's visual mesh


def test_robot_meshes_are_logged_once_in_per_arm_frames(tmp_path, world):
    cid, arms = world
    rrd = tmp_path / "robots.rrd"
    with Telemetry(rrd_path=rrd) as tele:
        tele.set_time(0, 0.0)
        for arm, body in arms.items():
            tele.robot(arm, cid, body)
            tele.robot(arm, cid, body)
    rec = read_recording(rrd)
    for arm in arms:
        mesh = f"world/robots/{arm}/panda/visual_geometries/panda_link3/visual_0"
        assert rec.latest(mesh, "CoordinateFrame:frame", 0) == [f"{arm}/panda_link3"]
        blobs = rec.rows(mesh, "Asset3D:blob")
        assert len(blobs) == 1 and blobs[0].static and len(blobs[0].data["Asset3D:blob"][0]) > 1000
        assert rec.latest(f"world/robots/{arm}/panda", "CoordinateFrame:frame", 0) == [f"{arm}/panda_link0"]
    assert not [e for e in rec.entities() if "collision" in e]


def test_camera_frames_from_getcameraimage_read_back(tmp_path, world):
    cid, _ = world
    width, height = 160, 120
    eye, target = [1.4, 0.0, 0.9], [0.0, 0.0, 0.3]
    view = p.computeViewMatrix(eye, target, [0, 0, 1])
    proj = p.computeProjectionMatrixFOV(60, width / height, NEAR, FAR)
    _, _, rgba, zbuf, _ = p.getCameraImage(width, height, view, proj, physicsClientId=cid)
    rgba = np.reshape(rgba, (height, width, 4)).astype(np.uint8)
    depth = _metric_depth(np.reshape(zbuf, (height, width)))
    k = intrinsics_matrix(width, height, 60)
    pos, quat = _optical_pose(eye, target)

    rrd = tmp_path / "camera.rrd"
    tele = Telemetry(rrd_path=rrd, camera_frames="all")
    for t in (0, 3):
        tele.set_time(t, t / 30.0)
        tele.camera("front", rgba, depth, k, pos, quat)
    tele.close()
    ok, said = verify_recording(rrd)
    assert ok, said

    rec = read_recording(rrd)
    rgb_rows = rec.rows("world/cameras/front/rgb", "EncodedImage:blob")
    assert [r.tick for r in rgb_rows] == [0, 3]
    assert rec.latest("world/cameras/front/rgb", "EncodedImage:media_type", 3) == ["image/jpeg"]
    decoded = cv2.cvtColor(
        cv2.imdecode(rgb_rows[-1].data["EncodedImage:blob"][0], cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
    )
    assert decoded.shape == (height, width, 3)
    assert np.abs(decoded.astype(float) - rgba[:, :, :3]).mean() < 8.0  # JPEG quality 80
    assert len(rec.rows("world/cameras/front/depth", "DepthImage:buffer")) == 2  # "all": every frame
    buf = rec.latest("world/cameras/front/depth", "DepthImage:buffer", 3)[0]
    stored = np.frombuffer(buf.tobytes(), np.uint16).reshape(height, width)
    assert buf.nbytes == height * width * 2  # 16-bit millimetres
    assert rec.latest("world/cameras/front/depth", "DepthImage:meter", 3) == [1000.0]
    np.testing.assert_allclose(stored / 1000.0, depth, atol=0.0005 + 1e-6)
    assert float(depth.min()) > 0.5 and float(depth.max()) <= 5.0  # the plane and arms are in view, in metres
    pinhole = np.array(rec.latest("world/cameras/front", "Pinhole:image_from_camera", 3)[0]).reshape(3, 3)
    np.testing.assert_allclose(pinhole.T, k, rtol=1e-6)  # stored column-major
    np.testing.assert_allclose(
        rec.latest("world/cameras/front", "Transform3D:translation", 3)[0], eye, atol=1e-5
    )
    # The camera did not move: its pose and intrinsics were logged once.
    assert len(rec.rows("world/cameras/front", "Transform3D:translation")) == 1


def test_objects_targets_and_trajectories_are_logged_on_change(tmp_path):
    rrd = tmp_path / "scene.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=5)
    for t in range(10):
        tele.set_time(t, t / 30.0)
        cup = [0.5, 0.0 if t < 6 else 0.1, 0.05]
        tele.objects(
            {"cup": (cup, [0, 0, 0, 1]), "mouse": ([0.3, 0.2, 0.02], [0, 0, 0, 1])},
            {"cup": ([0.5, 0.01, 0.05], [0, 0, 0, 1])},
        )
        tele.target("left", cup, [1.0, 0.0, 0.0, 0.0])
        _trajectory_point(tele, "left", t, [0.3 + 0.01 * t, 0.0, 0.4])
    tele.close()

    rec = read_recording(rrd)
    est = rec.rows("world/objects/estimated", "Boxes3D:centers")
    assert [r.tick for r in est] == [0, 6]  # the cup moved once
    assert rec.latest("world/objects/estimated", "Boxes3D:labels", 9) == ["cup", "mouse"]
    np.testing.assert_allclose(
        rec.latest("world/objects/estimated", "Boxes3D:centers", 9)[0], [0.5, 0.1, 0.05]
    )
    assert rec.latest("world/objects/truth", "Boxes3D:labels", 9) == ["cup"]
    assert [r.tick for r in rec.rows("world/targets/left", "Transform3D:translation")] == [0, 6]
    strip = rec.latest("world/trajectories/left", "LineStrips3D:strips", 9)[0]
    assert len(strip) == 10
    np.testing.assert_allclose(strip[-1], [0.39, 0.0, 0.4], atol=1e-6)


def test_long_trajectories_keep_their_newest_points_within_the_cap(tmp_path):
    from vlinbt.telemetry.batches import TRAJECTORY_MAX_POINTS

    rrd = tmp_path / "long.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=1000)
    tele.set_time(0, 0.0)
    for i in range(12_000):
        _trajectory_point(tele, "left", 0, [0.002 * i, 0.0, 0.0])
    tele.close()
    strip = read_recording(rrd).latest("world/trajectories/left", "LineStrips3D:strips", 0)[0]
    assert TRAJECTORY_MAX_POINTS // 2 <= len(strip) <= TRAJECTORY_MAX_POINTS
    np.testing.assert_allclose(strip[-1], [0.002 * 11_999, 0.0, 0.0], rtol=1e-6)
    xs = [p[0] for p in strip]
    assert xs == sorted(xs)  # in order, no gap from the trimming
    assert np.allclose(np.diff(xs), 0.002, atol=1e-4)


def test_a_slowly_drifting_joint_is_still_sent_once_it_adds_up(tmp_path, world):
    cid, arms = world
    rrd = tmp_path / "drift.rrd"
    tele = Telemetry(rrd_path=rrd)
    q = HOME_Q.copy()
    for t in range(40):
        q[0] = HOME_Q[0] + 2e-8 * t  # moves links < 1e-7 m a tick: below the threshold, but it adds up
        reset_arm(cid, arms["left"], q)
        tele.set_time(t, t / 30.0)
        tele.robot("left", cid, arms["left"])
    tele.close()
    ticks = [
        r.tick
        for r in read_recording(rrd).rows("world/robots/left/joints", "Transform3D:child_frame")
        if r.data["Transform3D:child_frame"] == ["left/panda_link1"]
    ]
    assert ticks[0] == 0 and len(ticks) >= 3 and all(b - a >= 2 for a, b in zip(ticks, ticks[1:]))


def test_joint_values_from_the_arm_state_draw_the_arm_as_pybullet_has_it(tmp_path, world):
    """The executor passes the joints it read this tick: the URDF chain must land every link, the two
    fingers apart, where PyBullet has them."""
    from vlinbt.sim.panda import FINGER_JOINTS, read_arm_state

    cid, arms = world
    body = arms["right"]
    rrd = tmp_path / "state.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=3)
    expected = {}
    for t in range(3):
        q = HOME_Q.copy()
        q[1] -= 0.2 * t
        q[5] += 0.15 * t
        reset_arm(cid, body, q)
        for f, opening in zip(FINGER_JOINTS, (0.01 + 0.005 * t, 0.03)):  # held off-centre
            p.resetJointState(body, f, opening, physicsClientId=cid)
        st = read_arm_state(cid, body)
        tele.set_time(t, t / 30.0)
        tele.robot("right", cid, body, joints=(*st.q, *st.finger_q), base=(st.base_pos, st.base_quat))
        expected[t] = {
            link: p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=cid)[4:6]
            for link, j in (("panda_leftfinger", FINGER_JOINTS[0]), ("panda_rightfinger", FINGER_JOINTS[1]))
        }
        expected[t]["panda_grasptarget"] = (st.ee_pos, st.ee_quat)
    tele.close()
    rec = read_recording(rrd)
    for t in range(3):
        rows = _transforms_at(rec, "right", t)
        for link, (pos, quat) in expected[t].items():
            got_pos, got_quat = _world_pose(rows, f"right/{link}")
            np.testing.assert_allclose(got_pos, pos, atol=1e-5, err_msg=f"{link} at tick {t}")
            assert abs(float(np.dot(got_quat, quat))) == pytest.approx(1.0, abs=1e-5)
    with pytest.raises(ValueError, match="7 joint values for 9 moving joints"):
        Telemetry(enabled=True, rrd_path=tmp_path / "bad.rrd").robot("right", cid, body, joints=st.q)

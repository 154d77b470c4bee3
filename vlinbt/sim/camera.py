"""Simulated RGB-D cameras with calibration (intrinsics K and extrinsics) exposed in OpenCV convention.

Camera frame (OpenCV): x right, y down, z forward. ``pose`` is the camera's pose in the world
(position, rotation matrix whose columns are the camera axes in world coordinates). Frames come from
PyBullet's CPU TinyRenderer; depth is converted from the non-linear buffer to metres along the optical axis.

A camera re-renders only when its picture can have changed: when its own pose changed or a body link in its
view moved (by more than ``STILL_TOL``; "in view" is the link's bounding box, widened by ``VIEW_MARGIN_M``,
against the camera's frustum, before and after the move). Otherwise it hands out a copy of its last frame,
which is what the renderer would draw again (the TinyRenderer casts no shadows here, so a link outside the
frustum cannot change a pixel). ``Camera.renders`` and ``Camera.reuses`` count both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

__all__ = [
    "CameraSpec",
    "CameraFrame",
    "Camera",
    "Cameras",
    "intrinsics_matrix",
    "project",
    "VIEW_MARGIN_M",
]

VIEW_MARGIN_M = 0.03  # widens a link's (collision) bounding box to cover its visual shape
# a pose closer than this (metres, quaternion components) to the last rendered one counts as unmoved: bodies
# at rest creep by ~1e-8 m and arms holding still by ~1e-12 per physics step
STILL_TOL = 1e-6


@dataclass
class CameraSpec:
    """How a camera is built. A fixed camera has ``eye``/``target``; a wrist camera names ``mount``."""

    name: str
    width: int = 320
    height: int = 240
    fov_deg: float = 60.0  # vertical field of view
    near: float = 0.02
    far: float = 3.0
    rate_hz: float = 10.0
    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    up: tuple[float, float, float] = (1.0, 0.0, 0.0)
    mount: str | None = None  # arm name for a wrist camera
    mount_offset: tuple[float, float, float] = (0.06, 0.0, 0.02)  # in the hand frame


@dataclass
class CameraFrame:
    """One RGB-D frame with the calibration it was taken with."""

    camera: str
    time_s: float
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres; 0 where invalid
    K: np.ndarray  # (3, 3)
    cam_pos: np.ndarray  # (3,)
    cam_rot: np.ndarray  # (3, 3) columns = camera x, y, z in world
    segmentation: np.ndarray | None = field(default=None, repr=False)  # oracle ablations only


def intrinsics_matrix(width: int, height: int, fov_deg: float) -> np.ndarray:
    f = (height / 2.0) / np.tan(np.deg2rad(fov_deg) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def project(K: np.ndarray, cam_pos: np.ndarray, cam_rot: np.ndarray, point_world) -> np.ndarray:
    """Pixel (u, v) of a world point; u to the right, v down, pixel centres at +0.5."""
    pc = cam_rot.T @ (np.asarray(point_world, dtype=float) - cam_pos)
    uvw = K @ pc
    return uvw[:2] / uvw[2]


def _look_at_rot(eye, target, up) -> np.ndarray:
    f = np.asarray(target, float) - np.asarray(eye, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return np.column_stack([r, -u, f])


def _link_poses(client: int) -> dict[tuple[int, int], tuple]:
    """Every body link's world pose (base as link -1), exactly as PyBullet reports it."""
    out: dict[tuple[int, int], tuple] = {}
    for i in range(p.getNumBodies(physicsClientId=client)):
        b = p.getBodyUniqueId(i, physicsClientId=client)
        out[(b, -1)] = p.getBasePositionAndOrientation(b, physicsClientId=client)
        n = p.getNumJoints(b, physicsClientId=client)
        if n:
            states = p.getLinkStates(b, list(range(n)), computeForwardKinematics=True, physicsClientId=client)
            for j, ls in enumerate(states):
                out[(b, j)] = (ls[4], ls[5])
    return out


def _same_pose(a, b) -> bool:
    return all(abs(x - y) <= STILL_TOL for x, y in zip(a[0], b[0])) and all(
        abs(x - y) <= STILL_TOL for x, y in zip(a[1], b[1])
    )


def _in_frustum(lo, hi, eye: np.ndarray, rot: np.ndarray, half_w: float, half_h: float, far: float) -> bool:
    """Whether a world box [lo, hi] (widened by VIEW_MARGIN_M) may reach into the view frustum of a camera
    at ``eye`` with axes ``rot`` (OpenCV: z forward); ``half_w``/``half_h`` are tan of the half angles.
    Conservative: False only when every corner is outside one frustum plane."""
    lo = np.asarray(lo, float) - VIEW_MARGIN_M
    hi = np.asarray(hi, float) + VIEW_MARGIN_M
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    pc = (corners - eye) @ rot  # camera-frame coordinates, one row per corner
    x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
    outside = (
        (z <= 0.0).all()
        or (z >= far).all()
        or (x > half_w * z).all()
        or (-x > half_w * z).all()
        or (y > half_h * z).all()
        or (-y > half_h * z).all()
    )
    return not outside


class Camera:
    """Renders frames for one CameraSpec in a PyBullet client."""

    def __init__(self, client: int, spec: CameraSpec, mount_body: int | None = None, mount_link: int = 8):
        self.client = client
        self.spec = spec
        self.K = intrinsics_matrix(spec.width, spec.height, spec.fov_deg)
        self._mount_body = mount_body
        self._mount_link = mount_link
        self._proj = p.computeProjectionMatrixFOV(
            spec.fov_deg, spec.width / spec.height, spec.near, spec.far, physicsClientId=client
        )
        self._half_h = float(np.tan(np.deg2rad(spec.fov_deg) / 2.0))
        self._half_w = self._half_h * spec.width / spec.height
        # the last rendered picture and what it showed: (camera pose, link poses, links in view, images)
        self._last: tuple | None = None
        self.renders = 0
        self.reuses = 0

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Current camera position and rotation (columns = camera axes) in the world."""
        s = self.spec
        if self._mount_body is None:
            return np.asarray(s.eye, float), _look_at_rot(s.eye, s.target, s.up)
        ls = p.getLinkState(
            self._mount_body, self._mount_link, computeForwardKinematics=True, physicsClientId=self.client
        )
        pos, quat = np.array(ls[4]), ls[5]
        rot_hand = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        eye = pos + rot_hand @ np.asarray(s.mount_offset)
        forward = rot_hand[:, 2]  # the hand's approach axis
        target = eye + forward
        up = rot_hand[:, 0]
        return eye, _look_at_rot(eye, target, up)

    def render(self, time_s: float, with_segmentation: bool = False) -> CameraFrame:
        """The camera's frame now: rendered, or the last one copied when nothing it shows has moved."""
        s = self.spec
        eye, rot = self.pose()
        poses = _link_poses(self.client)
        images = self._reusable(eye, rot, poses, with_segmentation)
        if images is None:
            images = self._draw(eye, rot, with_segmentation)
            self.renders += 1
            self._last = (eye, rot, poses, self._visible_links(eye, rot, poses), with_segmentation, images)
        else:
            self.reuses += 1
        rgb, depth, segm = (None if a is None else a.copy() for a in images)
        return CameraFrame(s.name, time_s, rgb, depth, self.K.copy(), eye, rot, segm)

    def _visible_links(self, eye, rot, poses) -> set[tuple[int, int]]:
        seen = set()
        for b, j in poses:
            lo, hi = p.getAABB(b, j, physicsClientId=self.client)
            if self._box_in_view(lo, hi, eye, rot):
                seen.add((b, j))
        return seen

    def _reusable(self, eye, rot, poses, with_segmentation: bool):
        """The last frame's images if this camera would draw the same picture now, else None."""
        if self._last is None:
            return None
        eye0, rot0, poses0, seen0, seg0, images = self._last
        if seg0 != with_segmentation or poses.keys() != poses0.keys():
            return None
        if not (
            np.allclose(eye, eye0, rtol=0.0, atol=STILL_TOL)
            and np.allclose(rot, rot0, rtol=0.0, atol=STILL_TOL)
        ):
            return None
        for key, pose in poses.items():
            if _same_pose(pose, poses0[key]):
                continue
            if key in seen0:
                return None  # a link that was in view moved
            lo, hi = (np.asarray(a, float) for a in p.getAABB(key[0], key[1], physicsClientId=self.client))
            if self._box_in_view(lo, hi, eye, rot):
                return None  # a link moved into view
            # a box PyBullet has not updated since a reset (it does so in a physics step) may lag its link:
            # also test a box around the link's origin, before and after, as wide as the whole box's diagonal
            r = float(np.linalg.norm(hi - lo))
            for origin in (np.asarray(pose[0]), np.asarray(poses0[key][0])):
                if self._box_in_view(origin - r, origin + r, eye, rot):
                    return None
        return images

    def _box_in_view(self, lo, hi, eye, rot) -> bool:
        return _in_frustum(lo, hi, eye, rot, self._half_w, self._half_h, self.spec.far)

    def _draw(self, eye, rot, with_segmentation: bool):
        s = self.spec
        target = eye + rot[:, 2]
        up = -rot[:, 1]
        view = p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist(), physicsClientId=self.client)
        flags = 0 if with_segmentation else p.ER_NO_SEGMENTATION_MASK
        _, _, rgba, depth_buf, seg = p.getCameraImage(
            s.width,
            s.height,
            view,
            self._proj,
            renderer=p.ER_TINY_RENDERER,
            flags=flags,
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(s.height, s.width, 4)[:, :, :3].copy()
        d = np.asarray(depth_buf, dtype=np.float32).reshape(s.height, s.width)
        depth = (s.far * s.near / (s.far - (s.far - s.near) * d)).astype(np.float32)
        depth[d >= 1.0] = 0.0
        segm = np.asarray(seg, dtype=np.int32).reshape(s.height, s.width) if with_segmentation else None
        return rgb, depth, segm


class Cameras:
    """Camera frames and calibration: the only view of the world perception gets. Frames carry the
    world's injected camera faults (dropouts, depth noise)."""

    def __init__(self, world):  # the vlinbt.sim.world.World it is a face of
        self._w = world
        self.names = list(world._cameras)

    def spec(self, name: str) -> CameraSpec:
        return self._w._cameras[name].spec

    def render(self, name: str, with_segmentation: bool = False) -> CameraFrame:
        w = self._w
        frame = w._cameras[name].render(w.sim_time, with_segmentation)
        faults = w.config.camera_faults
        if any(a <= w.sim_time < b for a, b in faults.dropouts):
            frame.rgb[:] = 0
            frame.depth[:] = 0.0
        elif faults.depth_noise_m > 0:
            valid = frame.depth > 0
            frame.depth[valid] += w.rng.normal(0.0, faults.depth_noise_m, int(valid.sum())).astype(np.float32)
        return frame

"""Simulated RGB-D cameras with calibration (intrinsics K and extrinsics) exposed in OpenCV convention.

Camera frame (OpenCV): x right, y down, z forward. ``pose`` is the camera's pose in the world
(position, rotation matrix whose columns are the camera axes in world coordinates). Frames come from
PyBullet's CPU TinyRenderer; depth is converted from the non-linear buffer to metres along the optical axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

__all__ = ["CameraSpec", "CameraFrame", "Camera", "Cameras", "intrinsics_matrix", "project"]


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
        s = self.spec
        eye, rot = self.pose()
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
        return CameraFrame(s.name, time_s, rgb, depth, self.K.copy(), eye, rot, segm)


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

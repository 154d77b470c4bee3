"""Simulated RGB-D cameras with calibration (intrinsics K and extrinsics) exposed in OpenCV convention.

Camera frame (OpenCV): x right, y down, z forward. ``pose`` is the camera's pose in the world
(position, rotation matrix whose columns are the camera axes in world coordinates). Frames come from
PyBullet's CPU TinyRenderer or its EGL plugin (``vlinbt.sim.renderer``); depth is converted from the
non-linear buffer to metres along the optical axis.

A camera draws again only what can have changed since its last frame. When its own pose changed (a wrist
camera on a moving arm), or after ``Camera.forget``, it draws the whole frame. Otherwise it compares every
body link's pose with the one it was drawn at (a change above ``STILL_TOL`` is a move): with no moved link
in view it hands out a copy of its last frame; else it draws again only the pixel rectangle around the moved
links' boxes (PyBullet's, widened by ``VIEW_MARGIN_M``) where they were and where they are, through an
off-centre frustum that covers the same pixels, and pastes it in (rectangles above ``PATCH_MAX_SHARE`` of
the frame: the whole frame). Each body with a moved link gets its own rectangle (an arm, a drawer's
cabinet, an object); neighbouring ones are drawn as one where a second draw's fixed cost
(``PATCH_DRAW_PIXELS``) outweighs the pixels between them. This is what drawing the whole frame would give, pixels at triangle edges
aside (the rasteriser's rounding differs in a handful of them), because the TinyRenderer casts no shadows
here: a link cannot change a pixel outside its own outline. The EGL plugin casts shadows, so under it a
camera hands out its last frame only when nothing at all moved and otherwise draws the whole frame (on
llvmpipe a call costs ~15 ms whatever its size against ~22 ms for a whole frame: a patch would save little).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from vlinbt.sim.backdrop import Backdrop
from vlinbt.sim.redraw import VIEW_MARGIN_M, area, box_corners, in_frustum, links, merge_rects
from vlinbt.sim.renderer import quiet_output

__all__ = [
    "CameraSpec",
    "CameraFrame",
    "Camera",
    "Cameras",
    "intrinsics_matrix",
    "project",
    "in_view",
    "VIEW_MARGIN_M",
    "STILL_TOL",
    "PATCH_MAX_SHARE",
]

_merge_rects = merge_rects  # the name the redraw tests know

# a pose closer than this (metres, quaternion components) to the one drawn counts as unmoved (10 um: a
# hundredth of a wrist camera pixel at 10 cm, far less for the overhead camera); bodies
# at rest creep by ~1e-8 m and arms holding still by ~1e-12 per physics step
STILL_TOL = 1e-5
# a frame is drawn whole when the rectangles around what moved would cover more than this share of it
PATCH_MAX_SHARE = 0.6
# what one more draw costs beside its pixels, in pixels (TinyRenderer: ~1.7 ms a call, ~0.4 us a pixel):
# two rectangles are drawn as the one around both when that adds fewer pixels than this
PATCH_DRAW_PIXELS = 4000
# (u, v) pixels by which the EGL plugin's frustum is moved so that its frames line up with the TinyRenderer's
# (measured: the overhead camera's segmentation then agrees in every pixel, not 98.8%)
EGL_PIXEL_SHIFT = (-0.5, 0.5)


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


def in_view(spec: CameraSpec, cam_pos: np.ndarray, cam_rot: np.ndarray, points, max_depth_m: float) -> bool:
    """Whether any of the world ``points`` (N, 3) projects into the image of a camera at (``cam_pos``,
    ``cam_rot``), in front of its near plane and nearer than ``max_depth_m`` along its axis."""
    pc = (np.asarray(points, dtype=float).reshape(-1, 3) - cam_pos) @ cam_rot
    pc = pc[(pc[:, 2] > spec.near) & (pc[:, 2] < max_depth_m)]
    if not len(pc):
        return False
    uv = pc @ intrinsics_matrix(spec.width, spec.height, spec.fov_deg).T
    u, v = uv[:, 0] / uv[:, 2], uv[:, 1] / uv[:, 2]
    return bool(((u >= 0) & (u < spec.width) & (v >= 0) & (v < spec.height)).any())


def _look_at_rot(eye, target, up) -> np.ndarray:
    f = np.asarray(target, float) - np.asarray(eye, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return np.column_stack([r, -u, f])


@dataclass
class _Picture:
    """A camera's last picture and what it shows: each link at the pose (and box) it was drawn with."""

    eye: np.ndarray
    rot: np.ndarray
    keys: list[tuple[int, int]]
    poses: np.ndarray  # (N, 7)
    boxes: np.ndarray  # (N, 2, 3)
    with_segmentation: bool
    images: tuple  # (rgb, depth metres, segmentation or None)


class Camera:
    """Renders frames for one CameraSpec in a PyBullet client.

    ``renders`` counts whole frames drawn, ``patches`` frames of which only the rectangles around the bodies
    that moved were drawn again (``patch_draws`` of them in all; ``patched_share``: their summed share of a
    frame's pixels), ``reuses`` frames handed out again unchanged."""

    def __init__(
        self,
        client: int,
        spec: CameraSpec,
        mount_body: int | None = None,
        mount_link: int = 8,
        renderer: str = "tiny",
        patches: bool | None = None,
        backdrop: Backdrop | None = None,
    ):
        self.client = client
        self.spec = spec
        # "tiny" or "egl" (vlinbt.sim.renderer: the client must have the plugin loaded for "egl")
        self.renderer = renderer
        self._renderer_flag = p.ER_BULLET_HARDWARE_OPENGL if renderer == "egl" else p.ER_TINY_RENDERER
        # whether to draw only the rectangles around what moved (the TinyRenderer's cost is per pixel); never
        # under EGL, whose shadows reach outside a link's outline (see the module docstring)
        self.draw_patches = renderer != "egl" and (patches is None or patches)
        self.K = intrinsics_matrix(spec.width, spec.height, spec.fov_deg)
        # the static bodies drawn once, under frames drawn without them (vlinbt.sim.backdrop): a fixed
        # camera's, under the TinyRenderer
        self._backdrop = backdrop if renderer == "tiny" and mount_body is None else None
        self._mount_body = mount_body
        self._mount_link = mount_link
        self._proj = p.computeProjectionMatrixFOV(
            spec.fov_deg, spec.width / spec.height, spec.near, spec.far, physicsClientId=client
        )
        self._half_h = float(np.tan(np.deg2rad(spec.fov_deg) / 2.0))
        self._half_w = self._half_h * spec.width / spec.height
        self._last: _Picture | None = None
        # a fixed camera's pose, worked out once (its look-at costs two cross products a frame)
        self._fixed = None
        if mount_body is None:
            self._fixed = (np.asarray(spec.eye, float), _look_at_rot(spec.eye, spec.target, spec.up))
        self.renders = 0
        self.patches = 0
        self.patched_share = 0.0
        self.patch_draws = 0
        self.reuses = 0

    def forget(self) -> None:
        """Draw the next frame whole: call after moving bodies outside a physics step (a reset), since the
        link boxes this camera compares are PyBullet's, which a physics step brings up to date."""
        self._last = None

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Current camera position and rotation (columns = camera axes) in the world."""
        s = self.spec
        if self._fixed is not None:
            return self._fixed[0].copy(), self._fixed[1].copy()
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
        """The camera's frame now: drawn whole, drawn again only around what moved, or the last one copied
        when nothing in view moved."""
        s = self.spec
        eye, rot = self.pose()
        keys, poses, boxes = links(self.client)
        if self._backdrop is not None and not self._backdrop.still(keys, poses):
            self._backdrop = None  # a static body was moved
        last = self._last
        plan = self._dirty(eye, rot, keys, poses, boxes, with_segmentation)
        if plan is None:
            images = self._draw(eye, rot, with_segmentation)
            self.renders += 1
            self._last = _Picture(eye, rot, keys, poses, boxes, with_segmentation, images)
        else:
            rects, moved = plan
            images = last.images
            if not rects:
                self.reuses += 1
            else:
                images = tuple(None if a is None else a.copy() for a in images)
                for rect in rects:
                    u0, v0, u1, v1 = rect
                    patch = self._draw(eye, rot, with_segmentation, rect)
                    for whole, part in zip(images, patch):
                        if whole is not None:
                            whole[v0:v1, u0:u1] = part
                    self.patched_share += (u1 - u0) * (v1 - v0) / (s.width * s.height)
                self.patches += 1
                self.patch_draws += len(rects)
            # links that moved too little to count keep the pose they were drawn with (no creeping drift)
            last.poses[moved], last.boxes[moved] = poses[moved], boxes[moved]
            last.images = images
        rgb, depth, segm = (None if a is None else a.copy() for a in images)
        return CameraFrame(s.name, time_s, rgb, depth, self.K.copy(), eye, rot, segm)

    def _dirty(self, eye, rot, keys, poses, boxes, with_segmentation: bool):
        """None when the frame must be drawn whole; else (the pixel rectangles (u0, v0, u1, v1) to draw
        again, none when nothing in view moved; the mask of links that moved)."""
        last, s = self._last, self.spec
        if last is None or last.with_segmentation != with_segmentation or keys != last.keys:
            return None
        if not (
            np.allclose(eye, last.eye, rtol=0.0, atol=STILL_TOL)
            and np.allclose(rot, last.rot, rtol=0.0, atol=STILL_TOL)
        ):
            return None
        moved = np.abs(poses - last.poses).max(axis=1) > STILL_TOL
        if self.renderer == "egl" and moved.any():
            return None  # the plugin casts shadows: a link out of view can still change the picture
        # each moved link's box where it was drawn and where it is now, one rectangle per body
        body = np.array([b for b, _ in keys])[moved]
        pc = (box_corners(np.concatenate([last.boxes[moved], boxes[moved]])) - eye) @ rot
        seen = in_frustum(pc, self._half_w, self._half_h, s.far)
        body = np.concatenate([body, body])[seen]
        pc = pc[seen]
        if len(pc) == 0:
            return [], moved
        if (pc[..., 2] <= s.near).any():
            return None  # reaches in front of the image plane: no rectangle bounds it
        uv = (pc @ self.K.T)[..., :2] / pc[..., 2:3]
        rects = []
        for b in np.unique(body):
            pts = uv[body == b].reshape(-1, 2)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            # two pixels of slack for the rasteriser's rounding, clipped to the image
            u0, v0 = (max(0, int(np.floor(x)) - 2) for x in lo)
            u1, v1 = min(s.width, int(np.ceil(hi[0])) + 2), min(s.height, int(np.ceil(hi[1])) + 2)
            if u1 > u0 and v1 > v0:
                rects.append((u0, v0, u1, v1))
        if rects and not self.draw_patches:
            return None
        rects = merge_rects(rects, PATCH_DRAW_PIXELS)
        if sum(area(r) for r in rects) > PATCH_MAX_SHARE * s.width * s.height:
            return None
        return rects, moved

    def _draw(self, eye, rot, with_segmentation: bool, rect: tuple[int, int, int, int] | None = None):
        """(rgb, depth, segmentation or None) of the whole frame, or of the pixel rectangle ``rect`` only
        (an off-centre frustum through the same pixels)."""
        s = self.spec
        target = eye + rot[:, 2]
        up = -rot[:, 1]
        view = p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist(), physicsClientId=self.client)
        u0, v0, u1, v1 = (0, 0, s.width, s.height) if rect is None else rect
        # the EGL plugin's pixels sit half a pixel off the TinyRenderer's (and K's): its frustum is moved back
        du, dv = EGL_PIXEL_SHIFT if self.renderer == "egl" else (0.0, 0.0)
        if rect is None and du == dv == 0.0:
            proj = self._proj
        else:
            top = s.near * self._half_h
            right = s.near * self._half_w
            proj = p.computeProjectionMatrix(
                -right + 2 * right * (u0 + du) / s.width,
                -right + 2 * right * (u1 + du) / s.width,
                top - 2 * top * (v1 + dv) / s.height,
                top - 2 * top * (v0 + dv) / s.height,
                s.near,
                s.far,
                physicsClientId=self.client,
            )
        w, h = u1 - u0, v1 - v0
        flags = 0 if with_segmentation else p.ER_NO_SEGMENTATION_MASK
        backdrop = self._backdrop
        if backdrop is None:
            rgb, d, segm = self._image(self.client, view, proj, w, h, flags)
        else:
            whole = backdrop.picture(
                (tuple(view), s.width, s.height),
                lambda client: self._image(client, view, self._proj, s.width, s.height, 0),
            )
            with backdrop.hidden():
                frame = self._image(self.client, view, proj, w, h, flags)
            rgb, d, segm = backdrop.compose(whole, frame, (u0, v0, u1, v1))
        depth = (s.far * s.near / (s.far - (s.far - s.near) * d)).astype(np.float32)
        depth[d >= 1.0] = 0.0
        return rgb, depth, segm

    def _image(self, client: int, view, proj, w: int, h: int, flags: int):
        """(rgb, PyBullet's depth buffer, segmentation or None) of a ``w`` x ``h`` draw in ``client``."""
        if self.renderer == "egl":
            with quiet_output():  # the plugin prints a line a frame
                _, _, rgba, depth_buf, seg = p.getCameraImage(
                    w, h, view, proj, renderer=self._renderer_flag, flags=flags, physicsClientId=client
                )
        else:
            _, _, rgba, depth_buf, seg = p.getCameraImage(
                w, h, view, proj, renderer=self._renderer_flag, flags=flags, physicsClientId=client
            )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
        d = np.asarray(depth_buf, dtype=np.float32).reshape(h, w)
        segm = None if flags & p.ER_NO_SEGMENTATION_MASK else np.asarray(seg, dtype=np.int32).reshape(h, w)
        return rgb, d, segm


class Cameras:
    """Camera frames and calibration: the only view of the world perception gets. Frames carry the
    world's injected camera faults (dropouts, depth noise)."""

    def __init__(self, world):  # the vlinbt.sim.world.World it is a face of
        self._w = world
        self.names = list(world._cameras)
        self.renderer: str = world.renderer  # "tiny" or "egl" (vlinbt.sim.renderer)

    def spec(self, name: str) -> CameraSpec:
        return self._w._cameras[name].spec

    def render_counts(self) -> dict[str, dict[str, int]]:
        """Per camera: frames drawn whole, frames drawn again only around what moved (the rectangles drawn for
        them and their summed share of a frame's pixels), and frames handed out again because nothing in view
        moved."""
        return {
            n: {
                "rendered": c.renders,
                "patched": c.patches,
                "patched_share": round(c.patched_share, 2),
                "patch_draws": c.patch_draws,
                "reused": c.reuses,
            }
            for n, c in self._w._cameras.items()
        }

    def camera_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Where camera ``name`` is now (its calibration, what its frames carry; no object's pose): position and rotation (columns = camera axes, OpenCV) in the world."""
        return self._w._cameras[name].pose()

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

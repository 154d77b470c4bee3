"""``CameraFrames``: what a recording keeps of the camera frames it is given.

A frame comes as the executor has it from perception: RGB, metric depth, the pinhole matrix K and the
pose of the camera's optical frame (x right, y down, z forward) in the world. Under
``world/cameras/<name>`` the pose and K are logged when they change, the colour as JPEG and the depth as
16-bit millimetres (``depth_millimetres``, logged with ``meter=1000``: half the bytes of float32 metres,
and whole millimetres compress about ten times better in the file's chunks). With ``"changed"`` frames,
a frame is kept only when it shows something the camera's last kept frame did not (``FrameChange``), or
2 s of sim time after it; with ``"all"`` every frame is.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import rerun as rr

from vlinbt.telemetry.blueprint import WORLD
from vlinbt.telemetry.stream_clock import StreamClock
from vlinbt.telemetry.tree_view import sanitise

__all__ = ["CameraFrames", "FrameChange", "depth_millimetres", "jpeg_image", "FRAME_MODES", "JPEG_QUALITY"]

FRAME_MODES = ("changed", "all")
JPEG_QUALITY = 80


def depth_millimetres(depth: np.ndarray) -> np.ndarray:
    """Metric depth (m) as uint16 millimetres, rounded; 0 (Rerun's "no depth") where not finite or
    not positive, 65535 past 65.5 m."""
    d = np.asarray(depth, dtype=np.float32)
    mm = np.rint(np.nan_to_num(d, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


def jpeg_image(rgb: np.ndarray, quality: int = JPEG_QUALITY) -> rr.EncodedImage:
    """An (H, W, 3) uint8 RGB image as a JPEG ``EncodedImage``, encoded by OpenCV (libjpeg-turbo: about
    half the CPU time of ``rr.Image(rgb).compress``, which goes through Pillow)."""
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:  # not expected for uint8 RGB; Rerun's own encoder then
        return rr.Image(rgb).compress(jpeg_quality=quality)
    return rr.EncodedImage(contents=data.tobytes(), media_type="image/jpeg")


class FrameChange:
    """Whether a camera's frame differs from the last one kept for that camera.

    Frames are compared on every ``step``-th pixel of each axis: a pixel changed when its depth moved more
    than ``depth_mm`` or a colour channel more than ``rgb_levels``. The simulator renders a still scene to
    the same pixels, so a frame with no changed pixel shows nothing new. ``keep_s`` bounds how long a
    camera goes without a kept frame even so.
    """

    def __init__(self, step: int = 2, depth_mm: int = 3, rgb_levels: int = 8, keep_s: float = 2.0) -> None:
        self.step, self.depth_mm, self.rgb_levels, self.keep_s = step, depth_mm, rgb_levels, keep_s
        self._last: dict[str, tuple[np.ndarray, np.ndarray | None, float | None]] = {}

    def changed(self, camera: str, rgb: np.ndarray, depth: np.ndarray | None, sim_time: float | None) -> bool:
        """True when this frame (``depth`` in metres) should be kept (and it becomes the camera's last kept
        frame)."""
        s = self.step
        small_rgb = rgb[::s, ::s].astype(np.int16)
        # the compared pixels' millimetres only: the whole frame's are worked out only for a kept frame
        small_depth = None if depth is None else depth_millimetres(depth[::s, ::s]).astype(np.int32)
        last = self._last.get(camera)
        if last is not None and last[0].shape == small_rgb.shape:
            l_rgb, l_depth, l_time = last
            stale = sim_time is None or l_time is None or sim_time - l_time >= self.keep_s
            same_depth = (small_depth is None) == (l_depth is None) and (
                small_depth is None or int(np.abs(small_depth - l_depth).max()) <= self.depth_mm
            )
            if not stale and same_depth and int(np.abs(small_rgb - l_rgb).max()) <= self.rgb_levels:
                return False
        self._last[camera] = (small_rgb, small_depth, sim_time)
        return True


class CameraFrames:
    """The camera frames of one recording (``clock``), kept as ``mode`` (one of ``FRAME_MODES``) says."""

    def __init__(self, clock: StreamClock, mode: str) -> None:
        self._clock = clock
        self._frame_change = FrameChange() if mode == "changed" else None
        self._last_logged: dict[str, object] = {}  # "<entity>#pose" / "<entity>#K" -> what was logged

    def log(
        self,
        name: str,
        rgb: np.ndarray,
        depth: np.ndarray | None,
        K: np.ndarray,
        cam_pos: Sequence[float],
        cam_quat: Sequence[float],
    ) -> None:
        """One frame of camera ``name`` at the current time (see ``Telemetry.camera``)."""
        clock = self._clock
        base = f"{WORLD}/cameras/{sanitise(name)}"
        rgb = np.asarray(rgb)
        if rgb.ndim == 3 and rgb.shape[2] == 4:
            rgb = rgb[:, :, :3]  # PyBullet gives RGBA; JPEG has no alpha
        rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
        h, w = rgb.shape[:2]
        pose = (
            np.round(np.asarray(cam_pos, float), 5).tobytes(),
            np.round(np.asarray(cam_quat, float), 5).tobytes(),
        )
        if self._last_logged.get(base + "#pose") != pose:
            self._last_logged[base + "#pose"] = pose
            clock.stream().log(base, rr.Transform3D(translation=cam_pos, quaternion=cam_quat))
        intr = (np.asarray(K, float).tobytes(), w, h)
        if self._last_logged.get(base + "#K") != intr:
            self._last_logged[base + "#K"] = intr
            clock.stream().log(
                base,
                rr.Pinhole(
                    image_from_camera=np.asarray(K, float),
                    resolution=[w, h],
                    camera_xyz=rr.ViewCoordinates.RDF,
                    image_plane_distance=0.15,
                ),
            )
        if self._frame_change is not None and not self._frame_change.changed(base, rgb, depth, clock.sim):
            return
        clock.stream().log(f"{base}/rgb", jpeg_image(rgb))
        if depth is not None:
            clock.stream().log(f"{base}/depth", rr.DepthImage(depth_millimetres(depth), meter=1000.0))

"""PyBullet camera matrices in the form ``Telemetry.camera`` takes: optical pose, intrinsics K, metric depth;
and what ``Telemetry.camera`` stores of a frame.

``getCameraImage`` works with OpenGL matrices (column-major, camera looking down -z, y up) and returns a
non-linear depth buffer. Rerun's ``Pinhole`` here uses the optical convention RDF (x right, y down,
z forward) and ``DepthImage`` takes a depth unit (``meter``). These helpers convert once, in one place.

A recording keeps depth as 16-bit millimetres (``depth_millimetres``, logged with ``meter=1000``): half
the bytes of float32 metres, and whole millimetres compress about ten times better in the file's chunks.
``FrameChange`` tells whether a frame shows anything the last stored one of its camera did not.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "optical_pose_from_view",
    "intrinsics_from_projection",
    "depth_from_zbuffer",
    "near_far_from_projection",
    "depth_millimetres",
    "FrameChange",
]

_GL_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def _gl(matrix: Sequence[float]) -> np.ndarray:
    """A PyBullet 16-float column-major matrix as a row-major 4x4 array."""
    return np.asarray(matrix, dtype=float).reshape(4, 4).T


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """xyzw quaternion of a 3x3 rotation matrix (Shepperd's method, stable for all angles)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def optical_pose_from_view(view_matrix: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and xyzw orientation in the world, optical axes (RDF), from a view matrix."""
    v = _gl(view_matrix)
    r_cw_gl = v[:3, :3].T  # camera (GL axes) -> world
    pos = -r_cw_gl @ v[:3, 3]
    return pos, _quat_from_matrix(r_cw_gl @ _GL_TO_OPTICAL)


def intrinsics_from_projection(projection_matrix: Sequence[float], width: int, height: int) -> np.ndarray:
    """The 3x3 pinhole matrix K (pixels) of a symmetric OpenGL projection for a width x height image."""
    pm = _gl(projection_matrix)
    fx = pm[0, 0] * width / 2.0
    fy = pm[1, 1] * height / 2.0
    return np.array([[fx, 0.0, width / 2.0], [0.0, fy, height / 2.0], [0.0, 0.0, 1.0]])


def near_far_from_projection(projection_matrix: Sequence[float]) -> tuple[float, float]:
    """The near and far clip distances (m) encoded in an OpenGL perspective projection."""
    pm = _gl(projection_matrix)
    a, b = pm[2, 2], pm[2, 3]
    return b / (a - 1.0), b / (a + 1.0)


def depth_from_zbuffer(zbuffer: np.ndarray, projection_matrix: Sequence[float]) -> np.ndarray:
    """Metric depth along the optical axis (float32 metres) from PyBullet's [0, 1] depth buffer."""
    near, far = near_far_from_projection(projection_matrix)
    z = np.asarray(zbuffer, dtype=np.float64)
    return (far * near / (far - (far - near) * z)).astype(np.float32)


def depth_millimetres(depth: np.ndarray) -> np.ndarray:
    """Metric depth (m) as uint16 millimetres, rounded; 0 (Rerun's "no depth") where not finite or
    not positive, 65535 past 65.5 m."""
    d = np.asarray(depth, dtype=np.float32)
    mm = np.rint(np.nan_to_num(d, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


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

    def changed(
        self, camera: str, rgb: np.ndarray, depth_mm: np.ndarray | None, sim_time: float | None
    ) -> bool:
        """True when this frame should be kept (and it becomes the camera's last kept frame)."""
        s = self.step
        small_rgb = rgb[::s, ::s].astype(np.int16)
        small_depth = None if depth_mm is None else depth_mm[::s, ::s].astype(np.int32)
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

"""Localisation: mask pixels + depth + calibration -> world points -> object pose; handle -> drawer opening.

Every visible point of a box-shaped object (top face and the side faces a camera sees) lies inside the
object's footprint, so the footprint is recovered by a minimum-area rectangle over the points' (x, y),
made to agree with the class's known size. Height comes from the top-face points and the known height.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from vlinbt.furniture import Cabinet
from vlinbt.perception.catalogue import ClassModel
from vlinbt.sim.camera import CameraFrame

__all__ = [
    "PIXEL_SAMPLE_UV",
    "ObjectMeasurement",
    "DrawerMeasurement",
    "valid_depth",
    "backproject",
    "fit_footprint",
    "measure_object",
    "measure_handle",
    "handle_bay",
    "hidden_space",
    "wrap_yaw",
    "oversized",
]


@dataclass
class ObjectMeasurement:
    """One camera's view of one object.

    position: centre of the object's bounding box (world, m); yaw: long-axis direction (rad, wrapped to
    the class symmetry); size: fitted extent (long, short) and the known height; top_z: top surface.
    quality: visible share of the footprint (1 = the whole outline seen); complete: not cut by the image
    border; n_points: pixels used; area_share: seen surface over the footprint area.
    """

    position: np.ndarray
    yaw: float
    size: np.ndarray
    top_z: float
    quality: float
    complete: bool
    n_points: int
    camera: str = ""
    area_share: float = 1.0  # visible surface over the footprint's area (a sliver is small)


@dataclass
class DrawerMeasurement:
    """One camera's view of one drawer's handle: the bar centre and the opening it implies."""

    name: str
    handle_position: np.ndarray
    opening: float
    n_points: int
    camera: str = ""


def wrap_yaw(yaw: float, symmetry_deg: float = 180.0) -> float:
    """Wrap an angle into [-period/2, period/2) for an object with that rotational symmetry."""
    period = np.deg2rad(symmetry_deg) if symmetry_deg > 0 else 2 * np.pi
    return float((yaw + period / 2) % period - period / 2)


PARTIAL_QUALITY = 0.7  # below this share of the outline seen, a view is partial

# Where in its pixel the renderer samples the scene, in (u, v) from the pixel's top-left corner. PyBullet's
# TinyRenderer samples at integer window coordinates with rows counted from the bottom, i.e. the pixel's
# bottom-left corner; assuming the centre (0.5, 0.5) biases every position by half a pixel (3 mm overhead).
PIXEL_SAMPLE_UV = (0.0, 1.0)


def valid_depth(frame: CameraFrame, near: float = 0.02, far: float = 2.9) -> np.ndarray:
    """Pixels whose depth is a usable number (not NaN/inf, not 0 = no return, not at the far plane)."""
    d = frame.depth
    with np.errstate(invalid="ignore"):
        return np.isfinite(d) & (d > near) & (d < far)


def backproject(
    frame: CameraFrame,
    mask: np.ndarray,
    valid: np.ndarray | None = None,
    box: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """World points (N, 3) of the mask's pixels with valid depth (only inside ``box`` = (u0, v0, u1, v1)
    when given, which is faster for a small object)."""
    if valid is None:
        valid = valid_depth(frame)
    u0, v0, u1, v1 = box if box is not None else (0, 0, mask.shape[1], mask.shape[0])
    v, u = np.nonzero(mask[v0:v1, u0:u1] & valid[v0:v1, u0:u1])
    u, v = u + u0, v + v0
    if v.size == 0:
        return np.zeros((0, 3))
    d = frame.depth[v, u].astype(np.float64)
    K = frame.K
    x = (u + PIXEL_SAMPLE_UV[0] - K[0, 2]) / K[0, 0] * d
    y = (v + PIXEL_SAMPLE_UV[1] - K[1, 2]) / K[1, 1] * d
    pc = np.stack([x, y, d], axis=1)
    return pc @ frame.cam_rot.T + frame.cam_pos


def _min_area_axes(xy: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Angle of the minimum-area enclosing rectangle and the points' extents along its two axes."""
    hull = cv2.convexHull(xy.astype(np.float32))[:, 0, :].astype(np.float64)
    if len(hull) < 3:
        hull = xy
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.round(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2), 6))
    c, s = np.cos(angles), np.sin(angles)
    a = hull[:, 0][None, :] * c[:, None] + hull[:, 1][None, :] * s[:, None]
    b = -hull[:, 0][None, :] * s[:, None] + hull[:, 1][None, :] * c[:, None]
    area = (a.max(1) - a.min(1)) * (b.max(1) - b.min(1))
    k = int(np.argmin(area))
    theta = float(angles[k])
    return theta, np.array([a[k].min(), a[k].max()]), np.array([b[k].min(), b[k].max()])


def _centre_on_axis(
    lo: float, hi: float, length: float, prior: float | None, grow: tuple[bool, bool] = (True, True)
) -> float:
    """Centre coordinate of an object of known ``length`` whose visible part spans [lo, hi].

    When less than the full length is seen, any centre in [hi - length/2, lo + length/2] explains the
    view; the prior (last estimate) picks one; without one, the object extends past the end(s) it may
    be hidden beyond (``grow``: below lo, above hi), else the middle.
    """
    a, b = hi - length / 2, lo + length / 2
    if a >= b:
        return (lo + hi) / 2
    if prior is not None:
        return float(np.clip(prior, a, b))
    if grow == (False, True):
        return b
    if grow == (True, False):
        return a
    return (lo + hi) / 2


def hidden_space(
    frame: CameraFrame, mask: np.ndarray, valid: np.ndarray, top_z: float, margin_m: float = 0.01
) -> Callable[[np.ndarray], np.ndarray]:
    """A test of where, on the plane z = top_z, an object seen through ``mask`` could extend unseen: a
    point is hidden when it falls outside the image, behind something nearer the camera, on a pixel
    without depth, or on the object's own pixels; where the camera sees past it, the object is not."""
    h, w = mask.shape
    K, R, c = frame.K, frame.cam_rot, frame.cam_pos

    def test(xy: np.ndarray) -> np.ndarray:
        pw = np.column_stack([xy, np.full(len(xy), top_z)])
        pc = (pw - c) @ R
        z = pc[:, 2]
        ahead = z > 1e-3
        zs = np.where(ahead, z, 1.0)
        u = np.round(K[0, 0] * pc[:, 0] / zs + K[0, 2] - PIXEL_SAMPLE_UV[0]).astype(int)
        v = np.round(K[1, 1] * pc[:, 1] / zs + K[1, 2] - PIXEL_SAMPLE_UV[1]).astype(int)
        inside = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        out = ~inside
        ui, vi = u[inside], v[inside]
        d = frame.depth[vi, ui]
        with np.errstate(invalid="ignore"):
            out[inside] = ~valid[vi, ui] | mask[vi, ui] | (d < z[inside] - margin_m)
        return out

    return test


def _may_grow(hidden, ax, bx, lo, hi, blo, bhi) -> tuple[bool, bool]:
    """Whether the object could continue unseen past the low / high end of its visible span along ``ax``.

    A box's end is straight across its width, so one place just past an end where the camera sees
    something else (the desk) rules that end out."""
    if hidden is None:
        return True, True
    inset = 0.15 * (bhi - blo)
    bs = np.linspace(blo + inset, bhi - inset, 5)
    res = []
    for end, sign in ((lo, -1.0), (hi, 1.0)):
        aa, bb = np.meshgrid(end + sign * np.array([0.008, 0.02]), bs)
        xy = aa.reshape(-1, 1) * ax + bb.reshape(-1, 1) * bx
        res.append(bool(np.all(hidden(xy))))
    return res[0], res[1]


def oversized(ext: np.ndarray, model: ClassModel, sample_step: float = 0.0, tol: float = 0.08) -> bool:
    """A fitted (long, short) extent too big for the class: the rectangle is skewed or not this object."""
    return bool(
        ext[0] > model.size[0] * (1 + tol) + sample_step or ext[1] > model.size[1] * (1 + tol) + sample_step
    )


def fit_footprint(
    xy: np.ndarray,
    model: ClassModel,
    prior_xy: np.ndarray | None = None,
    prior_yaw: float | None = None,
    hidden: Callable[[np.ndarray], np.ndarray] | None = None,
    sample_step: float = 0.0,
    cut: bool = False,
) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Footprint centre (x, y), long-axis yaw, fitted (long, short) extent and quality of points ``xy``.

    ``hidden`` (see ``hidden_space``) tells a partial view without a prior which way the object may
    extend out of sight. ``sample_step`` is the pixel spacing on the object: sampled points fall short of
    a face's edges by up to one step, which the quality (visible share of the outline) allows for.
    ``cut``: the view is cut by the image border, so part of its outline is the border's."""
    theta, ea, eb = _min_area_axes(xy)
    length, width = model.size[0], model.size[1]
    la, lb = ea[1] - ea[0], eb[1] - eb[0]

    def cost(long_ext: float, short_ext: float, yaw: float) -> float:
        over = max(0.0, long_ext - length * 1.05) / length + max(0.0, short_ext - width * 1.05) / width
        under = max(0.0, length - long_ext) / length + max(0.0, width - short_ext) / width
        c = 10 * over + under
        if prior_yaw is not None:
            d = abs(wrap_yaw(yaw - prior_yaw, 180.0))
            c += 0.5 * d / (np.pi / 2)
        return c

    # which of the rectangle's axes is the object's long side
    if cost(la, lb, theta) <= cost(lb, la, theta + np.pi / 2):
        yaw, long_rng, short_rng = theta, ea, eb
    else:
        yaw, long_rng, short_rng = theta + np.pi / 2, eb, -ea[::-1]

    def share(ext_long: float, ext_short: float) -> float:
        return float(
            min(1.0, (ext_long + sample_step) / length) * min(1.0, (ext_short + sample_step) / width)
        )

    quality = share(long_rng[1] - long_rng[0], short_rng[1] - short_rng[0])
    oversize = oversized(
        np.array([long_rng[1] - long_rng[0], short_rng[1] - short_rng[0]]), model, sample_step
    )
    if prior_yaw is not None and (quality < PARTIAL_QUALITY or cut or oversize):
        # the outline is partly an occluder's or the border's edge (a rectangle fitted to it can be
        # skewed and too big): keep the known orientation
        yaw = float(prior_yaw)
    ax = np.array([np.cos(yaw), np.sin(yaw)])
    bx = np.array([-np.sin(yaw), np.cos(yaw)])
    if yaw == prior_yaw:
        pa_all, pb_all = xy @ ax, xy @ bx
        long_rng = np.array([pa_all.min(), pa_all.max()])
        short_rng = np.array([pb_all.min(), pb_all.max()])
    pa = pb = None
    if prior_xy is not None:
        pa, pb = float(prior_xy @ ax), float(prior_xy @ bx)
    grow_a = grow_b = (True, True)
    if hidden is not None and prior_xy is None:
        grow_a = _may_grow(hidden, ax, bx, long_rng[0], long_rng[1], short_rng[0], short_rng[1])
        grow_b = _may_grow(hidden, bx, ax, short_rng[0], short_rng[1], long_rng[0], long_rng[1])
    ca = _centre_on_axis(long_rng[0], long_rng[1], length, pa, grow_a)
    cb = _centre_on_axis(short_rng[0], short_rng[1], width, pb, grow_b)
    centre = ca * ax + cb * bx
    ext = np.array([long_rng[1] - long_rng[0], short_rng[1] - short_rng[0]])
    quality = share(ext[0], ext[1])
    return centre, wrap_yaw(yaw, model.symmetry_deg), ext, quality


def measure_object(
    frame: CameraFrame,
    points: np.ndarray,
    model: ClassModel,
    complete: bool,
    prior_xy: np.ndarray | None = None,
    prior_yaw: float | None = None,
    min_points: int = 8,
    mask: np.ndarray | None = None,
    valid: np.ndarray | None = None,
) -> ObjectMeasurement | None:
    """Pose of one object from its world points; None when the points cannot be this object.

    With the pixel ``mask`` (and ``valid`` depth) a partial first sighting is completed towards the side
    where the object is hidden (behind an arm, past the image border)."""
    if len(points) < min_points:
        return None
    z = points[:, 2]
    if model.open_top:
        top_z = float(np.percentile(z, 98))  # the rim; the floor inside is lower
    else:
        hi = np.percentile(z, 90)
        top_z = float(np.median(z[z >= hi - 0.005]))
    # pixel spacing on the top face: how far sampled points can fall short of its edges
    step = float(np.linalg.norm(frame.cam_pos - np.median(points, axis=0)) / frame.K[0, 0])
    cut = not complete
    centre, yaw, ext, quality = fit_footprint(
        points[:, :2], model, prior_xy, prior_yaw, sample_step=step, cut=cut
    )
    partial = quality < PARTIAL_QUALITY or cut
    if partial and prior_xy is None and mask is not None:
        valid = valid_depth(frame) if valid is None else valid
        hidden = hidden_space(frame, mask, valid, top_z)
        centre, yaw, ext, quality = fit_footprint(points[:, :2], model, None, None, hidden, step, cut)
    length, width, height = model.size
    # a blob much larger than the object is something else (or two objects run together); a partial
    # view must fit the class closely, since its rectangle's orientation is the least certain
    if ext[0] > length * 1.25 + 0.01 or ext[1] > width * 1.3 + 0.01:
        return None
    if partial and oversized(ext, model, step):
        return None
    pos = np.array([centre[0], centre[1], top_z - height / 2])
    return ObjectMeasurement(
        pos,
        yaw,
        np.array([ext[0], ext[1], height]),
        top_z,
        quality,
        complete,
        len(points),
        frame.camera,
        float(min(1.0, len(points) * step**2 / (length * width))),
    )


def handle_bay(cabinet: Cabinet, point: np.ndarray) -> tuple[str, float] | None:
    """The drawer of ``cabinet`` whose pull tab a green point can belong to and how far across its bay it
    lies (m), or None when the point is not in front of any of its bays, where a tab can be."""
    along, across = cabinet.axes(point[:2])
    if not -(cabinet.travel + 0.2) <= along - cabinet.front_along <= 0.1:
        return None
    name = min(cabinet.drawers, key=lambda d: abs(cabinet.bay_across(d) - across))
    off = abs(cabinet.bay_across(name) - across)
    return (name, off) if off <= 0.06 else None


def measure_handle(points: np.ndarray, cabinet: Cabinet, camera: str = "") -> DrawerMeasurement | None:
    """Which drawer of ``cabinet`` a green pull-tab blob belongs to and how far that drawer is open.

    Measured along and across the cabinet's axes: the tab's cross bar (the top-face points beside the
    stem) is centred ``handle_offset`` in front of the drawer front, so its position along gives the
    opening; the stem alone (bar hidden) gives a coarser answer.
    """
    if len(points) < 4:
        return None
    top = points[points[:, 2] > cabinet.handle_top_z - 0.006]
    if len(top) < 3:
        return None
    ab = cabinet.axes_rows(top)
    y = float(np.median(ab[:, 1]))
    name = min(cabinet.drawers, key=lambda d: abs(cabinet.bay_across(d) - y))
    bay = cabinet.bay_across(name)
    if abs(bay - y) > 0.06:
        return None
    bar = ab[np.abs(ab[:, 1] - bay) > cabinet.stem_width / 2 + 0.003]
    off_x = cabinet.handle_offset[0]
    if len(bar) >= 2:
        front = float(np.mean(bar[:, 0])) - off_x
    else:
        front = float(np.mean(ab[:, 0])) + cabinet.stem_length / 2
    opening = float(np.clip(cabinet.front_along - front, 0.0, cabinet.travel))
    # reject green things nowhere near where a handle can be
    if not -0.02 <= cabinet.front_along - front <= cabinet.travel + 0.03:
        return None
    return DrawerMeasurement(name, cabinet.handle_position(name, opening), opening, len(points), camera)

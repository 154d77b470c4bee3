"""A fixed camera's picture of the static bodies (the desk), drawn once, under frames drawn without them.

Under the TinyRenderer a frame costs mostly per pixel a body covers, and the desk covers every pixel of
the overhead camera's view: ~15 of the ~35 ms of a whole 320x240 frame, and the same share of a redrawn
rectangle (measured on find_mouse). A fixed camera sees a body that never moves the same in every frame, so
``Backdrop`` draws the static bodies once, alone, in a PyBullet client of their own (built there by the
same function that built them in the world); each frame is then drawn with their visuals hidden (alpha 0:
the TinyRenderer draws no such shape, depth and segmentation included) and every pixel is the nearer of
the two pictures', by their depth buffers (the frame's on a tie: drawn after the static bodies, it wins a
tie in one draw too), with the segmentation's body ids mapped back to the world's.

The TinyRenderer casts no shadows here and shades each fragment on its own, so that is the picture drawing
everything at once gives, pixel for pixel (tests/sim/test_backdrop.py: colour, depth and segmentation of a
whole frame, and of redrawn rectangles against drawing them with the desk). Not under EGL (its shadows
fall across bodies) nor in the GUI (the desk would flicker); the camera stops using it when a static body
has moved.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import contextmanager

import numpy as np
import pybullet as p

__all__ = ["Backdrop"]

# (rgb (H, W, 3) uint8, depth buffer (H, W) float32 as PyBullet gives it, segmentation (H, W) int32)
Raw = tuple[np.ndarray, np.ndarray, np.ndarray]


class Backdrop:
    """The static bodies of ``client``: each as (its body id, a function that builds it in a given client
    and returns its id there). Each has one visual colour per link, which ``hidden`` restores exactly."""

    def __init__(self, client: int, static: Sequence[tuple[int, Callable[[int], int]]]):
        self.client = client
        self.static = [body for body, _ in static]
        self._builders = [build for _, build in static]
        # each visual's link and colour, to hide and show them again
        self._visuals = [
            (body, shape[1], tuple(shape[7]))
            for body in self.static
            for shape in p.getVisualShapeData(body, physicsClientId=client)
        ]
        self._poses = {
            body: sum(p.getBasePositionAndOrientation(body, physicsClientId=client), ())
            for body in self.static
        }
        self._pictures: dict[tuple, Raw] = {}

    def still(self, keys: Sequence[tuple[int, int]], poses: np.ndarray) -> bool:
        """Whether every static body is where it was built (``keys``/``poses``: every link's, as
        ``vlinbt.sim.redraw.links`` reads them)."""
        at = {b: i for i, (b, link) in enumerate(keys) if link == -1}
        return all(b in at and np.array_equal(poses[at[b]], self._poses[b]) for b in self.static)

    def picture(self, key: tuple, draw: Callable[[int], Raw]) -> Raw:
        """The static bodies alone as ``draw(client)`` draws them (a whole frame, with segmentation), in a
        client of their own: drawn at the first call for ``key`` (the camera's view and image size)."""
        hit = self._pictures.get(key)
        if hit is not None:
            return hit
        own = p.connect(p.DIRECT)
        try:
            ids = [build(own) for build in self._builders]
            rgb, depth, seg = draw(own)
        finally:
            p.disconnect(own)
        mapped = seg.copy()
        for there, here in zip(ids, self.static):
            mapped[seg == there] = here
        self._pictures[key] = (rgb, depth, mapped)
        return self._pictures[key]

    @contextmanager
    def hidden(self):
        """The static bodies' visuals hidden in the world's client for a draw, then shown again."""
        c = self.client
        for body, link, rgba in self._visuals:
            p.changeVisualShape(body, link, rgbaColor=rgba[:3] + (0.0,), physicsClientId=c)
        try:
            yield
        finally:
            for body, link, rgba in self._visuals:
                p.changeVisualShape(body, link, rgbaColor=rgba, physicsClientId=c)

    @staticmethod
    def compose(whole: Raw, frame: tuple, rect: tuple[int, int, int, int]) -> tuple:
        """``frame`` (rgb, depth buffer, segmentation or None) drawn without the static bodies over the pixel
        rectangle ``rect`` (u0, v0, u1, v1) of ``whole``, with the static bodies where they are nearer."""
        u0, v0, u1, v1 = rect
        b_rgb, b_depth, b_seg = (a[v0:v1, u0:u1] for a in whole)
        rgb, depth, seg = frame  # fresh arrays of the draw: written in place
        back = b_depth < depth
        np.copyto(rgb, b_rgb, where=back[:, :, None])
        np.copyto(depth, b_depth, where=back)
        if seg is not None:
            np.copyto(seg, b_seg, where=back)
        return rgb, depth, seg

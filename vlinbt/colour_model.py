"""The detector's colour window of an albedo (``ColourModel``), and the test of whether two windows could be
told apart: the same per-pixel window test ``mask`` applies. The catalogue (``vlinbt.catalogue``) derives
one per class; the colour detector (``vlinbt.perception.detection``) matches pixels against it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

__all__ = ["ColourModel"]

_NEUTRAL_SAT = 64  # below this saturation (0..255) a colour's hue is poorly defined


@dataclass(frozen=True)
class ColourModel:
    """A colour window in OpenCV HSV (H 0..180, S and V 0..255) derived from an albedo.

    A rendered face shows the albedo times a shading factor, so a pixel matches when its hue and
    saturation are near the albedo's and its brightness is within ``value_scale`` of the albedo's."""

    hue: float
    sat: float
    value: float
    hue_tol: float
    sat_tol: float
    value_scale: tuple[float, float]

    @classmethod
    def from_rgb(cls, rgb, hue_tol: float, sat_tol: float, value_scale) -> ColourModel:
        px = np.clip(np.round(np.asarray(rgb, float) * 255), 0, 255).astype(np.uint8).reshape(1, 1, 3)
        h, s, v = (float(x) for x in cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[0, 0])
        return cls(h, s, v, hue_tol, sat_tol, (float(value_scale[0]), float(value_scale[1])))

    @classmethod
    def derived(cls, rgb) -> ColourModel:
        """The default window of an albedo: 8 hue and 40 saturation units; a near-neutral colour (grey,
        graphite), whose hue is poorly defined, gets 40 and 22, so its brightness keeps it apart."""
        plain = cls.from_rgb(rgb, 8.0, 40.0, (0.4, 1.15))
        if plain.sat < _NEUTRAL_SAT:
            return replace(plain, hue_tol=40.0, sat_tol=22.0)
        return plain

    def ranges(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``cv2.inRange`` bounds; two ranges where the hue window wraps around red."""
        s0, s1 = max(0.0, self.sat - self.sat_tol), min(255.0, self.sat + self.sat_tol)
        v0, v1 = max(0.0, self.value * self.value_scale[0]), min(255.0, self.value * self.value_scale[1])
        h0, h1 = self.hue - self.hue_tol, self.hue + self.hue_tol
        spans = [(h0, h1)]
        if h0 < 0:
            spans = [(0.0, h1), (180.0 + h0, 179.0)]
        elif h1 > 179:
            spans = [(h0, 179.0), (0.0, h1 - 180.0)]
        return [
            (np.array([a, s0, v0], dtype=np.uint8), np.array([min(b, 179.0), s1, v1], dtype=np.uint8))
            for a, b in ((max(0.0, a), b) for a, b in spans)
        ]

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """Boolean mask (uint8 0/255) of the pixels of an HSV image that match this colour."""
        out = None
        for lo, hi in self.ranges():
            m = cv2.inRange(hsv, lo, hi)
            out = m if out is None else cv2.bitwise_or(out, m)
        return out

    def matches_albedo(self, other: ColourModel) -> bool:
        """Whether this window takes pixels of ``other``'s albedo: its hue and saturation, at a brightness
        within ``other``'s own range (the window test ``mask`` applies to each pixel)."""
        dh = abs(self.hue - other.hue)
        dh = min(dh, 180.0 - dh)
        lo = max(self.value * self.value_scale[0], other.value * other.value_scale[0])
        hi = min(self.value * self.value_scale[1], other.value * other.value_scale[1])
        return dh <= self.hue_tol and abs(self.sat - other.sat) <= self.sat_tol and lo <= hi

    def confused_with(self, other: ColourModel) -> bool:
        """The detector could not tell the two apart: either window takes the other's pixels."""
        return self.matches_albedo(other) or other.matches_albedo(self)

    def describe(self) -> str:
        return f"hue {self.hue:g}, saturation {self.sat:g}, value {self.value:g}"

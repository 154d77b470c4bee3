"""The object catalogue perception works from: class sizes and colour models (``catalogue.yaml``).

This is static prior knowledge, like a product database: what a mouse looks like and how big it is. It is
read from a file so a new object class is a YAML entry, not code. The simulator builds its objects from
the same file (``vlinbt.sim.objects``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vlinbt.config_files import read_yaml_file
from vlinbt.errors import ConfigError
from vlinbt.schema import Field, validate

__all__ = ["ColourModel", "ClassModel", "Catalogue", "load_catalogue", "DEFAULT_CATALOGUE_PATH"]

DEFAULT_CATALOGUE_PATH = Path(__file__).with_name("catalogue.yaml")

_COLOUR = Field(
    "dict",
    required=True,
    schema={
        "hue_tol": Field("float", default=8.0, help="OpenCV hue units (0..180)"),
        "sat_tol": Field("float", default=40.0, help="saturation units (0..255)"),
        "value_scale": Field("vec", n=2, default=[0.4, 1.15], help="brightness window as albedo multiples"),
    },
)
_SCHEMA = Field(
    "dict",
    schema={
        "classes": Field(
            "map",
            required=True,
            item=Field(
                "dict",
                schema={
                    "kind": Field("str", required=True, choices=("item", "surface", "box")),
                    "size": Field("vec", n=3, required=True),
                    "rgb": Field("vec", n=3, required=True),
                    "colour": _COLOUR,
                    "symmetry_deg": Field("float", default=180.0),
                    "open_top": Field("bool", default=False),
                },
            ),
        ),
        "handle": Field(
            "dict", required=True, schema={"rgb": Field("vec", n=3, required=True), "colour": _COLOUR}
        ),
    },
)


@dataclass(frozen=True)
class ColourModel:
    """A colour window in OpenCV HSV (H 0..180, S and V 0..255) derived from an albedo."""

    hue: float
    sat: float
    value: float
    hue_tol: float
    sat_tol: float
    value_scale: tuple[float, float]

    @classmethod
    def from_rgb(cls, rgb, hue_tol: float, sat_tol: float, value_scale) -> ColourModel:
        px = np.clip(np.round(np.asarray(rgb, float) * 255), 0, 255).astype(np.uint8).reshape(1, 1, 3)
        h, s, v = cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[0, 0].astype(float)
        return cls(h, s, v, hue_tol, sat_tol, (float(value_scale[0]), float(value_scale[1])))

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


@dataclass(frozen=True)
class ClassModel:
    """One object class: its nominal size (long, short, height in m), PDDL kind and colour model."""

    name: str
    kind: str
    size: tuple[float, float, float]
    colour: ColourModel
    symmetry_deg: float = 180.0
    open_top: bool = False


@dataclass(frozen=True)
class Catalogue:
    """All classes by name plus the drawer handles' colour."""

    classes: dict[str, ClassModel]
    handle: ColourModel
    source: str = ""

    def __getitem__(self, cls: str) -> ClassModel:
        try:
            return self.classes[cls]
        except KeyError:
            raise ConfigError(
                f"{self.source or 'catalogue'}: unknown object class {cls!r} (known: {', '.join(self.classes)})"
            ) from None


def _colour(raw: dict, rgb) -> ColourModel:
    return ColourModel.from_rgb(rgb, raw["hue_tol"], raw["sat_tol"], raw["value_scale"])


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Read and validate a catalogue file (default: the one shipped next to this module)."""
    path = Path(path) if path is not None else DEFAULT_CATALOGUE_PATH
    src = str(path)
    cfg = validate(read_yaml_file(path, src, "catalogue"), _SCHEMA, src)
    classes = {}
    for name, c in cfg["classes"].items():
        size = tuple(float(v) for v in c["size"])
        if size[0] < size[1]:
            raise ConfigError(f"{src}: classes.{name}.size: expected [long, short, height], got {list(size)}")
        classes[name] = ClassModel(
            name, c["kind"], size, _colour(c["colour"], c["rgb"]), c["symmetry_deg"], c["open_top"]
        )
    return Catalogue(classes, _colour(cfg["handle"]["colour"], cfg["handle"]["rgb"]), src)

"""The object catalogue: every class of object a scene may hold, in one place.

One entry says what a class is (``kind``: an item a hand carries, a surface things are put on, a container
things are put in), how it is built (``shape``: box, cylinder, or an open box with walls; ``size``, ``mass``,
``friction``), how it looks (``rgb``, and the detector's colour window, derived from the albedo unless
``colour`` is given), what a person calls it (``words``) and where "find my X" puts it (``home``).

The built-in office classes are read from ``vlinbt/perception/catalogue.yaml``; a scenario's top-level
``catalogue:`` (a file next to it, or a mapping) is merged over them (``Catalogue.extended``), and the result
travels with the loaded scenario (``Scenario.catalogue``). The simulator builds bodies from it, perception
detects and measures by it, the rule-based interpreter reads its words and the problem writer its kinds.

A new entry is refused, naming the file and key path, when it is malformed, when the detector could not
tell its colour from another class's or the furniture's (``ColourModel.confused_with``: the detector's own
window test), or when it is an item the Panda's gripper cannot hold.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from vlinbt.colour_model import ColourModel
from vlinbt.config_files import PACKAGE_DIR, read_yaml_file, resolve_confined
from vlinbt.errors import ConfigError
from vlinbt.schema import Field, validate

__all__ = [
    "KINDS",
    "SHAPES",
    "PDDL_TYPES",
    "GRIPPER_OPENING_M",
    "GRASP_CLEARANCE_M",
    "MIN_GRASP_HEIGHT_M",
    "OPEN_BOX_WALL_M",
    "ColourModel",
    "ObjectClass",
    "Catalogue",
    "BUILTIN_CATALOGUE_PATH",
    "builtin_catalogue",
    "load_catalogue",
    "scenario_catalogue",
    "object_looks",
    "fits_gripper",
]

BUILTIN_CATALOGUE_PATH = PACKAGE_DIR / "perception" / "catalogue.yaml"
KINDS = ("item", "surface", "container")
SHAPES = ("box", "cylinder", "open_box")
# The PDDL type of each kind (vlinbt/domains/office.pddl): a container class is an always-open box.
PDDL_TYPES = {"item": "item", "surface": "surface", "container": "box"}
# The Panda's fingers open to 8 cm (vlinbt.sim.panda.FINGER_OPEN per finger); a top-down grasp opens
# GRASP_CLEARANCE_M wider than the item and needs half of it to spare (vlinbt.perception.grasp).
GRIPPER_OPENING_M = 0.08
GRASP_CLEARANCE_M = 0.01
MIN_GRASP_HEIGHT_M = 0.013  # the finger pads stay this far above what an item stands on
MAX_PAYLOAD_KG = 3.0  # the Panda's rated payload
ROUND_SYMMETRY_DEG = 1.0  # a cylinder's yaw cannot be seen: every estimate folds to within 0.5 degrees
OPEN_BOX_WALL_M = 0.006
_NAME = re.compile(r"[a-z][a-z0-9_]{0,63}")
_FURNITURE = ("desk", "drawer", "cabinet", "arm")  # scene classes that are no catalogue class


def fits_gripper(width: float) -> bool:
    """An item this wide across the fingers can be grasped top-down with the clearance the grasp wants."""
    return width + GRASP_CLEARANCE_M / 2 <= GRIPPER_OPENING_M


@dataclass(frozen=True)
class ObjectClass:
    """One class of object: what it is, how it is built and looks, and what it is called.

    size is the full outer size in m: (long side, short side, height); a cylinder's long = short = its
    diameter. rgb is the albedo (0..1); colour the detector's window. words are the phrases the rule-based
    interpreter grounds to this class; home names the place "find my X" puts it (or None). source is the
    file (or scenario) the entry came from, key its key path there."""

    name: str
    kind: str
    shape: str
    size: tuple[float, float, float]
    mass: float
    rgb: tuple[float, float, float]
    colour: ColourModel
    words: tuple[str, ...] = ()
    home: str | None = None
    friction: float = 1.0
    symmetry_deg: float = 180.0
    source: str = ""
    key: str = ""  # the entry's key path in its source ("catalogue.mug", "classes.mouse")

    @property
    def open_top(self) -> bool:
        return self.shape == "open_box"

    @property
    def pddl_type(self) -> str:
        """The object's PDDL type and scene kind: item, surface or box."""
        return PDDL_TYPES[self.kind]

    def looking(self, rgb) -> ObjectClass:
        """This class as one object of it looks with its own albedo (the window derived from it)."""
        rgb = tuple(float(v) for v in rgb)
        return replace(self, rgb=rgb, colour=ColourModel.derived(rgb))


_COLOUR = Field(
    "dict",
    schema={
        "hue_tol": Field("float", default=8.0, lo=0.0, hi=90.0, help="OpenCV hue units (0..180)"),
        "sat_tol": Field("float", default=40.0, lo=0.0, hi=255.0, help="saturation units (0..255)"),
        "value_scale": Field(
            "vec", n=2, default=[0.4, 1.15], lo=0.0, hi=4.0, help="brightness window as albedo multiples"
        ),
    },
)
_ENTRY = Field(
    "dict",
    schema={
        "kind": Field("str", required=True, choices=KINDS),
        "shape": Field("str", default="box", choices=SHAPES),
        "size": Field(
            "vec", n=3, required=True, lo=0.0, lo_open=True, hi=2.0, help="[long, short, height] m"
        ),
        "mass": Field("float", required=True, lo=0.0, lo_open=True, hi=100.0, help="kg"),
        "rgb": Field("vec", n=3, required=True, lo=0.0, hi=1.0, help="albedo, 0..1"),
        "colour": Field("any", help="the detector's window: hue_tol, sat_tol, value_scale"),
        "words": Field("list", default=[], item=Field("str")),
        "home": Field("any", help="a place name, or null"),
        "friction": Field("float", default=1.0, lo=0.0, lo_open=True, hi=5.0),
        "symmetry_deg": Field("float", lo=0.0, lo_open=True, hi=360.0),
    },
)
_FILE = Field(
    "dict",
    schema={
        "classes": Field("map", required=True, item=Field("any")),
        "handle": Field(
            "dict", required=True, schema={"rgb": Field("vec", n=3, required=True), "colour": _COLOUR}
        ),
        "background": Field("map", item=Field("vec", n=3, lo=0.0, hi=1.0), help="furniture albedos"),
    },
)


def _entry(name: str, raw, src: str, where: str) -> ObjectClass:
    """One validated entry; ConfigError naming ``src: where...`` for anything wrong."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ConfigError(
            f"{src}: {where}: {name!r} is not a class name (a lower-case letter, then letters, digits or '_')"
        )
    if name in _FURNITURE:
        raise ConfigError(f"{src}: {where}: {name!r} is the furniture's, not a class name to take")
    c = validate(raw, _ENTRY, src, where)
    size = tuple(float(v) for v in c["size"])
    if c["shape"] == "cylinder" and abs(size[0] - size[1]) > 1e-9:
        raise ConfigError(
            f"{src}: {where}.size: a cylinder's x and y are both its diameter, got {list(size)}"
        )
    if size[0] < size[1]:
        raise ConfigError(f"{src}: {where}.size: expected [long, short, height], got {list(size)}")
    if (c["kind"] == "container") != (c["shape"] == "open_box"):
        raise ConfigError(
            f"{src}: {where}.shape: a container is an open_box (things go in through its top), and an open_box "
            f"is a container; got kind {c['kind']} with shape {c['shape']}"
        )
    if c["kind"] == "item":
        if not fits_gripper(size[1]):
            raise ConfigError(
                f"{src}: {where}.size: an item {size[1]:g} m across cannot be held: the Panda's gripper opens "
                f"{GRIPPER_OPENING_M:g} m and a grasp needs {GRASP_CLEARANCE_M / 2:g} m to spare (at most "
                f"{GRIPPER_OPENING_M - GRASP_CLEARANCE_M / 2:g} m across its short side)"
            )
        if size[2] <= MIN_GRASP_HEIGHT_M:
            raise ConfigError(
                f"{src}: {where}.size: an item {size[2]:g} m tall cannot be held: the finger pads stay "
                f"{MIN_GRASP_HEIGHT_M:g} m above what it stands on"
            )
        if c["mass"] > MAX_PAYLOAD_KG:
            raise ConfigError(
                f"{src}: {where}.mass: {c['mass']:g} kg is over the Panda's {MAX_PAYLOAD_KG:g} kg payload"
            )
    if c["colour"] is None:
        colour = ColourModel.derived(c["rgb"])
    else:
        t = validate(c["colour"], _COLOUR, src, f"{where}.colour")
        colour = ColourModel.from_rgb(c["rgb"], t["hue_tol"], t["sat_tol"], t["value_scale"])
    home = c["home"]
    if home is not None and not isinstance(home, str):
        raise ConfigError(f"{src}: {where}.home: expected a place name or null, got {home!r}")
    words = tuple(" ".join(w.lower().split()) for w in c["words"])
    for i, w in enumerate(words):
        if not all(part.replace("_", "").isalnum() for part in w.split()):
            raise ConfigError(f"{src}: {where}.words[{i}]: {w!r}: use letters, digits and spaces only")
    symmetry = c["symmetry_deg"] or (ROUND_SYMMETRY_DEG if c["shape"] == "cylinder" else 180.0)
    return ObjectClass(
        name,
        c["kind"],
        c["shape"],
        size,
        float(c["mass"]),
        tuple(float(v) for v in c["rgb"]),
        colour,
        words,
        home,
        float(c["friction"]),
        float(symmetry),
        src,
        where,
    )


@dataclass(frozen=True)
class Catalogue:
    """Classes by name, the drawer handles' colour and the furniture's (``background``, which no class may
    look like). ``instances``: objects of a scene that look unlike their class (their own ``rgb``), by
    object name; perception detects them by their own colour."""

    classes: dict[str, ObjectClass]
    handle: ColourModel
    background: dict[str, ColourModel] = field(default_factory=dict)
    source: str = ""
    instances: dict[str, ObjectClass] = field(default_factory=dict)

    def __getitem__(self, cls: str) -> ObjectClass:
        try:
            return self.classes[cls]
        except KeyError:
            raise ConfigError(
                f"{self.source or 'catalogue'}: unknown object class {cls!r} (known: {', '.join(self.classes)})"
            ) from None

    def __contains__(self, cls: object) -> bool:
        return cls in self.classes

    def __iter__(self) -> Iterator[str]:
        return iter(self.classes)

    def __len__(self) -> int:
        return len(self.classes)

    def kind(self, cls: str) -> str:
        """The scene kind (PDDL type) of a class: item, surface or box."""
        return self[cls].pddl_type

    def colour(self, label: str) -> ColourModel:
        """The colour window of a detector label: an object with a look of its own, else a class."""
        own = self.instances.get(label)
        return own.colour if own is not None else self[label].colour

    def words(self) -> dict[str, tuple[str, ...]]:
        """Class -> the phrases that name it (each phrase names one class)."""
        return {name: c.words for name, c in self.classes.items()}

    def homes(self) -> dict[str, str]:
        """Class -> the place "find my X" puts an object of it, for the classes that have one."""
        return {name: c.home for name, c in self.classes.items() if c.home is not None}

    def confusable(self, colour: ColourModel, skip: tuple[str, ...] = (), classes: bool = True) -> str | None:
        """What the detector would mistake ``colour`` for: "class X" (unless ``classes`` is False), "the
        drawer handles", "the desk"; None when nothing."""
        for name, c in self.classes.items() if classes else ():
            if name not in skip and c.colour.confused_with(colour):
                return f"class {name} (rgb {list(c.rgb)}: {c.colour.describe()})"
        if self.handle.confused_with(colour):
            return f"the drawer handles ({self.handle.describe()})"
        for name, bg in self.background.items():
            if bg.confused_with(colour):
                return f"the {name} ({bg.describe()})"
        return None

    def extended(self, entries, source: str, key: str = "catalogue") -> Catalogue:
        """This catalogue with ``entries`` (class name -> entry) merged over it: an entry of a known name
        replaces that class; a phrase an entry lists stops naming any class it named before."""
        if not isinstance(entries, Mapping) or not entries:
            raise ConfigError(f"{source}: {key or '<top>'}: expected a mapping of class names to entries")

        def where(name: str) -> str:
            return f"{key}.{name}" if key else str(name)

        new = {name: _entry(name, raw, source, where(name)) for name, raw in entries.items()}
        claimed: dict[str, str] = {}
        for name, c in new.items():
            for i, w in enumerate(c.words):
                if w in claimed and claimed[w] != name:
                    raise ConfigError(
                        f"{source}: {where(name)}.words[{i}]: {w!r} already names {claimed[w]} in this catalogue"
                    )
                claimed[w] = name
        classes = {
            name: replace(c, words=tuple(w for w in c.words if w not in claimed))
            for name, c in self.classes.items()
            if name not in new
        }
        classes.update(new)
        merged = replace(self, classes=classes)
        for name, c in new.items():
            clash = merged.confusable(c.colour, skip=(name,))
            if clash is not None:
                raise ConfigError(
                    f"{source}: {where(name)}.rgb: {list(c.rgb)} ({c.colour.describe()}) is too close to {clash}: "
                    "the colour detector could not tell them apart; choose another albedo (or a narrower colour:)"
                )
        return merged

    def for_objects(self, looks: dict[str, ObjectClass]) -> Catalogue:
        """This catalogue with the objects that look unlike their class (name -> their look)."""
        return replace(self, instances=dict(looks))


def object_looks(
    catalogue: Catalogue,
    objects: Mapping[str, tuple[str, tuple | None]],
    source: str,
    key: str = "scene.objects",
) -> dict[str, ObjectClass]:
    """Each object's class as it looks (name -> (class, own rgb or None)): an object with its own ``rgb``
    gets a colour window derived from it. ConfigError when perception could not keep the objects apart
    by colour: an own colour the detector would take for another object's, the handles' or the furniture's,
    or two objects of one class that both look like their class."""
    looks = {
        n: catalogue[cls] if rgb is None else catalogue[cls].looking(rgb) for n, (cls, rgb) in objects.items()
    }
    plain: dict[str, str] = {}
    for name, (cls, rgb) in objects.items():
        if rgb is None:
            if cls in plain:
                raise ConfigError(
                    f"{source}: {key}.{name}: looks like {plain[cls]} (both class {cls}, rgb {list(looks[name].rgb)}): "
                    "perception tells objects apart by colour and could not keep their names apart; give one of "
                    "them its own rgb"
                )
            plain[cls] = name
            continue
        mine = looks[name].colour
        for other, look in looks.items():
            if other != name and look.colour.confused_with(mine):
                raise ConfigError(
                    f"{source}: {key}.{name}.rgb: {list(looks[name].rgb)} ({mine.describe()}) is too close to "
                    f"{other}'s colour (rgb {list(look.rgb)}): the colour detector could not tell them apart"
                )
        clash = catalogue.confusable(mine, classes=False)
        if clash is not None:
            raise ConfigError(
                f"{source}: {key}.{name}.rgb: {list(looks[name].rgb)} ({mine.describe()}) is too close to "
                f"{clash}: the colour detector could not tell them apart"
            )
    return looks


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Read and validate a whole catalogue file (default: the built-in office classes)."""
    path = Path(path) if path is not None else BUILTIN_CATALOGUE_PATH
    src = str(path)
    cfg = validate(read_yaml_file(path, src, "catalogue"), _FILE, src)
    handle = ColourModel.from_rgb(cfg["handle"]["rgb"], **_tolerances(cfg["handle"]["colour"]))
    background = {n: ColourModel.derived(rgb) for n, rgb in (cfg["background"] or {}).items()}
    classes = {name: _entry(name, raw, src, f"classes.{name}") for name, raw in cfg["classes"].items()}
    return Catalogue(classes, handle, background, src)


def _tolerances(raw: dict) -> dict:
    return {"hue_tol": raw["hue_tol"], "sat_tol": raw["sat_tol"], "value_scale": raw["value_scale"]}


@functools.lru_cache(maxsize=1)
def builtin_catalogue() -> Catalogue:
    """The built-in office classes (read once; a Catalogue is never changed, only extended into a new one)."""
    return load_catalogue(BUILTIN_CATALOGUE_PATH)


def scenario_catalogue(raw, scenario_file: Path, roots, source: str) -> Catalogue:
    """The catalogue a scenario runs with: the built-in classes, with its ``catalogue:`` merged over them
    (a path relative to the scenario file, confined like its other files, or an inline mapping)."""
    base = builtin_catalogue()
    if raw is None:
        return base
    if isinstance(raw, str):
        path = resolve_confined(raw, Path(scenario_file).parent, roots, source, "catalogue")
        data = read_yaml_file(path, f"{path}", "catalogue")
        if isinstance(data, Mapping) and "classes" in data:
            unknown = [k for k in data if k != "classes"]
            if unknown:
                raise ConfigError(f"{path}: {unknown[0]}: unknown key (a catalogue file holds classes:)")
            return base.extended(data["classes"], str(path), "classes")
        return base.extended(data, str(path), "")
    return base.extended(raw, source, "catalogue")

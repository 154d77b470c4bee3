"""Scenario files (``trees/*.yaml``): the scene, the instruction, the domain, the success condition, the
action bindings and limits. ``load_scenario`` validates strictly and resolves the seed's choices.

A scenario name resolves to ``trees/<name>.yaml`` in the project; a path is used as given. Paths inside
a file (the domain, the bindings and their ``extends:`` chain) resolve relative to that file and must stay
inside the project or the scenario's folder (``vlinbt.config_files``). Names of arms, objects and cameras
are PDDL identifiers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlinbt.config_files import PROJECT_ROOT, parse_yaml, read_text_confined, read_text_file, resolve_confined
from vlinbt.errors import ConfigError
from vlinbt.schema import Field, validate
from vlinbt.sim.camera import CameraSpec
from vlinbt.sim.objects import CATALOGUE
from vlinbt.sim.panda import REACH_M, TOP_DOWN_REACH_M
from vlinbt.sim.world import (
    DRAWER_NAMES,
    ArmConfig,
    CameraFaults,
    Disturbance,
    ObjectPlacement,
    WorldConfig,
)
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = [
    "Scenario",
    "load_scenario",
    "scenario_path",
    "allowed_roots",
    "PROJECT_ROOT",
    "TREES_DIR",
    "SCENARIO_SCHEMA",
    "PDDL_NAME",
    "MAX_TOP_DOWN_REACH_M",
    "restrict_reach",
    "object_kind",
]

TREES_DIR = PROJECT_ROOT / "trees"
# The Panda's reach (vlinbt.sim.panda): the one reach model of loading (every desk object within a top-down
# reach of some arm), planning (restrict_reach) and execution (Reach fails with out-of-reach beyond REACH_M).
MAX_REACH_M = REACH_M
MAX_TOP_DOWN_REACH_M = TOP_DOWN_REACH_M
# A PDDL name: a letter, then letters, digits, '-' or '_' (names also become entity paths and file names).
PDDL_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_\-]{0,63}")

# Ranges: positions within 5 m of the world origin, times up to a day, cameras up to 2048 px.
_POS = {"lo": -5.0, "hi": 5.0}
_F, _V2, _V3 = Field("float"), Field("vec", n=2, **_POS), Field("vec", n=3, **_POS)
_ANGLE = Field("float", default=0.0, lo=-100.0, hi=100.0)
_JITTER = Field("float", default=0.0, lo=0.0, hi=0.5)
_SECONDS = Field("float", lo=0.0, hi=86_400.0)
_CAMERA = Field(
    "dict",
    schema={
        "eye": _V3,
        "target": _V3,
        "up": Field("vec", n=3, default=[1.0, 0.0, 0.0], lo=-1.0, hi=1.0),
        "mount": Field("str"),
        "width": Field("int", default=320, lo=16, hi=2048),
        "height": Field("int", default=240, lo=16, hi=2048),
        "fov_deg": Field("float", default=60.0, lo=1.0, hi=170.0),
        "rate_hz": Field("float", default=10.0, lo=0.0, lo_open=True, hi=240.0),
    },
)
_OBJECT = Field(
    "dict",
    schema={
        "class": Field("str", required=True, help="a catalogue class: " + ", ".join(CATALOGUE)),
        "xy": Field(
            "vec", n=2, **_POS, help="desk position, or position in the drawer frame when in_drawer is set"
        ),
        "in_drawer": Field(
            "list", item=Field("str", choices=DRAWER_NAMES), help="drawers the seed picks from"
        ),
        "yaw": _ANGLE,
        "jitter_xy": _JITTER,
        "jitter_yaw": Field("float", default=0.0, lo=0.0, hi=3.2),
    },
)
_DISTURBANCE = Field(
    "dict",
    schema={
        "body": Field("str", required=True),
        "at_s": _SECONDS,
        "trigger_body": Field("str"),
        "when_near": Field("float", lo=0.0, lo_open=True, hi=5.0),
        "when_held": Field("bool", default=False),
        "delay_s": Field("float", default=0.0, lo=0.0, hi=86_400.0),
        "move_to": _V3,
        "move_by": _V3,
        "velocity": Field("vec", n=3, lo=-5.0, hi=5.0),
        "jitter_xy": _JITTER,
    },
)
SCENARIO_SCHEMA = Field(
    "dict",
    schema={
        "name": Field("str", required=True),
        "description": Field("str"),
        "instruction": Field("str", required=True),
        "domain": Field("str", required=True, help="path of the PDDL domain, relative to this file"),
        "success": Field(
            "dict",
            required=False,
            schema={
                "placed_on": Field("list", item=Field("str")),
                "inside": Field("list", item=Field("str")),
            },
            help="placed_on: [item, surface] or inside: [item, container]",
        ),
        "rates": Field(
            "dict",
            default={},
            schema={
                "physics_hz": Field("int", default=240, lo=30, hi=10_000),
                "control_hz": Field("int", default=30, lo=1, hi=1_000),
                "camera_hz": Field("float", default=10.0, lo=0.0, lo_open=True, hi=240.0),
            },
        ),
        "limits": Field(
            "dict",
            default={},
            schema={
                "max_sim_time_s": Field("float", default=120.0, lo=0.0, lo_open=True, hi=86_400.0),
                "max_replans": Field("int", default=5, lo=0, hi=100),
                "max_rounds": Field("int", default=3, lo=1, hi=20),
                "reach_timeout_s": Field("float", default=8.0, lo=0.0, lo_open=True, hi=3_600.0),
                "target_lost_s": Field("float", default=2.0, lo=0.0, lo_open=True, hi=3_600.0),
            },
        ),
        "scene": Field(
            "dict",
            required=True,
            schema={
                "arms": Field(
                    "map",
                    required=True,
                    item=Field(
                        "dict",
                        schema={
                            "base": Field("vec", n=3, required=True, **_POS),
                            "yaw": _ANGLE,
                            "reach": Field(
                                "list",
                                item=Field("str"),
                                required=True,
                                help="names of the places this arm can reach",
                            ),
                        },
                    ),
                ),
                "cabinet": Field(
                    "dict", default={}, schema={"xy": Field("vec", n=2, default=[0.62, 0.0], **_POS)}
                ),
                "objects": Field("map", required=True, item=_OBJECT),
                "cameras": Field("map", required=True, item=_CAMERA),
            },
        ),
        "disturbances": Field("list", default=[], item=_DISTURBANCE),
        "faults": Field(
            "dict",
            default={},
            schema={
                "stuck_drawers": Field("list", item=Field("str", choices=DRAWER_NAMES), default=[]),
                "camera_dropouts": Field(
                    "list", item=Field("vec", n=2, lo=0.0, hi=86_400.0), default=[], help="[start_s, end_s]"
                ),
                "depth_noise_m": Field("float", default=0.0, lo=0.0, hi=0.5),
            },
        ),
        "bindings": Field("any", default={}, help="action -> subtree template (see the tree builder)"),
        "plugins": Field("list", default=[], item=Field("str"), help="modules of custom leaves to import"),
    },
)

_SURFACES = ("desk", "mouse_pad")


@dataclass
class Scenario:
    """A validated scenario with the seed's choices made."""

    name: str
    path: Path
    seed: int
    instruction: str
    domain_path: Path
    # ("placed_on" | "inside", item, place): the expected goal of the scenario's instruction, or None
    success: tuple[str, str, str] | None
    world: WorldConfig
    reach: dict[str, list[str]]
    rates: dict[str, Any]
    limits: dict[str, Any]
    bindings: dict[str, Any] | str  # a mapping, or the resolved path of a bindings file
    plugins: list[str] = field(default_factory=list)  # modules of custom leaves (imported before compiling)
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    def initial_scene(self) -> SceneDescription:
        """What the cameras would tell the interpreter at the start: items on the desk are seen, items in
        closed drawers are not; all drawers start closed."""
        objects = [SceneObject("desk", "desk", "surface", position=(0.4, 0.0, 0.0))]
        for d in DRAWER_NAMES:
            objects.append(SceneObject(d, "drawer", "drawer", is_open=False))
        for o in self.world.objects:
            kind = object_kind(o.cls)
            hidden = o.drawer is not None
            objects.append(
                SceneObject(
                    o.name,
                    o.cls,
                    kind,
                    visible=not hidden,
                    position=None if hidden else (o.xy[0], o.xy[1], CATALOGUE[o.cls].size[2] / 2),
                    on="desk" if kind == "item" and not hidden else None,
                )
            )
        return SceneDescription(
            arms=[a.name for a in self.world.arms],
            objects=objects,
            reach={k: [n for n in v if any(o.name == n for o in objects)] for k, v in self.reach.items()},
            holding={a.name: None for a in self.world.arms},
        )

    @property
    def hidden_in(self) -> str | None:
        """The drawer the seed hid the sought item in (for tests and the evaluator only)."""
        if self.success is None:
            return None
        item = self.success[1]
        return next((o.drawer for o in self.world.objects if o.name == item), None)


def scenario_path(name_or_path: str | Path) -> Path:
    s = str(name_or_path)
    if s.endswith((".yaml", ".yml")) or "/" in s:
        path = Path(s)
    else:
        path = TREES_DIR / f"{s}.yaml"
        if not path.exists():
            known = sorted(p.stem for p in TREES_DIR.glob("*.yaml"))
            raise ConfigError(
                f"unknown scenario {s!r} (known: {', '.join(known)}; or give a path to a .yaml)"
            )
    if not path.exists():
        raise ConfigError(f"{path}: scenario file not found")
    if not path.is_file():
        raise ConfigError(f"{path}: not a file (expected a scenario .yaml)")
    return path


# The desk slab (vlinbt.sim.objects.create_desk): x, y extents of its top face.
DESK_X, DESK_Y = (-0.4, 1.2), (-0.9, 0.9)
ARM_BASE_CLEAR_M = 0.12  # a Panda's base column: nothing may stand on it
_CABINET_X, _CABINET_HALF_Y = (-0.06, 0.25), 0.30  # footprint around the cabinet's xy


def _footprint(xy, yaw: float, size) -> np.ndarray:
    """The four corners of an object's footprint on the desk."""
    c, s_ = np.cos(yaw), np.sin(yaw)
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return local @ np.array([[c, s_], [-s_, c]]) + np.asarray(xy, dtype=float)


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Convex polygons overlap (separating-axis test; touching edges do not count)."""
    for poly in (a, b):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + 1e-9 or pb.max() <= pa.min() + 1e-9:
                return False
    return True


def object_kind(cls: str) -> str:
    """The scene kind of a catalogue class: "surface" (the pad), "box", or "item" (what a hand carries)."""
    return {"mouse_pad": "surface", "box": "box"}.get(cls, "item")


def _plain(xy) -> list[float]:
    return [round(float(v), 3) for v in xy]


def _check_layout(src: str, objects: list, arms: list, cabinet_xy: tuple, seed: int) -> None:
    """Desk objects lie on the desk, off the arm bases and the cabinet, and apart from each other (an item
    may lie on a surface such as the pad); checked on this seed's jittered layout."""
    on_desk = [o for o in objects if o.drawer is None]
    cab = np.array(
        [
            [cabinet_xy[0] + _CABINET_X[0], cabinet_xy[1] - _CABINET_HALF_Y],
            [cabinet_xy[0] + _CABINET_X[1], cabinet_xy[1] - _CABINET_HALF_Y],
            [cabinet_xy[0] + _CABINET_X[1], cabinet_xy[1] + _CABINET_HALF_Y],
            [cabinet_xy[0] + _CABINET_X[0], cabinet_xy[1] + _CABINET_HALF_Y],
        ]
    )
    seeded = f" (seed {seed}, with jitter)" if seed else ""
    feet = {o.name: _footprint(o.xy, o.yaw, CATALOGUE[o.cls].size) for o in on_desk}
    for o in on_desk:
        where = f"{src}: scene.objects.{o.name}.xy"
        f = feet[o.name]
        if (
            f[:, 0].min() < DESK_X[0]
            or f[:, 0].max() > DESK_X[1]
            or f[:, 1].min() < DESK_Y[0]
            or f[:, 1].max() > DESK_Y[1]
        ):
            raise ConfigError(
                f"{where}: {_plain(o.xy)} is not on the desk{seeded} (its top spans x {DESK_X}, y {DESK_Y})"
            )
        if _overlap(f, cab):
            raise ConfigError(f"{where}: {_plain(o.xy)} is inside the cabinet{seeded}")
        for a in arms:
            gap = float(np.hypot(o.xy[0] - a.base[0], o.xy[1] - a.base[1]))
            if gap < ARM_BASE_CLEAR_M + min(CATALOGUE[o.cls].size[:2]) / 2:
                raise ConfigError(
                    f"{where}: {_plain(o.xy)} stands on arm {a.name}'s base{seeded} ({gap:.3f} m away)"
                )
    for i, a in enumerate(on_desk):
        for b in on_desk[i + 1 :]:
            kinds = {object_kind(a.cls), object_kind(b.cls)}
            if kinds == {"item", "surface"}:  # an item may start on the pad
                continue
            if _overlap(feet[a.name], feet[b.name]):
                raise ConfigError(
                    f"{src}: scene.objects.{b.name}.xy: {_plain(b.xy)} overlaps {a.name} at {_plain(a.xy)}{seeded}"
                )


def _check_disturbances(src: str, disturbances: list, objects: list, arms: list, cabinet_xy: tuple) -> None:
    """Where a scripted move puts an object: on the desk, out of the cabinet, within some arm's reach."""
    start = {o.name: o.xy for o in objects}
    for i, dist in enumerate(disturbances):
        if dist.move_to is not None:
            xy = dist.move_to[:2]
        elif dist.move_by is not None and dist.body in start:
            xy = (start[dist.body][0] + dist.move_by[0], start[dist.body][1] + dist.move_by[1])
        else:
            continue
        key = "move_to" if dist.move_to is not None else "move_by"
        where = f"{src}: disturbances[{i}].{key}"
        if not (DESK_X[0] <= xy[0] <= DESK_X[1] and DESK_Y[0] <= xy[1] <= DESK_Y[1]):
            raise ConfigError(f"{where}: moves {dist.body} to {_plain(xy)}, off the desk")
        cx, cy = cabinet_xy
        if cx + _CABINET_X[0] <= xy[0] <= cx + _CABINET_X[1] and abs(xy[1] - cy) <= _CABINET_HALF_Y:
            raise ConfigError(f"{where}: moves {dist.body} to {_plain(xy)}, inside the cabinet")
        reach = min(float(np.hypot(xy[0] - a.base[0], xy[1] - a.base[1])) for a in arms)
        if reach > MAX_REACH_M:
            raise ConfigError(
                f"{where}: moves {dist.body} to {_plain(xy)}, {reach:.2f} m from the nearest arm base "
                f"(out of every arm's reach, at most {MAX_REACH_M} m)"
            )


def restrict_reach(scene: SceneDescription, scenario: Scenario) -> SceneDescription:
    """The scenario says which places an arm may reach; where a place's extent depends on what is where
    (the desk, the box, the pad), an arm reaches it only if every perceived object on or at it lies within
    ``MAX_TOP_DOWN_REACH_M`` of the arm's base. The desk has no position of its own: it counts by the items
    on it. ``vlinbt.run`` (from perception) and ``vlinbt.plan --scenario`` (from the layout) both apply it,
    so they write the same problem for the same scene."""
    bases = {a.name: np.asarray(a.base) for a in scenario.world.arms}

    def reachable(arm: str, place: str) -> bool:
        positions = [
            o.position
            for o in scene.objects
            if o.position is not None
            and o.kind != "drawer"
            and o.name != "desk"
            and (o.name == place or (place == "desk" and o.kind == "item" and o.on == "desk"))
        ]
        return all(
            np.hypot(p[0] - bases[arm][0], p[1] - bases[arm][1]) <= MAX_TOP_DOWN_REACH_M for p in positions
        )

    scene.reach = {arm: [n for n in places if reachable(arm, n)] for arm, places in scene.reach.items()}
    return scene


def allowed_roots(scenario_file: Path) -> list[Path]:
    """The folders a scenario's files may come from: the project and the scenario's own folder."""
    return [PROJECT_ROOT, Path(scenario_file).resolve().parent]


def load_scenario(name_or_path: str | Path, seed: int = 0) -> Scenario:
    """Read, validate and instantiate a scenario for ``seed``. Raises ConfigError naming file and key."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    path = scenario_path(name_or_path)
    src = str(path)
    text = read_text_file(path, src, "scenario")
    raw = parse_yaml(text, src)
    cfg = validate(raw, SCENARIO_SCHEMA, src)
    rng = np.random.default_rng(seed)
    scene = cfg["scene"]
    roots = allowed_roots(path)
    for section in ("arms", "objects", "cameras"):
        for name in scene[section]:
            if not PDDL_NAME.fullmatch(name):
                raise ConfigError(
                    f"{src}: scene.{section}.{name!r}: not a valid name (a letter, then letters, digits, "
                    "'-' or '_'; at most 64 characters)"
                )
    rates = cfg["rates"]
    if rates["control_hz"] > rates["physics_hz"]:
        raise ConfigError(
            f"{src}: rates.control_hz: {rates['control_hz']} is above rates.physics_hz "
            f"({rates['physics_hz']}); a control tick needs at least one physics step"
        )

    domain, _ = read_text_confined(cfg["domain"], path.parent, roots, src, "domain")

    arms = [ArmConfig(n, tuple(a["base"]), a["yaw"]) for n, a in scene["arms"].items()]
    objects: list[ObjectPlacement] = []
    for name, o in scene["objects"].items():
        where = f"scene.objects.{name}"
        if o["class"] not in CATALOGUE:
            raise ConfigError(
                f"{src}: {where}.class: unknown object class {o['class']!r} (known: {', '.join(CATALOGUE)})"
            )
        if o["xy"] is None:
            raise ConfigError(f"{src}: {where}.xy: missing required key (desk or drawer-frame position)")
        xy = np.array(o["xy"]) + rng.uniform(-1, 1, 2) * o["jitter_xy"]
        yaw = o["yaw"] + rng.uniform(-1, 1) * o["jitter_yaw"]
        drawer = None
        if o["in_drawer"]:
            drawer = str(rng.choice(o["in_drawer"]))
        else:
            reach = min(np.hypot(xy[0] - a.base[0], xy[1] - a.base[1]) for a in arms)
            if reach > MAX_TOP_DOWN_REACH_M:
                raise ConfigError(
                    f"{src}: {where}.xy: {[round(float(v), 3) for v in xy]} is {reach:.2f} m from the nearest "
                    f"arm base; unreachable (a top-down grasp or placement reaches {MAX_TOP_DOWN_REACH_M} m)"
                )
            cx, cy = scene["cabinet"]["xy"]
            if cx - 0.06 <= xy[0] <= cx + 0.25 and abs(xy[1] - cy) <= 0.3:
                raise ConfigError(
                    f"{src}: {where}.xy: {[round(float(v), 3) for v in xy]} is inside the cabinet"
                )
        objects.append(ObjectPlacement(name, o["class"], (float(xy[0]), float(xy[1])), float(yaw), drawer))

    known = set(scene["objects"]) | set(DRAWER_NAMES) | set(_SURFACES) | set(scene["arms"])
    for arm, a in scene["arms"].items():
        for i, place in enumerate(a["reach"]):
            if place not in known:
                raise ConfigError(
                    f"{src}: scene.arms.{arm}.reach[{i}]: unknown place {place!r} (known: {', '.join(sorted(known))})"
                )

    cams = []
    for name, c in scene["cameras"].items():
        if c["mount"] is None and (c["eye"] is None or c["target"] is None):
            raise ConfigError(f"{src}: scene.cameras.{name}: needs eye and target (fixed) or mount (wrist)")
        if c["mount"] is not None and c["mount"] not in scene["arms"]:
            raise ConfigError(f"{src}: scene.cameras.{name}.mount: unknown arm {c['mount']!r}")
        cams.append(
            CameraSpec(
                name,
                c["width"],
                c["height"],
                c["fov_deg"],
                rate_hz=c["rate_hz"],
                eye=tuple(c["eye"]) if c["eye"] else None,
                target=tuple(c["target"]) if c["target"] else None,
                up=tuple(c["up"]),
                mount=c["mount"],
            )
        )

    disturbances = []
    for i, d in enumerate(cfg["disturbances"]):
        where = f"disturbances[{i}]"
        for key in ("body", "trigger_body"):
            if d[key] is not None and d[key] not in scene["objects"]:
                raise ConfigError(
                    f"{src}: {where}.{key}: unknown object {d[key]!r} (known: {', '.join(scene['objects'])})"
                )
        if d["at_s"] is None and d["when_near"] is None and not d["when_held"]:
            raise ConfigError(f"{src}: {where}: needs a trigger (at_s, when_near or when_held)")
        effects = [k for k in ("move_to", "move_by", "velocity") if d[k] is not None]
        if len(effects) != 1:
            raise ConfigError(f"{src}: {where}: needs exactly one of move_to, move_by, velocity")
        jit = rng.uniform(-1, 1, 2) * d["jitter_xy"]
        move_to = d["move_to"] and (
            float(d["move_to"][0] + jit[0]),
            float(d["move_to"][1] + jit[1]),
            d["move_to"][2],
        )
        move_by = d["move_by"] and (
            float(d["move_by"][0] + jit[0]),
            float(d["move_by"][1] + jit[1]),
            d["move_by"][2],
        )
        disturbances.append(
            Disturbance(
                d["body"],
                d["at_s"],
                d["trigger_body"],
                d["when_near"],
                d["when_held"],
                d["delay_s"],
                move_to,
                move_by,
                d["velocity"] and tuple(d["velocity"]),
            )
        )

    success = None  # optional: the goal the scenario's own instruction must be interpreted as
    if "success" in raw:
        kind, args = next(((k, v) for k, v in cfg["success"].items() if v is not None), (None, None))
        if kind is None or len(args) != 2:
            raise ConfigError(
                f"{src}: success: expected placed_on: [item, surface] or inside: [item, container]"
            )
        for i, n in enumerate(args):
            if n not in known:
                raise ConfigError(
                    f"{src}: success.{kind}[{i}]: unknown object {n!r} (known: {', '.join(sorted(known))})"
                )
        success = (kind, args[0], args[1])

    _check_layout(src, objects, arms, tuple(scene["cabinet"]["xy"]), seed)
    _check_disturbances(src, disturbances, objects, arms, tuple(scene["cabinet"]["xy"]))

    faults = cfg["faults"]
    world = WorldConfig(
        arms=arms,
        objects=objects,
        cameras=cams,
        cabinet_xy=tuple(scene["cabinet"]["xy"]),
        physics_hz=cfg["rates"]["physics_hz"],
        control_hz=cfg["rates"]["control_hz"],
        disturbances=disturbances,
        camera_faults=CameraFaults([tuple(w) for w in faults["camera_dropouts"]], faults["depth_noise_m"]),
        stuck_drawers=tuple(faults["stuck_drawers"]),
    )
    bindings = cfg["bindings"] or {}
    if isinstance(bindings, str):
        bindings = str(resolve_confined(bindings, path.parent, roots, src, "bindings"))
    elif not isinstance(bindings, dict):
        raise ConfigError(
            f"{src}: bindings: expected a mapping of action name -> template or a file path, got {type(bindings).__name__}"
        )
    return Scenario(
        name=cfg["name"],
        path=path,
        seed=seed,
        instruction=cfg["instruction"],
        domain_path=domain,
        success=success,
        world=world,
        reach={n: a["reach"] for n, a in scene["arms"].items()},
        rates=cfg["rates"],
        limits=cfg["limits"],
        bindings=bindings,
        plugins=list(cfg["plugins"]),
        raw=cfg,
    )

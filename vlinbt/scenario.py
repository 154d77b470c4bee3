"""Scenario files (``vlinbt/scenarios/*.yaml``): the scene, the instruction, the domain, the success
condition, the action bindings and limits. ``load_scenario`` validates strictly and resolves the seed's
choices.

A scenario name resolves to ``vlinbt/scenarios/<name>.yaml`` in the package; a path is used as given.
Paths inside a file (the domain, the bindings and their ``extends:`` chain) resolve relative to that file
and must stay inside the package or the scenario's folder (``vlinbt.config_files``). Names of arms,
objects and cameras are PDDL identifiers. The file's schema is ``vlinbt.scenario_schema``; the desk layout
and reach model are ``vlinbt.desk_layout`` (its reach names are importable from here too).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlinbt.catalogue import Catalogue, builtin_catalogue, object_looks, scenario_catalogue
from vlinbt.config_files import PACKAGE_DIR, parse_yaml, read_text_confined, read_text_file, resolve_confined
from vlinbt.desk_layout import (
    DESK_CENTRE,
    MAX_REACH_M,
    MAX_TOP_DOWN_REACH_M,
    check_disturbances,
    check_layout,
    object_kind,
    read_furniture,
)
from vlinbt.errors import ConfigError
from vlinbt.scenario_schema import PDDL_NAME, SCENARIO_SCHEMA
from vlinbt.schema import validate
from vlinbt.sim.camera import CameraSpec
from vlinbt.sim.world import (
    ArmConfig,
    CameraFaults,
    Disturbance,
    ObjectPlacement,
    WorldConfig,
)
from vlinbt.vlin.lexicon import Lexicon
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = [
    "Scenario",
    "load_scenario",
    "scenario_path",
    "scenario_names",
    "allowed_roots",
    "SCENARIOS_DIR",
    "DOMAINS_DIR",
    "SCENARIO_SCHEMA",
    "PDDL_NAME",
    "MAX_TOP_DOWN_REACH_M",
    "restrict_reach",
    "furniture_objects",
    "object_kind",
]

SCENARIOS_DIR = PACKAGE_DIR / "scenarios"  # the shipped scenarios and their bindings
DOMAINS_DIR = PACKAGE_DIR / "domains"  # the shipped PDDL domains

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
    catalogue: Catalogue = field(default_factory=builtin_catalogue)  # built-in classes + the file's own
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    def initial_scene(self) -> SceneDescription:
        """What the cameras would tell the interpreter at the start: items on the desk (or a region of it)
        are seen, items in closed drawers are not; all drawers start closed."""
        furniture = self.world.furniture
        objects = furniture_objects(furniture, set())
        for o in self.world.objects:
            kind = object_kind(o.cls, self.catalogue)
            hidden = o.drawer is not None
            objects.append(
                SceneObject(
                    o.name,
                    o.cls,
                    kind,
                    visible=not hidden,
                    position=None if hidden else (o.xy[0], o.xy[1], o.model.size[2] / 2),
                    on=furniture.support_on_desk(o.xy) if kind == "item" and not hidden else None,
                )
            )
        return SceneDescription(
            arms=[a.name for a in self.world.arms],
            objects=objects,
            reach={k: [n for n in v if any(o.name == n for o in objects)] for k, v in self.reach.items()},
            holding={a.name: None for a in self.world.arms},
            catalogue=self.catalogue,
        )

    @property
    def hidden_in(self) -> str | None:
        """The drawer the seed hid the sought item in (for tests and the evaluator only)."""
        if self.success is None:
            return None
        item = self.success[1]
        return next((o.drawer for o in self.world.objects if o.name == item), None)


def scenario_names() -> list[str]:
    """The names ``--scenario NAME`` accepts: the scenarios shipped in the package."""
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.yaml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """A shipped scenario's file for a bare name; otherwise the path as given (a ``.yaml`` or a path)."""
    s = str(name_or_path)
    if s.endswith((".yaml", ".yml")) or "/" in s:
        path = Path(s)
    else:
        path = SCENARIOS_DIR / f"{s}.yaml"
        if not path.exists():
            raise ConfigError(
                f"unknown scenario {s!r} (known: {', '.join(scenario_names())}; or give a path to a .yaml)"
            )
    if not path.exists():
        raise ConfigError(f"{path}: scenario file not found")
    if not path.is_file():
        raise ConfigError(f"{path}: not a file (expected a scenario .yaml)")
    return path


def furniture_objects(furniture, open_drawers: set[str]) -> list[SceneObject]:
    """The desk, its named regions (surfaces, at their centres) and every cabinet's drawers as scene
    objects: the places the furniture gives, in a stable order."""
    objects = [SceneObject("desk", "desk", "surface", position=DESK_CENTRE)]
    for r in furniture.regions:
        objects.append(SceneObject(r.name, "desk_region", "surface", position=(r.xy[0], r.xy[1], 0.0)))
    for d in furniture.drawers:
        objects.append(SceneObject(d, "drawer", "drawer", is_open=d in open_drawers))
    return objects


def restrict_reach(scene: SceneDescription, scenario: Scenario) -> SceneDescription:
    """The scenario says which places an arm may reach; where a place's extent depends on what is where
    (the desk, a region of it, the box, the pad), an arm reaches it only if every perceived object on or at
    it lies within ``MAX_TOP_DOWN_REACH_M`` of the arm's base, and a drawer only if its handle (closed) lies
    within ``MAX_REACH_M``. The desk has no position of its own: it counts by the items on it (and in its
    regions). ``vlinbt.run`` (from perception) and ``vlinbt.plan --scenario`` (from the layout) both apply
    it, so they write the same problem for the same scene."""
    bases = {a.name: np.asarray(a.base) for a in scenario.world.arms}
    furniture = scenario.world.furniture
    regions = {r.name for r in furniture.regions}

    def on_place(o: SceneObject, place: str) -> bool:
        return o.kind == "item" and (o.on == place or (place == "desk" and o.on in regions))

    def reachable(arm: str, place: str) -> bool:
        if furniture.is_drawer(place):
            h = furniture.cabinet_of(place).handle_position(place)
            return bool(np.hypot(h[0] - bases[arm][0], h[1] - bases[arm][1]) <= MAX_REACH_M)
        positions = [
            o.position
            for o in scene.objects
            if o.position is not None
            and o.kind != "drawer"
            and o.name != "desk"
            and (o.name == place or on_place(o, place))
        ]
        return all(
            np.hypot(p[0] - bases[arm][0], p[1] - bases[arm][1]) <= MAX_TOP_DOWN_REACH_M for p in positions
        )

    scene.reach = {arm: [n for n in places if reachable(arm, n)] for arm, places in scene.reach.items()}
    scene.arm_bases = {a: (float(b[0]), float(b[1])) for a, b in bases.items()}
    return scene


def allowed_roots(scenario_file: Path) -> list[Path]:
    """The folders a scenario's files may come from: the package and the scenario's own folder."""
    return [PACKAGE_DIR, Path(scenario_file).resolve().parent]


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
    catalogue = scenario_catalogue(cfg["catalogue"], path, roots, src)
    Lexicon.load().with_catalogue(catalogue)  # a class word that is another word of the lexicon fails here
    for name, o in scene["objects"].items():
        if o["class"] not in catalogue:
            raise ConfigError(
                f"{src}: scene.objects.{name}.class: unknown object class {o['class']!r} "
                f"(known: {', '.join(catalogue)})"
            )
    looks = object_looks(catalogue, {n: (o["class"], o["rgb"]) for n, o in scene["objects"].items()}, src)
    furniture = read_furniture(src, scene, raw["scene"], arms, PDDL_NAME.fullmatch)
    objects: list[ObjectPlacement] = []
    for name, o in scene["objects"].items():
        where = f"scene.objects.{name}"
        if o["xy"] is None:
            raise ConfigError(f"{src}: {where}.xy: missing required key (desk or drawer-frame position)")
        xy = np.array(o["xy"]) + rng.uniform(-1, 1, 2) * o["jitter_xy"]
        yaw = o["yaw"] + rng.uniform(-1, 1) * o["jitter_yaw"]
        drawer = None
        for i, d in enumerate(o["in_drawer"] or []):
            if not furniture.is_drawer(d):
                raise ConfigError(
                    f"{src}: {where}.in_drawer[{i}]: unknown drawer {d!r} (drawers: {', '.join(furniture.drawers)})"
                )
        if o["in_drawer"]:
            drawer = str(rng.choice(o["in_drawer"]))
        else:
            reach = min(np.hypot(xy[0] - a.base[0], xy[1] - a.base[1]) for a in arms)
            if reach > MAX_TOP_DOWN_REACH_M:
                raise ConfigError(
                    f"{src}: {where}.xy: {[round(float(v), 3) for v in xy]} is {reach:.2f} m from the nearest "
                    f"arm base; unreachable (a top-down grasp or placement reaches {MAX_TOP_DOWN_REACH_M} m)"
                )
        objects.append(
            ObjectPlacement(name, o["class"], (float(xy[0]), float(xy[1])), float(yaw), drawer, looks[name])
        )

    places = {"desk"} | {r.name for r in furniture.regions} | set(furniture.drawers)
    places |= {n for n, o in scene["objects"].items() if object_kind(o["class"], catalogue) != "item"}
    known = set(scene["objects"]) | places | set(_SURFACES) | set(scene["arms"])
    cabinets = {c.name: list(c.drawers) for c in furniture.cabinets}
    reach: dict[str, list[str]] = {}
    for arm, a in scene["arms"].items():
        if a["reach"] is None:  # every place; the reach model (restrict_reach) decides
            reach[arm] = sorted(places)
            continue
        reach[arm] = []
        for i, place in enumerate(a["reach"]):
            if place not in known and place not in cabinets:
                raise ConfigError(
                    f"{src}: scene.arms.{arm}.reach[{i}]: unknown place {place!r} "
                    f"(known: {', '.join(sorted(known | set(cabinets)))})"
                )
            reach[arm] += cabinets.get(place, [place])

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

    for i, d in enumerate(cfg["faults"]["stuck_drawers"]):
        if not furniture.is_drawer(d):
            raise ConfigError(
                f"{src}: faults.stuck_drawers[{i}]: unknown drawer {d!r} (drawers: {', '.join(furniture.drawers)})"
            )
    check_layout(src, objects, arms, furniture, seed)
    check_disturbances(src, disturbances, objects, arms, furniture)

    faults = cfg["faults"]
    world = WorldConfig(
        arms=arms,
        objects=objects,
        cameras=cams,
        cabinets=list(furniture.cabinets),
        regions=list(furniture.regions),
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
        reach=reach,
        rates=cfg["rates"],
        limits=cfg["limits"],
        bindings=bindings,
        plugins=list(cfg["plugins"]),
        raw=cfg,
        catalogue=catalogue,
    )

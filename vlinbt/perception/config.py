"""What perception is told before it looks: the objects wanted, the furniture map and its tuning.

``PerceptionConfig.from_scenario`` builds it from a scenario file's static facts only (object names and
classes, the cabinet's pose, camera rates), never from where the seed placed things.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from vlinbt.perception.catalogue import Catalogue, builtin_catalogue, load_catalogue

__all__ = ["CabinetMap", "PerceptionConfig"]


@dataclass(frozen=True)
class CabinetMap:
    """The cabinet's known geometry (a furniture map). +x points into the cabinet; drawers open along -x.

    front_x:        world x of the closed drawer fronts.
    bays:           drawer name -> world y of its bay centre.
    handle_offset:  handle bar centre relative to the drawer front (x, z): 8.7 cm in front, 9 cm up.
    handle_top_z:   top face of the pull tab.
    stem:           the tab's stem runs from the front to 8 cm in front of it, 1.8 cm wide.
    interior:       interior x range behind the front (from, to) and half width in y.
    floor_z:        top of a drawer's floor.
    travel:         how far a drawer can open.
    """

    front_x: float = 0.62
    bays: dict[str, float] = field(
        default_factory=lambda: {"drawer_left": 0.2, "drawer_middle": 0.0, "drawer_right": -0.2}
    )
    handle_offset: tuple[float, float] = (-0.087, 0.09)
    handle_top_z: float = 0.105
    stem_length: float = 0.08
    stem_width: float = 0.018
    interior: tuple[float, float, float] = (0.01, 0.23, 0.085)
    floor_z: float = 0.02
    travel: float = 0.18

    @classmethod
    def at(cls, cabinet_xy: tuple[float, float]) -> CabinetMap:
        x, y = cabinet_xy
        return cls(
            front_x=float(x), bays={"drawer_left": y + 0.2, "drawer_middle": y + 0.0, "drawer_right": y - 0.2}
        )


@dataclass
class PerceptionConfig:
    """Prior knowledge and tuning of the perception pipeline.

    objects:            object name -> catalogue class, the things to look for.
    cabinet:            the furniture map.
    catalogue:          class sizes and colour models (the scenario's), and the objects that look unlike
                        their class (``Catalogue.instances``: detected by their own colour, so they keep
                        their names however they move).
    detector:           name in the detector registry (``vlinbt.perception.detection.DETECTORS``).
    camera_rates_hz:    per-camera rate overrides; a camera not named here runs at its spec's rate_hz.
    cameras:            which cameras to use (None: all the world has).
    change_threshold_m: an object that moved more than this from its last reported position raises an event.
    change_threshold_yaw_deg: same for a rotation (mod the class symmetry).
    drawer_change_m:    a drawer whose opening changed more than this raises an event.
    stale_after_s:      an estimate not confirmed for this long is no longer visible.
    smoothing:          weight of a new measurement in the running estimate (1 = no smoothing).
    jump_m:             a measurement this far from the estimate replaces it outright (a real move).
    open_threshold_m:   a drawer opened at least this far counts as open.
    inspect_min_opening_m: an open drawer has to be out this far before "not seen in it" means empty.
    inspect_min_frames: frames of an open drawer needed before seen_in answers False.
    desk_z:             height of the desk top (the default support surface).
    max_events:         how many recent change events the event log keeps (what ``events_since`` can return).
    """

    objects: dict[str, str]
    cabinet: CabinetMap = field(default_factory=CabinetMap)
    catalogue: Catalogue = field(default_factory=builtin_catalogue)
    detector: str = "colour"
    camera_rates_hz: dict[str, float] = field(default_factory=dict)
    cameras: list[str] | None = None
    change_threshold_m: float = 0.01
    change_threshold_yaw_deg: float = 10.0
    drawer_change_m: float = 0.01
    stale_after_s: float = 1.0
    smoothing: float = 0.6
    jump_m: float = 0.015
    open_threshold_m: float = 0.03
    inspect_min_opening_m: float = 0.12
    inspect_min_frames: int = 2
    desk_z: float = 0.0
    max_events: int = 64

    @classmethod
    def from_scenario(
        cls, scenario, catalogue_path: str | Path | None = None, **overrides
    ) -> PerceptionConfig:
        """The prior a scenario gives: object names, classes and own colours, its catalogue (or the one in
        ``catalogue_path``) and the cabinet's pose (camera rates come from each camera's spec unless
        ``camera_rates_hz`` overrides them)."""
        catalogue = scenario.catalogue if catalogue_path is None else load_catalogue(catalogue_path)
        objects = {o.name: o.cls for o in scenario.world.objects}
        own = {o.name: o.model for o in scenario.world.objects if o.model.colour != catalogue[o.cls].colour}
        catalogue = catalogue.for_objects(own)
        for cls_name in objects.values():
            catalogue[cls_name]  # unknown classes fail here, naming the catalogue file
        return cls(
            objects=objects,
            cabinet=CabinetMap.at(tuple(scenario.world.cabinet_xy)),
            catalogue=catalogue,
            **overrides,
        )

"""What perception is told before it looks: the objects wanted, the furniture map and its tuning.

``PerceptionConfig.from_scenario`` builds it from a scenario file's static facts only (object names and
classes, the furniture map: cabinets and desk regions, camera rates), never from where the seed placed things.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from vlinbt.furniture import Furniture, office_cabinet
from vlinbt.perception.catalogue import Catalogue, builtin_catalogue, load_catalogue

__all__ = ["PerceptionConfig"]


@dataclass
class PerceptionConfig:
    """Prior knowledge and tuning of the perception pipeline.

    objects:            object name -> catalogue class, the things to look for.
    furniture:          the furniture map: the cabinets' geometry (``vlinbt.furniture.Cabinet``, the
                        model the simulator builds them from) and the desk's named regions.
    catalogue:          class sizes and colour models (the scenario's), and the objects that look unlike
                        their class (``Catalogue.instances``: detected by their own colour, so they keep
                        their names however they move).
    detector:           name in the detector registry (``vlinbt.perception.detection.DETECTORS``).
    camera_rates_hz:    per-camera rate overrides; a camera not named here runs at its spec's rate_hz.
    cameras:            which cameras to use (None: all the world has).
    wrist_on_demand:    True: a wrist camera (one on an arm) renders a due frame only when it would show
                        something perception lacks (an estimate no frame confirmed for ``wrist_unconfirmed_s``,
                        a drawer not seen yet, an open drawer's floor while an object is out of sight) within
                        ``wrist_view_m``, or something it tracks within ``wrist_close_m``
                        (``vlinbt.perception.attention``). False (the default): every due frame. On demand a
                        find_mouse run costs ~15-30% less CPU, but fewer frames change what the arms do: on
                        the 20-seed drawer table tidy_drawers seed 9 then fails (a put-in timed out) and a
                        two_goals seed needs 5 replans, so it is an option, not the default.
    wrist_unconfirmed_s: an estimate older than this asks a wrist camera with it in view to look.
    wrist_view_m:       how far along its axis a wrist camera is asked to look for what perception lacks.
    wrist_close_m:      how near along its axis anything tracked makes a wrist camera look (a close-up
                        measures it finer than the fixed cameras do); 0: never for that alone.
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
    furniture: Furniture = field(default_factory=lambda: Furniture((office_cabinet(),)))
    catalogue: Catalogue = field(default_factory=builtin_catalogue)
    detector: str = "colour"
    camera_rates_hz: dict[str, float] = field(default_factory=dict)
    cameras: list[str] | None = None
    wrist_on_demand: bool = False
    wrist_unconfirmed_s: float = 0.15
    wrist_view_m: float = 1.0
    wrist_close_m: float = 0.4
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
        ``catalogue_path``) and the furniture (camera rates come from each camera's spec unless
        ``camera_rates_hz`` overrides them)."""
        catalogue = scenario.catalogue if catalogue_path is None else load_catalogue(catalogue_path)
        objects = {o.name: o.cls for o in scenario.world.objects}
        own = {o.name: o.model for o in scenario.world.objects if o.model.colour != catalogue[o.cls].colour}
        catalogue = catalogue.for_objects(own)
        for cls_name in objects.values():
            catalogue[cls_name]  # unknown classes fail here, naming the catalogue file
        return cls(
            objects=objects,
            furniture=scenario.world.furniture,
            catalogue=catalogue,
            **overrides,
        )

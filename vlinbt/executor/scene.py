"""The scene VLIN plans from: what perception and the run's own records tell (never ground truth)."""

from __future__ import annotations

from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.guards import LOST_IN_VIEW_S
from vlinbt.ports import PerceptionView
from vlinbt.scenario import Scenario, furniture_objects, object_kind, restrict_reach
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = ["describe_scene", "OPEN_SEEN_M", "REMEMBER_S"]

OPEN_SEEN_M = 0.10  # a drawer perceived open at least this far counts as open
REMEMBER_S = 5.0  # an object out of view is still placed where it was last seen for this long


def describe_scene(
    scenario: Scenario,
    perception: PerceptionView,
    ctx: RunContext | None,
    sim_time: float,
    stuck: set[str] | frozenset[str] = frozenset(),
) -> SceneDescription:
    """The scene as perception and the run's own records tell it. ``stuck``: drawers that failed to open in
    this run; no arm is told it can reach them, so no plan opens them again."""
    holding = ctx.holding if ctx else {a.name: None for a in scenario.world.arms}
    checked = set(ctx.checked_empty) if ctx else set()
    furniture = scenario.world.furniture
    open_drawers = set()
    for d in furniture.drawers:
        est = perception.drawer(d)
        if est is not None and est.opening is not None and est.opening > OPEN_SEEN_M:
            open_drawers.add(d)
    objects = furniture_objects(furniture, open_drawers)
    for o in scenario.world.objects:
        kind = object_kind(o.cls, scenario.catalogue)
        est = perception.estimate(o.name)
        held = o.name in holding.values()
        # remembered out of view for a while; not where the cameras looked and did not see it
        contradicted = perception.unseen_in_view_s(o.name) > LOST_IN_VIEW_S
        known = est is not None and not contradicted and (est.visible or sim_time - est.stamp < REMEMBER_S)
        objects.append(
            SceneObject(
                o.name,
                o.cls,
                kind,
                visible=bool(known or held),
                position=tuple(float(v) for v in est.position) if est is not None else None,
                on=None
                if held or not known or kind != "item"
                else (est.on or (None if est.inside else "desk")),
                inside=None if held or not known else est.inside,
            )
        )
    # A drawer that jammed after opening far enough to be seen open needs no more pulling: only one still
    # seen closed is kept out of reach (else a 15 cm stall would hide the mouse behind an open drawer).
    stuck = {d for d in stuck if not any(o.name == d and o.is_open for o in objects)}
    notes = [f"{d} checked, empty" for d in sorted(checked)]
    notes += [f"{d} is stuck and will not open" for d in sorted(stuck)]
    present = {o.name for o in objects}
    scene = SceneDescription(
        arms=[a.name for a in scenario.world.arms],
        objects=objects,
        reach={k: [n for n in v if n in present and n not in stuck] for k, v in scenario.reach.items()},
        holding=holding,
        checked_empty=checked,
        notes=notes,
        catalogue=scenario.catalogue,
    )
    return restrict_reach(scene, scenario)

"""Turn a SceneDescription into PDDL :objects and :init, and write a whole problem around a goal.

Shared by the rule-based interpreter (which adds a goal) and the LLM prompt (which shows the facts).
Hidden items (not visible, place unknown) get belief facts: (maybe-in ?i ?d) for every closed drawer
not in ``scene.checked_empty``. An open drawer gets none: perception sees into it, so an item not seen
there is not there. An item lost after every closed drawer was checked (it went missing since, say
slipping from a hand) gets them all back: the checks were of a search before it moved, so the search
re-opens over every closed drawer; with none closed it gets no place at all, and the planner's failure
names it. A visible item with no estimated support is taken to be on the desk. Reach entries naming
places the scene does not hold are left out.
"""

from __future__ import annotations

from vlinbt.errors import ConfigError
from vlinbt.vlin.scene import OBJECT_KINDS, SceneDescription

__all__ = ["scene_objects", "scene_init", "write_problem", "PROBLEM_NAME_CHARS"]

PROBLEM_NAME_CHARS = "abcdefghijklmnopqrstuvwxyz0123456789_-"


def scene_objects(scene: SceneDescription) -> dict[str, list[str]]:
    """PDDL type -> object names (arms first, then each kind in OBJECT_KINDS order)."""
    out: dict[str, list[str]] = {"arm": list(scene.arms)}
    for kind in OBJECT_KINDS:
        out[kind] = [o.name for o in scene.of_kind(kind)]
    unknown = [o for o in scene.objects if o.kind not in OBJECT_KINDS]
    if unknown:
        o = unknown[0]
        raise ConfigError(
            f"scene object '{o.name}' has kind '{o.kind}'; expected one of {', '.join(OBJECT_KINDS)}"
        )
    return {k: v for k, v in out.items() if v}


def scene_init(scene: SceneDescription) -> list[str]:
    """The perceived state and the beliefs as PDDL atoms, one string each, in a stable order."""
    facts: list[str] = []
    for arm in scene.arms:
        held = scene.holding.get(arm)
        facts.append(f"(holding {arm} {held})" if held else f"(hand-empty {arm})")
    drawers = scene.of_kind("drawer")
    for d in drawers:
        # Unknown drawer state counts as closed: the planner then plans to open it.
        facts.append(f"(open {d.name})" if d.is_open else f"(closed {d.name})")
    for b in scene.of_kind("box"):
        facts.append(f"(open {b.name})")
    held_items = {h for h in scene.holding.values() if h}
    for item in scene.of_kind("item"):
        if item.name in held_items:
            continue
        if item.on is not None:
            facts.append(f"(on {item.name} {item.on})")
        elif item.inside is not None:
            facts.append(f"(in {item.name} {item.inside})")
        elif item.visible and scene.get("desk") is not None:
            # Seen, support not estimated (e.g. just set down): the desk is where loose items rest.
            facts.append(f"(on {item.name} desk)")
        else:
            closed = [d.name for d in drawers if not d.is_open]
            unchecked = [d for d in closed if d not in scene.checked_empty]
            facts.extend(f"(maybe-in {item.name} {d})" for d in unchecked or closed)
    names = {o.name for o in scene.objects}
    for arm in scene.arms:
        for place in scene.reach.get(arm, []):
            # The scenario's reach may list places this scene lacks (a box in a scene without one).
            if place in names:
                facts.append(f"(can-reach {arm} {place})")
    return facts


def write_problem(
    scene: SceneDescription, goal: list[str], name: str = "task", domain_name: str = "office"
) -> str:
    """A complete problem: :objects and :init from the scene, ``goal`` atoms conjoined."""
    safe = "".join(c if c in PROBLEM_NAME_CHARS else "_" for c in name.lower()) or "task"
    objs = "\n".join(f"    {' '.join(names)} - {kind}" for kind, names in scene_objects(scene).items())
    init = "\n".join(f"    {f}" for f in scene_init(scene))
    goals = "\n".join(f"    {g}" for g in goal)
    return (
        f"(define (problem {safe})\n  (:domain {domain_name})\n  (:objects\n{objs})\n"
        f"  (:init\n{init})\n  (:goal (and\n{goals})))\n"
    )

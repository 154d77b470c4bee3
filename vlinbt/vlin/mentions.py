"""From lexicon units to mentions: which scene object each phrase names (with a qualifier, by its scene
name or, for unqualified names, by where it is seen), and the refusals when a phrase names none, several
or something no goal can say.
"""

from __future__ import annotations

from vlinbt.vlin.interpreter import InstructionError
from vlinbt.vlin.lexicon import Unit
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = ["Mention", "read_mentions", "resolve", "unexpressible"]

# (kind, payload, text): kind "obj" (payload a SceneObject, ("class", cls) or ("all", cls)) or a unit kind
Mention = tuple[str, object, str]

# Position qualifiers for 2 or 3 objects of one class, from +y (the robot's left) to -y.
_SEEN_QUALIFIERS = {2: ("left", "right"), 3: ("left", "middle", "right")}
_MIN_SEPARATION_M = 0.03


def _relations_text(scene: SceneDescription) -> str:
    """The relations a goal can use here, each with the objects it applies to."""
    surfaces = [o.name for o in scene.of_kind("surface")]
    containers = [o.name for o in scene.of_kind("box") + scene.of_kind("drawer")]
    drawers = [o.name for o in scene.of_kind("drawer")]
    parts = []
    if surfaces:
        parts.append(f"'on' (an item on a surface: {', '.join(surfaces)})")
    if containers:
        parts.append(f"'in' (an item in a container: {', '.join(containers)})")
    if drawers:
        parts.append(f"'open' / 'closed' (a drawer: {', '.join(drawers)})")
    return "; ".join(parts) or "none (the scene has no surface, container or drawer)"


def unexpressible(
    phrase: str, instruction: str, scene: SceneDescription, why: str = "", advice: str = ""
) -> InstructionError:
    """The refusal of a phrase no goal atom can say, listing the relations a goal can use here."""
    why = why or "the domain has no relation for it, and the interpreter does not guess one"
    return InstructionError(
        f"cannot express '{phrase}' in {instruction!r}: {why}; a goal can say {_relations_text(scene)}"
        + (f"; {advice}" if advice else "")
    )


def _seen_qualifiers(cands: list[SceneObject]) -> dict[str, str]:
    """left/middle/right for 2 or 3 seen objects of one class whose names carry no qualifier."""
    labels = _SEEN_QUALIFIERS.get(len(cands))
    if labels is None or any(not o.visible or o.position is None for o in cands):
        return {}
    if any(q in o.name.split("_") for o in cands for q in _SEEN_QUALIFIERS[3]):
        return {}
    order = sorted(cands, key=lambda o: -o.position[1])
    if any(a.position[1] - b.position[1] < _MIN_SEPARATION_M for a, b in zip(order, order[1:])):
        return {}  # side by side along y: "left" would be a coin toss
    return {o.name: q for o, q in zip(order, labels)}


def _candidate(o: SceneObject, seen: dict[str, str]) -> str:
    parts = [seen[o.name]] if o.name in seen else []
    if o.kind == "item":
        if o.on is not None:
            parts.append(f"on {o.on}")
        elif o.inside is not None:
            parts.append(f"in {o.inside}")
        elif not o.visible:
            parts.append("not seen")
    return f"{o.name} ({', '.join(parts)})" if parts else o.name


def _ambiguous(cls: str, text: str, cands: list[SceneObject]) -> InstructionError:
    seen = _seen_qualifiers(cands)
    shown = [_candidate(o, seen) for o in cands]
    listed = ", ".join(shown[:-1]) + " or " + shown[-1]
    qual = seen.get(cands[0].name) or next(
        (q for q in _SEEN_QUALIFIERS[3] if q in cands[0].name.split("_")), None
    )
    hint = f"name one by its scene name ('{cands[0].name}')"
    if qual is not None:
        hint += f" or by a qualifier ('the {qual} {cls.replace('_', ' ')}')"
    return InstructionError(f"which {cls.replace('_', ' ')}: {listed}? '{text}' fits {len(cands)}; {hint}")


def resolve(cls: str, qualifier: str | None, text: str, scene: SceneDescription, known: str) -> SceneObject:
    """The one scene object of class ``cls`` (with ``qualifier``, if given) a mention names; an
    InstructionError when there is none or several."""
    cands = [o for o in scene.objects if o.cls == cls]
    if not cands:
        raise InstructionError(
            f"'{text}' names a {cls}, but there is none in this scene; known objects: {known}"
        )
    if qualifier is not None:
        named = [o for o in cands if qualifier in o.name.split("_")]
        if not named:
            seen = _seen_qualifiers(cands)
            named = [o for o in cands if seen.get(o.name) == qualifier]
        if not named:
            seen = _seen_qualifiers(cands)
            listed = ", ".join(_candidate(o, seen) for o in cands)
            raise InstructionError(
                f"no {qualifier} {cls} in this scene ('{text}'); the {cls} objects: {listed}"
            )
        cands = named
    if len(cands) > 1:
        raise _ambiguous(cls, text, cands)
    return cands[0]


def read_mentions(units: list[Unit], instruction: str, scene: SceneDescription, known: str) -> list[Mention]:
    """Merge qualifier + object into one mention and drop the robot's own parts: (kind, payload, text).

    An object's payload is its SceneObject; ("class", cls) for a bare place class that fits several
    objects ("the drawer"), left unresolved until it must be used; ("all", cls) for a plural ("the
    drawers"). A bare item class that fits several items is ambiguous at once: an item is always used.
    """
    mentions: list[Mention] = []
    i = 0
    while i < len(units):
        u = units[i]
        nxt = units[i + 1] if i + 1 < len(units) else None
        if u.kind == "relation":
            raise unexpressible(u.text, instruction, scene)
        if u.kind == "with":
            after = units[i + 2] if i + 2 < len(units) else None
            if nxt is not None and (
                nxt.kind == "robot"
                or (nxt.kind == "qualifier" and after is not None and after.kind == "robot")
            ):
                i += 1  # "with your hand": the robot's own part follows
                continue
            phrase = f"{u.text} {nxt.text}" if nxt is not None else u.text
            raise unexpressible(
                phrase, instruction, scene, f"'{u.text}' can only name the robot's arm or hand here"
            )
        if u.kind == "qualifier":
            if nxt is not None and nxt.kind == "robot":
                raise unexpressible(
                    f"{u.text} {nxt.text}",
                    instruction,
                    scene,
                    "a goal says what must hold at the end, not which arm does it (the planner picks the arm)",
                )
            if nxt is None or nxt.kind != "object":
                raise InstructionError(
                    f"'{u.text}' must qualify an object (e.g. '{u.text} drawer'); known objects: {known}"
                )
            mentions.append(
                ("obj", resolve(nxt.value, u.value, f"{u.text} {nxt.text}", scene, known), nxt.text)
            )
            i += 2
            continue
        if u.kind in ("object", "all"):
            cands = [o for o in scene.objects if o.cls == u.value]
            if not cands or (u.kind == "object" and len(cands) > 1 and cands[0].kind == "item"):
                resolve(u.value, None, u.text, scene, known)  # raises: none, or which one
            if len(cands) == 1:
                payload: object = cands[0]
            else:
                payload = ("all" if u.kind == "all" else "class", u.value)
            mentions.append(("obj", payload, u.text))
        elif u.kind == "symbol":
            mentions.append(("obj", scene.get(u.value), u.text))
        elif u.kind != "robot":
            mentions.append((u.kind, u.value, u.text))
        i += 1

    return mentions

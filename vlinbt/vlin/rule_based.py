"""The embedded default interpreter: deterministic, rule-based, no network.

It reads the instruction against the lexicon (``lexicon.yaml``) and the scene's object catalogue,
writes :objects and :init from the scene (``problem_writer``) and :goal from the instruction.

It never guesses. Every word is either a lexicon phrase or a scene object name, and every content word
ends up in the goal or is refused; each refusal is an ``InstructionError`` that names what it could not use:

- words it does not know (all of them, not only the first);
- a relation the domain has no predicate for ("next to", "under", "with the mouse", "here"), or an arm
  named for the job ("with the left arm": a goal cannot say which arm), listed with the relations a goal
  can use (on, in, open, closed);
- open/close with nothing a drawer can be ("close it" after a hidden item: the drawer it will be found in
  is not known before the search, so no goal atom can name it);
- a place mentioned with no role (neither a destination, a source nor where to search);
- a mention that fits several objects, listed as candidates with a qualifier where the scene gives one
  ("which mouse: mouse_a (left, on desk) or mouse_b (right, on desk)?").

Function words (articles, "please", "you", "when", "once", "somewhere") are lexicon ``fillers``.

Grammar, loosely: clauses of [verb] items [preposition destination], joined by "and"/"then"/commas.
A destination applies to the items mentioned since the last destination; "it" is the last item (or,
after a preposition, the last place; after open/close, the last drawer mentioned or the drawer the last
item is seen in). An item with no destination goes to its home from the lexicon ("find my mouse" -> on
the mouse pad); open/close name drawers, "the drawers" every drawer. An object is named by its scene name
("mouse_a") or a qualifier ("the left mouse"): a qualifier matches a part of the name (drawer_left) or,
for objects whose names carry none, where they are seen (left is towards +y).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from vlinbt.errors import ConfigError
from vlinbt.vlin.interpreter import InstructionError, Round
from vlinbt.vlin.pddl_reader import PddlSyntaxError, read_domain
from vlinbt.vlin.problem_writer import write_problem
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = ["InstructionError", "Lexicon", "RuleInterpreter", "ground_goal", "DEFAULT_LEXICON"]

DEFAULT_LEXICON = Path(__file__).with_name("lexicon.yaml")

# Category priority when one phrase is listed under several (first wins).
_PRIORITY = (
    "objects",
    "plurals",
    "qualifiers",
    "robot",
    "verbs",
    "prepositions",
    "pronouns",
    "relations",
    "instruments",
    "separators",
    "fillers",
)
_OPTIONAL = ("plurals", "relations", "instruments")
_MAX_PHRASE = 5
# Position qualifiers for 2 or 3 objects of one class, from +y (the robot's left) to -y.
_SEEN_QUALIFIERS = {2: ("left", "right"), 3: ("left", "middle", "right")}
_MIN_SEPARATION_M = 0.03
_KIND = {
    "objects": "object",
    "plurals": "all",
    "relations": "relation",
    "instruments": "with",
    "qualifiers": "qualifier",
    "verbs": "verb",
    "prepositions": "prep",
    "pronouns": "pronoun",
    "separators": "sep",
    "robot": "robot",
    "fillers": "filler",
}


@dataclass(frozen=True)
class _Unit:
    kind: str  # object | all | qualifier | robot | verb | prep | pronoun | relation | with | sep | symbol
    value: str
    text: str


class Lexicon:
    """Phrase tables loaded from YAML: phrase (tuple of words) -> (category, value)."""

    def __init__(self, data: dict, source: str = "<lexicon>") -> None:
        self.source = source
        self.phrases: dict[tuple[str, ...], tuple[str, str]] = {}
        self.home: dict[str, str] = dict(data.get("home") or {})
        for cat in _PRIORITY:
            block = data.get(cat)
            if block is None and cat in _OPTIONAL:
                continue
            if block is None:
                raise ConfigError(f"{source}: missing key '{cat}'")
            items = block.items() if isinstance(block, dict) else ((cat, block),)
            for value, phrases in items:
                if not isinstance(phrases, list):
                    raise ConfigError(f"{source}: {cat}.{value} must be a list of phrases")
                for ph in phrases:
                    if not isinstance(ph, str) or not isinstance(value, str):
                        raise ConfigError(
                            f"{source}: {cat}.{value}: phrase {ph!r} is not a string (quote it)"
                        )
                    key = tuple(_words(str(ph)))
                    self.phrases.setdefault(key, (cat, str(value)))
        self.classes = set((data.get("objects") or {}).keys())

    @classmethod
    @functools.lru_cache(maxsize=4)
    def load(cls, path: Path = DEFAULT_LEXICON) -> Lexicon:
        try:
            data = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"cannot read lexicon {path}: {exc}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a mapping at the top level")
        return cls(data, str(path))


def _words(text: str) -> list[str]:
    text = text.lower().replace("'", "").replace("\u2019", "")
    out, cur = [], []
    for ch in text:
        if ch.isalnum() or ch == "_":
            cur.append(ch)
            continue
        if cur:
            out.append("".join(cur))
            cur = []
        if ch in ",.;:!?":
            out.append(",")
    if cur:
        out.append("".join(cur))
    return out


def _units(instruction: str, lex: Lexicon, scene: SceneDescription, known: str) -> list[_Unit]:
    words = _words(instruction)
    names = {o.name for o in scene.objects}
    units: list[_Unit] = []
    unknown: list[str] = []
    i = 0
    while i < len(words):
        w = words[i]
        if w == ",":
            units.append(_Unit("sep", ",", ","))
            i += 1
            continue
        match = next(
            (
                n
                for n in range(min(_MAX_PHRASE, len(words) - i), 0, -1)
                if tuple(words[i : i + n]) in lex.phrases
            ),
            0,
        )
        # A longer phrase beats a scene name ("mouse pad" is not "mouse" + "pad").
        if w in names and w not in scene.arms and match <= 1:
            units.append(_Unit("symbol", w, w))
            i += 1
            continue
        if not match:
            if w not in unknown:
                unknown.append(w)
            i += 1
            continue
        key = tuple(words[i : i + match])
        cat, value = lex.phrases[key]
        if cat != "fillers":
            units.append(_Unit(_KIND[cat], value, " ".join(key)))
        i += match
    if unknown:
        more = f" (and {', '.join(repr(w) for w in unknown[1:])})" if len(unknown) > 1 else ""
        raise InstructionError(
            f"unknown word '{unknown[0]}'{more} in instruction {instruction!r}: not an object, action, "
            f"relation or function word of the lexicon; known objects: {known}"
        )
    return units


def _relations(scene: SceneDescription) -> str:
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


def _unexpressible(
    phrase: str, instruction: str, scene: SceneDescription, why: str = "", advice: str = ""
) -> InstructionError:
    why = why or "the domain has no relation for it, and the interpreter does not guess one"
    return InstructionError(
        f"cannot express '{phrase}' in {instruction!r}: {why}; a goal can say {_relations(scene)}"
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


def _resolve(cls: str, qualifier: str | None, text: str, scene: SceneDescription, known: str) -> SceneObject:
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


def _mentions(
    units: list[_Unit], instruction: str, scene: SceneDescription, known: str
) -> list[tuple[str, object, str]]:
    """Merge qualifier + object into one mention and drop the robot's own parts: (kind, payload, text).

    An object's payload is its SceneObject; ("class", cls) for a bare place class that fits several
    objects ("the drawer"), left unresolved until it must be used; ("all", cls) for a plural ("the
    drawers"). A bare item class that fits several items is ambiguous at once: an item is always used.
    """
    mentions: list[tuple[str, object, str]] = []  # (kind, payload, text)
    i = 0
    while i < len(units):
        u = units[i]
        nxt = units[i + 1] if i + 1 < len(units) else None
        if u.kind == "relation":
            raise _unexpressible(u.text, instruction, scene)
        if u.kind == "with":
            after = units[i + 2] if i + 2 < len(units) else None
            if nxt is not None and (
                nxt.kind == "robot"
                or (nxt.kind == "qualifier" and after is not None and after.kind == "robot")
            ):
                i += 1  # "with your hand": the robot's own part follows
                continue
            phrase = f"{u.text} {nxt.text}" if nxt is not None else u.text
            raise _unexpressible(
                phrase, instruction, scene, f"'{u.text}' can only name the robot's arm or hand here"
            )
        if u.kind == "qualifier":
            if nxt is not None and nxt.kind == "robot":
                raise _unexpressible(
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
                ("obj", _resolve(nxt.value, u.value, f"{u.text} {nxt.text}", scene, known), nxt.text)
            )
            i += 2
            continue
        if u.kind in ("object", "all"):
            cands = [o for o in scene.objects if o.cls == u.value]
            if not cands or (u.kind == "object" and len(cands) > 1 and cands[0].kind == "item"):
                _resolve(u.value, None, u.text, scene, known)  # raises: none, or which one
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


def _class_words(item: SceneObject | None) -> str:
    return item.cls.replace("_", " ") if item is not None else "item"


def ground_goal(instruction: str, scene: SceneDescription, lexicon: Lexicon | None = None) -> list[str]:
    """The goal atoms an instruction asks for, e.g. ["(on mouse mouse_pad)"]; InstructionError if not."""
    lex = lexicon or Lexicon.load()
    known = ", ".join(o.name for o in scene.objects)
    if not instruction or not instruction.strip():
        raise InstructionError(f"empty instruction; say what to do with one of: {known}")
    units = _units(instruction, lex, scene, known)

    mentions = _mentions(units, instruction, scene, known)
    drawer_names = ", ".join(o.name for o in scene.of_kind("drawer")) or "none in this scene"

    goals: dict[str, str] = {}  # item or drawer -> goal atom (the last word on it wins)
    order: list[str] = []
    pending: list[SceneObject] = []
    verb, verb_text, verb_done = "move", "", True
    prep: str | None = None
    last_item: SceneObject | None = None
    last_place: SceneObject | None = None
    last_drawer: SceneObject | None = None

    def concrete(payload, text: str) -> SceneObject:
        if isinstance(payload, SceneObject):
            return payload
        return _resolve(payload[1], None, text, scene, known)

    def set_goal(key: str, atom: str) -> None:
        if key not in goals:
            order.append(key)
        goals[key] = atom

    def open_or_close(drawer: SceneObject, text: str) -> None:
        nonlocal verb_done, last_place, last_drawer
        if drawer.kind != "drawer":
            raise InstructionError(f"only drawers open and close; '{text}' is {drawer.name}")
        set_goal(drawer.name, f"({'open' if verb == 'open' else 'closed'} {drawer.name})")
        verb_done = True
        last_place = last_drawer = drawer

    def unused_verb() -> None:
        if not verb_done:
            raise InstructionError(
                f"'{verb_text}' names no drawer in {instruction!r}; only drawers open and close: say which "
                f"({drawer_names}) or 'the drawers'"
            )

    def pronoun_drawer(text: str) -> SceneObject:
        """What "it" is after open/close: the last drawer named, else the drawer the last item is in."""
        if last_drawer is not None:
            return last_drawer
        where = scene.get(last_item.inside) if last_item is not None and last_item.inside else None
        if where is not None and where.kind == "drawer":
            return where
        phrase = f"{verb_text} {text}"
        if last_item is None:
            why = f"'{text}' refers to no drawer mentioned before"
        elif not last_item.visible and last_item.on is None and last_item.inside is None:
            why = (
                f"'{text}' is {last_item.name}, which does not open or close, and the drawer it will be found "
                "in is not known before the search, so no goal atom can name it"
            )
        else:
            why = f"'{text}' is {last_item.name}, which does not open or close"
        raise _unexpressible(
            phrase, instruction, scene, why, f"say which drawer ({drawer_names}) or 'the drawers'"
        )

    def destination(place: SceneObject, text: str) -> None:
        nonlocal pending, last_place, last_drawer
        last_place = place
        if place.kind == "drawer":
            last_drawer = place
        if prep == "from":
            return  # a source: where to look, not where to put
        if place.kind == "item":
            raise InstructionError(
                f"'{text}' is an item ({place.name}); put things on a surface or in a container"
            )
        if not pending and verb == "move" and last_item is not None:
            pending = [last_item]  # "on the desk and then into the box": the same item again
        if not pending:
            if verb in ("open", "close") and place.kind == "drawer":
                open_or_close(place, text)
            return  # "look in the drawers": a hint on where to search
        rel = "on" if place.kind == "surface" else "in"
        for item in pending:
            set_goal(item.name, f"({rel} {item.name} {place.name})")
        pending = []

    for kind, payload, text in mentions:
        if kind == "sep":
            prep = None
            continue
        if kind == "verb":
            unused_verb()
            verb, verb_text, prep = payload, text, None
            verb_done = verb not in ("open", "close")
            continue
        if kind == "prep":
            prep = payload
            continue
        if kind == "pronoun":
            if verb in ("open", "close") and prep is None:
                open_or_close(pronoun_drawer(text), text)
                continue
            if prep is not None and last_place is not None:
                destination(last_place, text)
                prep = None
                continue
            if last_item is None:
                raise InstructionError(f"'{text}' refers to nothing mentioned before; known objects: {known}")
            if last_item not in pending:
                pending.append(last_item)
            continue
        # An object mention.
        if isinstance(payload, SceneObject) and payload.kind == "drawer":
            last_drawer = payload
        if isinstance(payload, SceneObject) and payload.kind == "item" and prep is None:
            last_item = payload
            if payload not in pending:
                pending.append(payload)
            continue
        if verb == "find" or prep == "from":
            # "search the drawers for my mouse", "find it in a drawer", "out of the left drawer": where
            # to look, not a goal.
            last_place = payload if isinstance(payload, SceneObject) else last_place
            prep = None
            continue
        if prep is None and verb in ("open", "close"):
            if isinstance(payload, tuple) and payload[0] == "all":
                for obj in (o for o in scene.objects if o.cls == payload[1]):
                    open_or_close(obj, text)
            else:
                open_or_close(concrete(payload, text), text)
            continue
        if prep is None and not pending:
            raise InstructionError(
                f"'{text}' has no part in {instruction!r}: it is not where something goes, comes from or is "
                f"looked for; say what goes there (e.g. 'put the {_class_words(last_item)} on the {text}')"
            )
        destination(concrete(payload, text), text)
        prep = None
    unused_verb()

    for item in pending:
        if item.name in goals:
            continue
        home = lex.home.get(item.cls)
        if home is None or scene.get(home) is None:
            raise InstructionError(
                f"no destination for '{item.name}' in {instruction!r}; say where it should go "
                f"(e.g. 'put the {item.cls} in the box'); known places: "
                + ", ".join(o.name for o in scene.objects if o.kind != "item")
            )
        place = scene.get(home)
        rel = "on" if place.kind == "surface" else "in"
        set_goal(item.name, f"({rel} {item.name} {place.name})")
    if not goals:
        raise InstructionError(
            f"no goal in {instruction!r}: name an item and where it goes; known objects: {known}"
        )
    return [goals[k] for k in order]


class RuleInterpreter:
    """Deterministic interpreter; ``feedback`` cannot change its answer, so the loop stops on a repeat."""

    name = "rule"

    def __init__(self, lexicon_path: str | Path | None = None) -> None:
        self.lexicon = Lexicon.load(Path(lexicon_path) if lexicon_path else DEFAULT_LEXICON)

    def interpret(
        self, instruction: str, scene: SceneDescription, domain_text: str, feedback: Sequence[Round] = ()
    ) -> str:
        goal = ground_goal(instruction, scene, self.lexicon)
        try:
            domain_name = read_domain(domain_text).name
        except PddlSyntaxError as exc:
            raise ConfigError(f"domain: {exc}") from None
        return write_problem(scene, goal, name="request", domain_name=domain_name)

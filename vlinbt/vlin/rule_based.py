"""The embedded default interpreter: deterministic, rule-based, no network.

It reads the instruction against the lexicon (``lexicon.yaml`` with the catalogue's class words,
``vlinbt.vlin.lexicon``) and the scene's objects (``vlinbt.vlin.mentions``), writes :objects and :init from the scene (``problem_writer``) and
:goal from the instruction (``ground_goal``, here).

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
item is seen in). An item with no destination goes to its class's home in the catalogue ("find my
mouse" -> on the mouse pad); open/close name drawers, "the drawers" every drawer. An object is named by its
scene name ("mouse_a") or a qualifier ("the left mouse"): a qualifier matches a part of the name (drawer_left) or,
for objects whose names carry none, where they are seen (left is towards +y).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from vlinbt.errors import ConfigError
from vlinbt.vlin.interpreter import InstructionError, Round, register_interpreter
from vlinbt.vlin.lexicon import DEFAULT_LEXICON, Lexicon, read_units
from vlinbt.vlin.mentions import read_mentions, resolve, unexpressible
from vlinbt.vlin.pddl_reader import PddlSyntaxError, read_domain
from vlinbt.vlin.problem_writer import write_problem
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = ["InstructionError", "Lexicon", "RuleInterpreter", "ground_goal", "DEFAULT_LEXICON"]


def _class_words(item: SceneObject | None) -> str:
    return item.cls.replace("_", " ") if item is not None else "item"


def ground_goal(instruction: str, scene: SceneDescription, lexicon: Lexicon | None = None) -> list[str]:
    """The goal atoms an instruction asks for, e.g. ["(on mouse mouse_pad)"]; InstructionError if not."""
    lex = (lexicon or Lexicon.load()).with_catalogue(scene.catalogue)
    known = ", ".join(o.name for o in scene.objects)
    if not instruction or not instruction.strip():
        raise InstructionError(f"empty instruction; say what to do with one of: {known}")
    units = read_units(instruction, lex, scene, known)

    mentions = read_mentions(units, instruction, scene, known)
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
        return resolve(payload[1], None, text, scene, known)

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
        raise unexpressible(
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


register_interpreter("rule", RuleInterpreter)

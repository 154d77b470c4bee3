"""The rule-based interpreter's vocabulary: the lexicon's phrase tables (``lexicon.yaml``) with the object
classes' words from the catalogue (``Lexicon.with_catalogue``), and reading an instruction into lexicon
phrases and scene object names (``read_units``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from vlinbt.catalogue import Catalogue
from vlinbt.config_files import read_yaml_file
from vlinbt.errors import ConfigError
from vlinbt.vlin.interpreter import InstructionError
from vlinbt.vlin.scene import SceneDescription

__all__ = ["DEFAULT_LEXICON", "Lexicon", "Unit", "words", "read_units"]

DEFAULT_LEXICON = Path(__file__).with_name("lexicon.yaml")

# Category priority when one phrase is listed under several (first wins).
_PRIORITY = (
    "objects",
    "absent",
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
_OPTIONAL = ("plurals", "absent", "relations", "instruments")
_MAX_PHRASE = 5
_KIND = {
    "objects": "object",
    "absent": "object",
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
class Unit:
    """One phrase of an instruction: its kind (a lexicon category's, or "symbol" for a scene object's
    name), the value it stands for and the words it was read from."""

    kind: str  # object | all | qualifier | robot | verb | prep | pronoun | relation | with | sep | symbol
    value: str
    text: str


class Lexicon:
    """Phrase tables loaded from YAML: phrase (tuple of words) -> (category, value); ``home``: class -> the
    place "find my X" puts it. Built with a catalogue, its classes' words come first (category
    "objects", value the class) and its homes are the ones used."""

    def __init__(self, data: dict, source: str = "<lexicon>", catalogue: Catalogue | None = None) -> None:
        self.source = source
        self.data = data
        self.catalogue = catalogue
        self.phrases: dict[tuple[str, ...], tuple[str, str]] = {}
        self.home: dict[str, str] = dict(data.get("home") or {})
        self._extended: dict[int, Lexicon] = {}
        class_words: set[tuple[str, ...]] = set()
        if catalogue is not None:
            self.home.update(catalogue.homes())
            for cls, phrases in catalogue.words().items():
                for ph in phrases:
                    key = tuple(words(ph))
                    if len(key) > _MAX_PHRASE:
                        raise ConfigError(
                            f"{catalogue[cls].source}: {catalogue[cls].key}.words: {ph!r} is longer than {_MAX_PHRASE} words"
                        )
                    self.phrases.setdefault(key, ("objects", cls))
                    class_words.add(key)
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
                    key = tuple(words(str(ph)))
                    taken = self.phrases.setdefault(key, (cat, str(value)))
                    if key in class_words and cat != "absent" and catalogue is not None:
                        c = catalogue[taken[1]]
                        what = (
                            f"names the {value}" if cat == "objects" else f"is a word of the lexicon's {cat}"
                        )
                        raise ConfigError(
                            f"{c.source}: {c.key}.words: {' '.join(key)!r} {what} ({source}); a class may "
                            "not be called by it"
                        )
        self.classes = set((data.get("objects") or {}).keys()) | set(catalogue or ())

    def with_catalogue(self, catalogue: Catalogue) -> Lexicon:
        """This lexicon with ``catalogue``'s class words and homes (ConfigError naming the catalogue when a
        class word is one of the lexicon's other words). Kept per catalogue: a run plans many times."""
        hit = self._extended.get(id(catalogue))
        if hit is None or hit.catalogue is not catalogue:
            hit = Lexicon(self.data, self.source, catalogue)
            if len(self._extended) >= 16:  # a catalogue per loaded scenario: keep the recent ones
                del self._extended[next(iter(self._extended))]
            self._extended[id(catalogue)] = hit
        return hit

    @classmethod
    @functools.lru_cache(maxsize=4)
    def load(cls, path: Path = DEFAULT_LEXICON) -> Lexicon:
        """The lexicon in a YAML file (cached: interpreters built with the same file share it)."""
        data = read_yaml_file(path, key="lexicon")
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a mapping at the top level")
        return cls(data, str(path))


def words(text: str) -> list[str]:
    """Lower-case words of a text, apostrophes dropped, punctuation that separates clauses as ","."""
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


def read_units(instruction: str, lex: Lexicon, scene: SceneDescription, known: str) -> list[Unit]:
    """The instruction as lexicon phrases and scene names, longest phrase first; InstructionError naming
    every word that is neither (``known`` lists the scene's objects for the message)."""
    toks = words(instruction)
    names = {o.name for o in scene.objects}
    units: list[Unit] = []
    unknown: list[str] = []
    i = 0
    while i < len(toks):
        w = toks[i]
        if w == ",":
            units.append(Unit("sep", ",", ","))
            i += 1
            continue
        match = next(
            (
                n
                for n in range(min(_MAX_PHRASE, len(toks) - i), 0, -1)
                if tuple(toks[i : i + n]) in lex.phrases
            ),
            0,
        )
        # A longer phrase beats a scene name ("mouse pad" is not "mouse" + "pad").
        if w in names and w not in scene.arms and match <= 1:
            units.append(Unit("symbol", w, w))
            i += 1
            continue
        if not match:
            if w not in unknown:
                unknown.append(w)
            i += 1
            continue
        key = tuple(toks[i : i + match])
        cat, value = lex.phrases[key]
        if cat != "fillers":
            units.append(Unit(_KIND[cat], value, " ".join(key)))
        i += match
    if unknown:
        more = f" (and {', '.join(repr(w) for w in unknown[1:])})" if len(unknown) > 1 else ""
        raise InstructionError(
            f"unknown word '{unknown[0]}'{more} in instruction {instruction!r}: not an object, action, "
            f"relation or function word of the lexicon; known objects: {known}"
        )
    return units

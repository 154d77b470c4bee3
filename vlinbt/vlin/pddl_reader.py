"""Read typed STRIPS PDDL into small models that keep line numbers, for checks with precise messages.

The checks need a reader that keeps where each symbol was written and reports each fault as itself,
tolerates an object named like its type (the office's ``box - box``) and leaves undefined symbols to the
checks, and that parses a problem in well under a millisecond, since every interpreter round is read.
This reader is a tokenizer plus a recursive-descent reader of s-expressions (no regular expressions),
and a typed-STRIPS model on top.

Supported: ``:strips``, ``:typing``, ``:negative-preconditions``; conditions are atoms, ``(not atom)``
and ``(and ...)``. Anything else is reported as a syntax fault naming the construct.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from vlinbt.errors import PlanningError

__all__ = [
    "PddlSyntaxError",
    "Word",
    "SList",
    "parse_sexpr",
    "Literal",
    "ActionSchema",
    "Domain",
    "Problem",
    "read_domain",
    "read_problem",
    "MAX_DEPTH",
]

# Deeper than any real problem (the office domain nests 6 levels); bounds the recursion of every reader
# and check below, so a pathological reply is a syntax fault rather than a RecursionError.
MAX_DEPTH = 64


class PddlSyntaxError(PlanningError):
    """The text is not well-formed PDDL (unbalanced parentheses, a misplaced block, ...)."""


class Word(str):
    """A symbol as written, lower-cased (PDDL is case-insensitive), with its line and column."""

    line: int
    col: int

    def __new__(cls, text: str, line: int, col: int) -> Word:
        obj = super().__new__(cls, text.lower())
        obj.line = line
        obj.col = col
        return obj


class SList(list):
    """A parenthesised list; ``line``/``col`` point at its opening parenthesis."""

    def __init__(self, items: list, line: int, col: int) -> None:
        super().__init__(items)
        self.line = line
        self.col = col


def _tokens(text: str) -> Iterator[tuple[str, int, int]]:
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0]
        i, n = 0, len(line)
        while i < n:
            ch = line[i]
            if ch.isspace():
                i += 1
            elif ch in "()":
                yield ch, lineno, i + 1
                i += 1
            else:
                j = i
                while j < n and not line[j].isspace() and line[j] not in "()":
                    j += 1
                yield line[i:j], lineno, i + 1
                i = j


def parse_sexpr(text: str) -> SList:
    """Parse one top-level parenthesised expression; raise PddlSyntaxError naming the line at fault."""
    stack: list[SList] = []
    top: SList | None = None
    for tok, line, col in _tokens(text):
        if top is not None:
            raise PddlSyntaxError(f"line {line}: text after the closing ')' of the definition: '{tok}'")
        if tok == "(":
            if len(stack) >= MAX_DEPTH:
                raise PddlSyntaxError(f"line {line}, column {col}: nested deeper than {MAX_DEPTH} levels")
            stack.append(SList([], line, col))
        elif tok == ")":
            if not stack:
                raise PddlSyntaxError(f"line {line}, column {col}: ')' without a matching '('")
            done = stack.pop()
            if stack:
                stack[-1].append(done)
            else:
                top = done
        elif not stack:
            raise PddlSyntaxError(f"line {line}: expected '(' to start the definition, got '{tok}'")
        else:
            stack[-1].append(Word(tok, line, col))
    if stack:
        opened = stack[-1]
        head = f" ('{opened[0]}' block)" if opened and isinstance(opened[0], str) else ""
        raise PddlSyntaxError(
            f"missing ')': the '(' at line {opened.line}, column {opened.col}{head} is never closed"
        )
    if top is None:
        raise PddlSyntaxError("empty text: expected (define ...)")
    return top


def _where(x: Word | SList) -> str:
    return f"line {x.line}"


def lispify(x: Word | SList | str) -> str:
    """Write an expression back as PDDL text (for messages)."""
    if isinstance(x, list):
        return "(" + " ".join(lispify(i) for i in x) + ")"
    return str(x)


def _typed_list(items: list, what: str, default: str = "object") -> list[tuple[Word, Word | None]]:
    """``a b - t c - u d`` -> [(a,t),(b,t),(c,u),(d,object)]; the type is None only for ``either``."""
    out: list[tuple[Word, Word | None]] = []
    pending: list[Word] = []
    i = 0
    while i < len(items):
        it = items[i]
        if isinstance(it, list):
            raise PddlSyntaxError(f"{_where(it)}: unexpected list {lispify(it)} in {what}")
        if it == "-":
            if i + 1 >= len(items) or isinstance(items[i + 1], list) or not pending:
                raise PddlSyntaxError(f"{_where(it)}: '-' in {what} must sit between names and a type")
            tname = items[i + 1]
            out.extend((p, tname) for p in pending)
            pending = []
            i += 2
            continue
        pending.append(it)
        i += 1
    out.extend((p, Word(default, p.line, p.col)) for p in pending)
    return out


@dataclass(frozen=True)
class Literal:
    """An atom or its negation; ``args`` are object names or ``?variables``."""

    positive: bool
    predicate: str
    args: tuple[str, ...]
    line: int = field(default=0, compare=False)

    def __str__(self) -> str:
        atom = "(" + " ".join((self.predicate, *self.args)) + ")"
        return atom if self.positive else f"(not {atom})"

    @property
    def atom(self) -> tuple[str, ...]:
        return (self.predicate, *self.args)


def _atom(x: Word | SList, where: str) -> tuple[Word, list[Word]]:
    if not isinstance(x, list) or not x or isinstance(x[0], list):
        raise PddlSyntaxError(
            f"{_where(x)}: expected an atom (predicate args...) in {where}, got {lispify(x)}"
        )
    for a in x[1:]:
        if isinstance(a, list):
            raise PddlSyntaxError(f"{_where(a)}: nested list {lispify(a)} inside the atom {lispify(x)}")
    return x[0], list(x[1:])


def _conjunction(x: Word | SList, where: str) -> list[Literal]:
    """Flatten (and ...)/(not atom)/atom into literals; other connectives are not typed STRIPS."""
    if isinstance(x, list) and not x:
        return []
    if isinstance(x, list) and x[0] == "and":
        return [lit for part in x[1:] for lit in _conjunction(part, where)]
    if isinstance(x, list) and x[0] == "not":
        if len(x) != 2:
            raise PddlSyntaxError(f"{_where(x)}: (not ...) takes exactly one atom in {where}")
        pred, args = _atom(x[1], where)
        return [Literal(False, pred, tuple(args), x.line)]
    if isinstance(x, list) and x[0] in ("or", "imply", "forall", "exists", "when", "either"):
        raise PddlSyntaxError(
            f"{_where(x)}: '{x[0]}' in {where} is outside typed STRIPS; use (and ...) of atoms and (not atom)"
        )
    pred, args = _atom(x, where)
    return [Literal(True, pred, tuple(args), x.line)]


@dataclass
class ActionSchema:
    """A STRIPS action: typed parameters, precondition literals, add and delete atoms."""

    name: str
    params: list[tuple[str, str]]
    pre: list[Literal]
    add: list[Literal]
    delete: list[Literal]


@dataclass
class Domain:
    """A typed STRIPS domain: type -> parent type, predicate -> parameter types, actions."""

    name: str
    requirements: list[str]
    types: dict[str, str]
    constants: dict[str, str]
    predicates: dict[str, list[tuple[str, str]]]
    actions: dict[str, ActionSchema]

    def is_subtype(self, t: str, of: str) -> bool:
        seen = set()
        while t not in seen:
            if t == of:
                return True
            seen.add(t)
            t = self.types.get(t, "object")
        return of == "object"


@dataclass
class Problem:
    """A typed STRIPS problem with the source line of every object, fact and goal literal."""

    name: str
    domain_name: Word
    objects: dict[str, str]
    init: list[Literal]
    goal: list[Literal]
    # Raw blocks kept for the checker, which reports faults in source order.
    object_decls: list[tuple[Word, Word | None]] = field(default_factory=list)


def _blocks(top: SList, kind: str) -> tuple[Word, dict[str, SList]]:
    if not top or top[0] != "define":
        raise PddlSyntaxError(f"{_where(top)}: a {kind} starts with (define ...), got {lispify(top)[:40]}")
    if len(top) < 2 or not isinstance(top[1], list) or len(top[1]) != 2 or top[1][0] != kind:
        raise PddlSyntaxError(f"{_where(top)}: expected ({kind} NAME) after define")
    blocks: dict[str, SList] = {}
    for b in top[2:]:
        if not isinstance(b, list) or not b or not isinstance(b[0], str) or not b[0].startswith(":"):
            raise PddlSyntaxError(f"{_where(b)}: expected a (:keyword ...) block, got {lispify(b)[:60]}")
        key = str(b[0])
        if key in blocks and key != ":action":
            raise PddlSyntaxError(f"{_where(b)}: second {key} block (first at line {blocks[key].line})")
        blocks.setdefault(key, b)
    return top[1][1], blocks


def read_domain(text: str) -> Domain:
    """Parse a typed STRIPS domain; raise PddlSyntaxError on anything malformed or unsupported."""
    top = parse_sexpr(text)
    name, blocks = _blocks(top, "domain")
    reqs = [str(r) for r in blocks.get(":requirements", [None])[1:]]
    types: dict[str, str] = {}
    if ":types" in blocks:
        for t, parent in _typed_list(list(blocks[":types"][1:]), ":types"):
            types[str(t)] = str(parent)
    types.setdefault("object", "object")
    consts = {
        str(c): str(t) for c, t in _typed_list(list(blocks.get(":constants", [None])[1:]), ":constants")
    }
    preds: dict[str, list[tuple[str, str]]] = {}
    for p in blocks.get(":predicates", [None])[1:]:
        pname, args = _atom(p, ":predicates")
        preds[str(pname)] = [(str(v), str(t)) for v, t in _typed_list(args, f"predicate {pname}")]
    actions: dict[str, ActionSchema] = {}
    for b in top[2:]:
        if b[0] != ":action":
            continue
        if len(b) < 2 or isinstance(b[1], list):
            raise PddlSyntaxError(f"{_where(b)}: (:action NAME ...) needs a name")
        parts = {str(b[i]): b[i + 1] for i in range(2, len(b) - 1, 2)}
        params = [
            (str(v), str(t)) for v, t in _typed_list(list(parts.get(":parameters", [])), f"action {b[1]}")
        ]
        pre = _conjunction(parts.get(":precondition", SList([], b.line, b.col)), f"action {b[1]}")
        eff = _conjunction(parts.get(":effect", SList([], b.line, b.col)), f"action {b[1]}")
        actions[str(b[1])] = ActionSchema(
            str(b[1]), params, pre, [e for e in eff if e.positive], [e for e in eff if not e.positive]
        )
    return Domain(str(name), reqs, types, consts, preds, actions)


def read_problem(text: str) -> Problem:
    """Parse a problem's structure (no checks against a domain: see ``vlinbt.vlin.checks``)."""
    top = parse_sexpr(text)
    name, blocks = _blocks(top, "problem")
    dom = blocks.get(":domain")
    if dom is None or len(dom) != 2 or isinstance(dom[1], list):
        raise PddlSyntaxError(f"{_where(top)}: the problem needs a (:domain NAME) block")
    decls = _typed_list(list(blocks.get(":objects", [None])[1:]), ":objects")
    objects: dict[str, str] = {}
    for o, t in decls:
        objects.setdefault(str(o), str(t))
    init: list[Literal] = []
    if ":init" not in blocks:
        raise PddlSyntaxError(f"{_where(top)}: the problem has no (:init ...) block")
    for fact in blocks[":init"][1:]:
        init.extend(_conjunction(fact, ":init"))
    if ":goal" not in blocks or len(blocks[":goal"]) != 2:
        raise PddlSyntaxError(f"{_where(top)}: the problem needs exactly one (:goal CONDITION) block")
    goal = _conjunction(blocks[":goal"][1], ":goal")
    return Problem(str(name), dom[1], objects, init, goal, decls)

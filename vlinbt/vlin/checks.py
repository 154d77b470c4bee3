"""Layered checks of a PDDL problem against its domain, before and after Fast Downward.

Fast Downward's translator plans with an argument of the wrong type, keeps ``(not ...)`` in ``:init``
and crashes on an undefined type, so those faults are caught here first, each under its own
category and with a message that names the offending symbol and its line. Given the scene's object
names, a problem may declare only those (a language model's invented or copied object is
``not-in-scene``); a goal may use only relations some action changes (``goal-relation``: ``can-reach`` and
``maybe-in`` are facts of the scene, not goals). ``simulate_plan`` replays a
plan under STRIPS semantics on the parsed problem, so a plan is never trusted unchecked.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Collection
from dataclasses import dataclass

from vlinbt.vlin.pddl_reader import Domain, Literal, PddlSyntaxError, Problem, read_problem

__all__ = [
    "CATEGORIES",
    "Fault",
    "check_problem",
    "ground",
    "simulate_plan",
    "unreachable_goals",
    "Reachability",
]

# Every category a rejected problem can carry; the order is the order of the layers.
#   syntax               not PDDL, or not a problem (unbalanced, a disjunctive goal, prose)
#   domain-mismatch      (:domain X) names another domain
#   undefined-type       an object's type is not a domain type
#   duplicate-object     an object declared twice (or also a domain constant)
#   not-in-scene         an object declared that the scene does not hold (checked when the scene is given)
#   negative-init        (not ...) in :init
#   undefined-predicate  a predicate the domain does not define, in :init or :goal
#   arity                a predicate with the wrong number of arguments
#   undefined-object     an argument not declared in :objects
#   type-mismatch        an argument of the wrong type
#   goal-relation        a goal literal over a predicate no action changes that way (can-reach, maybe-in)
#   goal-already-true    the goal holds in :init
#   unsolvable           Fast Downward proved no plan exists (or its plan does not replay)
#   timeout              the planner ran out of time or memory
CATEGORIES = (
    "syntax",
    "domain-mismatch",
    "undefined-type",
    "duplicate-object",
    "not-in-scene",
    "negative-init",
    "undefined-predicate",
    "arity",
    "undefined-object",
    "type-mismatch",
    "goal-relation",
    "goal-already-true",
    "unsolvable",
    "timeout",
)


@dataclass(frozen=True)
class Fault:
    """Why a problem was rejected: one of CATEGORIES and a message naming the symbol at fault."""

    category: str
    message: str


def _names(xs) -> str:
    return ", ".join(sorted(xs))


def _check_literal(lit: Literal, block: str, domain: Domain, objects: dict[str, str]) -> Fault | None:
    at = f"line {lit.line}: {block} {lit}"
    sig = domain.predicates.get(lit.predicate)
    if sig is None:
        return Fault(
            "undefined-predicate",
            f"{at}: predicate '{lit.predicate}' is not defined in domain '{domain.name}' "
            f"(predicates: {_names(domain.predicates)})",
        )
    if len(sig) != len(lit.args):
        want = " ".join(f"{v} - {t}" for v, t in sig)
        return Fault(
            "arity",
            f"{at}: predicate '{lit.predicate}' takes {len(sig)} argument(s) ({want}), got {len(lit.args)}",
        )
    for k, (arg, (_, want_t)) in enumerate(zip(lit.args, sig), start=1):
        got_t = objects.get(arg, domain.constants.get(arg))
        if got_t is None:
            return Fault(
                "undefined-object",
                f"{at}: object '{arg}' is not declared in :objects (declared: {_names(objects)})",
            )
        if not domain.is_subtype(got_t, want_t):
            return Fault(
                "type-mismatch",
                f"{at}: argument {k} of '{lit.predicate}' must be of type {want_t}, "
                f"but '{arg}' is declared as {got_t}",
            )
    return None


def _goal_relations(domain: Domain) -> tuple[set[str], set[str]]:
    """Predicates some action makes true, and predicates some action makes false."""
    made = {a.predicate for act in domain.actions.values() for a in act.add}
    unmade = {d.predicate for act in domain.actions.values() for d in act.delete}
    return made, unmade


def check_problem(
    domain: Domain, problem_text: str, scene_objects: Collection[str] | None = None
) -> tuple[Problem | None, Fault | None]:
    """Run the static layers; return the parsed problem (None on a syntax fault) and the first fault.

    ``scene_objects``, when given, are the names the scene holds (arms included): a problem that
    declares any other object is ``not-in-scene``.
    """
    try:
        prob = read_problem(problem_text)
    except PddlSyntaxError as exc:
        return None, Fault("syntax", str(exc))
    if prob.domain_name != domain.name:
        return prob, Fault(
            "domain-mismatch",
            f"line {prob.domain_name.line}: the problem names domain '{prob.domain_name}', "
            f"but the domain is '{domain.name}'",
        )
    seen: dict[str, int] = {}
    for obj, typ in prob.object_decls:
        if typ not in domain.types:
            return prob, Fault(
                "undefined-type",
                f"line {typ.line}: object '{obj}' has type '{typ}', which domain '{domain.name}' does not "
                f"define (types: {_names(t for t in domain.types if t != 'object')})",
            )
        if obj in seen or obj in domain.constants:
            first = f"line {seen[obj]}" if obj in seen else "the domain's :constants"
            return prob, Fault(
                "duplicate-object",
                f"line {obj.line}: object '{obj}' is declared twice (first in {first})",
            )
        seen[obj] = obj.line
    if scene_objects is not None:
        for obj, _ in prob.object_decls:
            if obj not in scene_objects:
                return prob, Fault(
                    "not-in-scene",
                    f"line {obj.line}: object '{obj}' is declared in :objects, but the scene holds no such "
                    f"object (scene objects: {_names(scene_objects)}); use only the scene's objects",
                )
    for lit in prob.init:
        if not lit.positive:
            return prob, Fault(
                "negative-init",
                f"line {lit.line}: :init holds the negative literal {lit}; :init lists only the true "
                f"facts (everything unlisted is false), so drop it",
            )
    for block, lits in ((":init", prob.init), (":goal", prob.goal)):
        for lit in lits:
            fault = _check_literal(lit, block, domain, prob.objects)
            if fault is not None:
                return prob, fault
    made, unmade = _goal_relations(domain)
    for lit in prob.goal:
        if lit.predicate not in (made if lit.positive else unmade):
            which = "true" if lit.positive else "false"
            return prob, Fault(
                "goal-relation",
                f"line {lit.line}: :goal {lit}: no action of domain '{domain.name}' makes "
                f"'{lit.predicate}' {which}, so it is a fact of the scene, not a goal; goal relations: "
                f"{_names(made)}",
            )
    state = {lit.atom for lit in prob.init}
    if all((lit.atom in state) == lit.positive for lit in prob.goal):
        shown = " ".join(str(g) for g in prob.goal) or "(and)"
        return prob, Fault(
            "goal-already-true",
            f"the goal {shown} already holds in :init, so there is nothing to do; "
            f"the goal must name what should change",
        )
    return prob, None


def ground(domain: Domain, prob: Problem, name: str, args: list[str]) -> tuple[list[Literal], list, list]:
    """Instantiate one action: (precondition literals, add atoms, delete atoms); ValueError if ill-typed."""
    schema = domain.actions.get(name)
    if schema is None:
        raise ValueError(f"action '{name}' is not in domain '{domain.name}'")
    if len(args) != len(schema.params):
        raise ValueError(f"action '{name}' takes {len(schema.params)} arguments, got {len(args)}")
    binding = {}
    for (var, typ), arg in zip(schema.params, args):
        got = prob.objects.get(arg, domain.constants.get(arg))
        if got is None or not domain.is_subtype(got, typ):
            raise ValueError(f"argument '{arg}' of '{name}' must be a {typ}, is {got}")
        binding[var] = arg

    def sub(lit: Literal) -> Literal:
        return Literal(lit.positive, lit.predicate, tuple(binding.get(a, a) for a in lit.args))

    return (
        [sub(p) for p in schema.pre],
        [sub(a).atom for a in schema.add],
        [sub(d).atom for d in schema.delete],
    )


def simulate_plan(domain: Domain, prob: Problem, plan: list[tuple[str, list[str]]]) -> str | None:
    """Replay ``plan`` from :init; None when every step applies and the goal holds, else why not."""
    state = {lit.atom for lit in prob.init}
    for k, (name, args) in enumerate(plan, start=1):
        step = f"step {k} ({name} {' '.join(args)})"
        try:
            pre, add, delete = ground(domain, prob, name, args)
        except ValueError as exc:
            return f"{step}: {exc}"
        for lit in pre:
            if (lit.atom in state) != lit.positive:
                return f"{step}: precondition {lit} does not hold"
        # STRIPS: deletes first, then adds (an atom both deleted and added stays true).
        state = (state - set(delete)) | set(add)
    missed = [str(g) for g in prob.goal if (g.atom in state) != g.positive]
    if missed:
        return f"after the last step the goal literal(s) {' '.join(missed)} do not hold"
    return None


@dataclass
class Reachability:
    """The relaxed-reachability hint: goal atoms no action sequence makes true, ignoring delete effects.

    complete is False when the analysis hit its binding or time budget; ``missing`` is then empty and
    means nothing (no hint may be given from a truncated analysis)."""

    missing: list[str]
    complete: bool
    bindings: int


def unreachable_goals(
    domain: Domain, prob: Problem, limit: int = 200_000, time_limit_s: float = 1.0
) -> Reachability:
    """Positive goal atoms that stay false even ignoring delete effects (a hint for 'unsolvable').

    Action bindings are enumerated lazily, one at a time, and counted against ``limit`` and the wall-clock
    ``time_limit_s`` as they are made: a problem with hundreds of objects costs at most the budget, never
    the full product of its parameter domains in memory.
    """
    by_type: dict[str, list[str]] = {}
    for obj, typ in {**domain.constants, **prob.objects}.items():
        for t in domain.types:
            if domain.is_subtype(typ, t):
                by_type.setdefault(t, []).append(obj)
    reached = {lit.atom for lit in prob.init}
    deadline = time.perf_counter() + time_limit_s
    made = 0
    changed = True
    while changed:
        changed = False
        for schema in domain.actions.values():
            names = [var for var, _ in schema.params]
            pools = [by_type.get(typ, []) for _, typ in schema.params]
            for values in itertools.product(*pools):
                made += 1
                if made > limit or (made % 1024 == 0 and time.perf_counter() > deadline):
                    return Reachability([], False, made)
                b = dict(zip(names, values))
                if all(
                    tuple([p.predicate, *(b.get(a, a) for a in p.args)]) in reached
                    for p in schema.pre
                    if p.positive
                ):
                    for a in schema.add:
                        atom = tuple([a.predicate, *(b.get(x, x) for x in a.args)])
                        if atom not in reached:
                            reached.add(atom)
                            changed = True
    return Reachability([str(g) for g in prob.goal if g.positive and g.atom not in reached], True, made)

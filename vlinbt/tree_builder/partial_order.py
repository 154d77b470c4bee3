"""Partial-order execution: a plan's steps as one chain per arm, each step waiting only on what it needs.

From the grounded actions' preconditions and effects (``vlinbt.vlin.pddl_reader.Domain``) every plan step
gets the earlier steps it must follow:

- **causal links and threats**: an earlier step adds or deletes what it needs, it deletes what an earlier
  step needs or adds, or it adds what an earlier step needs (the conservative interference test);
- **its own arm**: the earlier steps of the same arm (one hand does one thing at a time);
- **shared space** (``SharedSpaces``): an earlier step of another arm that works in the same place or a
  neighbouring one (two hands in one drawer, or in neighbouring drawers, would cross): the plan's order
  decides who goes first.

Steps with no arm (``inspect``) join the chain of the arm whose step they follow (or, failing that, of the
first arm that needs them). Each arm's chain is a ``Sequence(memory=True)``; a step that waits on another
chain is preceded by an ``AwaitSteps`` leaf, RUNNING until those steps' subtrees have succeeded, so an arm
starts its next step the tick its dependencies are done rather than when a whole group ends. The chains
run under one ``Parallel`` (success when all succeed, failure as soon as one fails).

``order="sequential"`` is the baseline the partial order is measured against: each chain also waits for the
whole chain before it, so the arms do their parts one after the other (or, where an earlier chain needs a
later one's step, every step waits for the plan step before it).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import py_trees
from py_trees.common import Status

from vlinbt.vlin.pddl_reader import Domain

__all__ = [
    "AwaitSteps",
    "Dependency",
    "PlanStep",
    "SharedSpaces",
    "StepChains",
    "ORDERS",
    "chain_steps",
    "grounded_step",
]

ORDERS = ("partial", "sequential")
PlanStep = tuple[str, list[str]]  # (action name, its arguments), as Fast Downward planned it


@dataclass(frozen=True)
class Dependency:
    """Step ``before`` must be done before the step that has this dependency starts; ``why`` says which
    link: an atom (``open drawer_left``), ``arm left``, ``space drawer_left`` or ``sequential``."""

    before: int
    why: str


@dataclass(frozen=True)
class SharedSpaces:
    """Places two arms may not work in at once: ``near[p]`` is the set of places (``p`` included) that
    another arm may not be in while one arm works in ``p``. Places not named are free to share (the desk:
    its items lie apart, and the motion layer keeps the hands apart there)."""

    near: Mapping[str, frozenset[str]] = field(default_factory=dict)

    @classmethod
    def row(cls, places: Iterable[str], reach: int = 1) -> SharedSpaces:
        """Places side by side (a cabinet's drawers): each is shared with itself and the ``reach``
        neighbours on each side, where two hands would cross."""
        names = list(places)
        return cls({p: frozenset(names[max(0, i - reach) : i + reach + 1]) for i, p in enumerate(names)})

    @classmethod
    def rows(cls, rows: Iterable[Iterable[str]], reach: int = 1) -> SharedSpaces:
        """Several rows of places (every cabinet's drawers), each shared as ``row`` shares it."""
        return cls({p: n for r in rows for p, n in cls.row(r, reach).near.items()})

    def clash(self, a: Iterable[str], b: Iterable[str]) -> str | None:
        """The place of ``a`` that ``b`` works in or next to, or None."""
        b = set(b)
        for p in a:
            if p in self.near and self.near[p] & b:
                return p
        return None


@dataclass
class StepChains:
    """The plan's steps split by arm: ``chains`` maps an arm to its step indices in plan order, ``deps``
    each step to the dependencies it waits on from other chains (same-chain order is the chain's)."""

    chains: dict[str, list[int]]
    deps: dict[int, list[Dependency]]
    all_deps: dict[int, list[Dependency]]


def grounded_step(domain: Domain, step: PlanStep):
    """A plan step's grounded (preconditions, adds, deletes) as sets of ``(predicate, args)``, and its arm
    and place arguments."""
    return _grounded(domain, step)


def _grounded(domain: Domain, step: PlanStep):
    schema = domain.actions[step[0]]
    env = {v: a for (v, _), a in zip(schema.params, step[1])}

    def atoms(lits):
        return {(lit.predicate, tuple(env.get(a, a) for a in lit.args)) for lit in lits}

    arms = [a for (_, t), a in zip(schema.params, step[1]) if domain.is_subtype(t, "arm")]
    places = [a for (_, t), a in zip(schema.params, step[1]) if domain.is_subtype(t, "place")]
    return atoms(schema.pre), atoms(schema.add), atoms(schema.delete), arms, places


def _atom_text(atoms: set) -> str:
    pred, args = sorted(atoms)[0]
    return " ".join([pred, *args])


def chain_steps(
    plan: list[PlanStep],
    domain: Domain,
    shared: SharedSpaces | None = None,
    order: str = "partial",
) -> StepChains:
    """Split ``plan`` into per-arm chains with the cross-chain dependencies (see the module's doc)."""
    if order not in ORDERS:
        raise ValueError(f"order: expected one of {', '.join(ORDERS)}, got {order!r}")
    shared = shared or SharedSpaces()
    info = [_grounded(domain, s) for s in plan]
    all_deps: dict[int, list[Dependency]] = {}
    for i, (pre_i, add_i, del_i, arms_i, places_i) in enumerate(info):
        found: list[Dependency] = []
        for j in range(i):
            pre_j, add_j, del_j, arms_j, places_j = info[j]
            link = (add_j | del_j) & pre_i or del_i & (pre_j | add_j) or add_i & pre_j
            if link:
                found.append(Dependency(j, _atom_text(link)))
            elif set(arms_i) & set(arms_j):
                found.append(Dependency(j, f"arm {sorted(set(arms_i) & set(arms_j))[0]}"))
            elif arms_i and arms_j:
                place = shared.clash(places_i, places_j)
                if place is not None:
                    found.append(Dependency(j, f"space {place}"))
        all_deps[i] = found
    owner: dict[int, str] = {}
    for i, (_, _, _, arms_i, _) in enumerate(info):
        if arms_i:
            owner[i] = arms_i[0]
            continue
        before = [d.before for d in all_deps[i] if d.before in owner]
        if before:
            owner[i] = owner[max(before)]
    for i in range(len(plan)):  # armless steps nothing armed precedes: the first arm that needs them
        if i not in owner:
            later = [
                k for k in range(i + 1, len(plan)) if k in owner and any(d.before == i for d in all_deps[k])
            ]
            armed = [k for k in range(len(plan)) if info[k][3]]
            owner[i] = owner[later[0]] if later else (info[armed[0]][3][0] if armed else "plan")
    chains: dict[str, list[int]] = {}
    for i in range(len(plan)):
        chains.setdefault(owner[i], []).append(i)
    if order == "sequential":
        rank = {arm: k for k, arm in enumerate(chains)}
        if all(rank[owner[d.before]] <= rank[owner[i]] for i in all_deps for d in all_deps[i]):
            names = list(chains)  # each chain waits for the whole chain before it
            for prev, arm in zip(names, names[1:]):
                first = chains[arm][0]
                all_deps[first] = [*all_deps[first], Dependency(chains[prev][-1], "sequential")]
        else:  # an earlier chain needs a later one's step: the chains cannot run whole, so step by step
            for i in range(1, len(plan)):
                all_deps[i] = [*all_deps[i], Dependency(i - 1, "sequential")]
    deps = {i: _reduced(i, owner, all_deps) for i in range(len(plan))}
    return StepChains(chains, deps, all_deps)


def _reduced(i: int, owner: dict[int, str], all_deps: dict[int, list[Dependency]]) -> list[Dependency]:
    """The dependencies of ``i`` on other chains that its own chain's earlier steps do not already imply:
    per other chain, only the latest step it waits on (that chain runs its steps in order)."""
    latest: dict[str, Dependency] = {}
    for d in all_deps[i]:
        arm = owner[d.before]
        if arm != owner[i] and (arm not in latest or d.before > latest[arm].before):
            latest[arm] = d
    earlier = [k for k in range(i) if owner[k] == owner[i]]
    implied: dict[str, int] = {}  # per other chain, the latest step an earlier step of this chain waited on
    stack = list(earlier)
    seen: set[int] = set()
    while stack:
        k = stack.pop()
        if k in seen:
            continue
        seen.add(k)
        for d in all_deps[k]:
            implied[owner[d.before]] = max(implied.get(owner[d.before], -1), d.before)
            stack.append(d.before)
    return sorted((d for arm, d in latest.items() if implied.get(arm, -1) < d.before), key=lambda d: d.before)


class AwaitSteps(py_trees.behaviour.Behaviour):
    """RUNNING until every step subtree in ``steps`` has succeeded (the steps of other arms' chains this
    chain's next step depends on). Its name lists what it waits
    for and why, so ``--print-tree`` shows the chains' dependencies. The arm keeps its last command (the
    step before ended with the hand still), as it would at the end of a chain."""

    def __init__(self, name: str, arm: str, steps: list[py_trees.behaviour.Behaviour], why: list[str]):
        super().__init__(name)
        self.arm = arm
        self.steps = steps
        self.why = why

    def update(self) -> Status:
        waiting = [s.name for s in self.steps if s.status != Status.SUCCESS]
        if waiting:
            self.feedback_message = "waiting for " + ", ".join(waiting)
            return Status.RUNNING
        self.feedback_message = "dependencies done"
        return Status.SUCCESS

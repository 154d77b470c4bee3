"""Compile a Fast Downward plan into a py_trees tree.

Each PDDL action maps, through its binding, to a subtree template: a list of steps, each a registered leaf
(or template) with the action's parameters substituted for ``$name``::

    bindings:
      pick:
        params: [arm, item, surface]          # must match the domain action's arity
        steps:
          - Gripper: {arm: $arm, width: 0.08}
          - Reach: {arm: $arm, target: {grasp: $item, offset: [0, 0, 0.08]}, tolerance: 0.02}
          ...

A step names a registered leaf class (built with the step's parameters) or a template function (called
with them; it returns the ``Step``s it expands to, built in a Sequence). Reach leaves whose target follows
a perceived object are wrapped in a TargetGuard. The plan's steps run as one chain per arm, each step
waiting only on the steps it depends on (``vlinbt.tree_builder.partial_order``). Every error names the
action and the file.
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import py_trees

from vlinbt.behaviours.guards import TargetGuard
from vlinbt.behaviours.reach import Reach
from vlinbt.behaviours.registry import lookup
from vlinbt.behaviours.targets import parse_target
from vlinbt.behaviours.templates import Step
from vlinbt.config_files import PACKAGE_DIR, parse_yaml, read_text_confined
from vlinbt.errors import ConfigError
from vlinbt.tree_builder.partial_order import (
    AwaitSteps,
    PlanStep,
    SharedSpaces,
    chain_steps,
    grounded_step,
)
from vlinbt.vlin.pddl_reader import Domain

__all__ = ["Bindings", "PlanStep", "load_bindings", "compile_plan", "step_label"]


@dataclass
class Bindings:
    """Action name -> (parameter names, step templates), and the file they came from."""

    actions: dict[str, tuple[list[str], list[Any]]]
    source: str


MAX_EXTENDS = 5  # links in one ``extends:`` chain


def load_bindings(
    raw: Any,
    source: str,
    base_dir: Path | None = None,
    roots: Sequence[Path] | None = None,
    _chain: tuple[Path, ...] = (),
) -> Bindings:
    """Read a binding mapping, or a path to a YAML file holding one (relative to ``base_dir``).

    A bindings file may start from another with ``extends: PATH`` (relative to itself) and replace the
    actions it names: a new scenario changes one action without copying the rest. Every file of the chain
    is read by the rule of ``vlinbt.config_files``: inside ``roots`` (default: the package and
    ``base_dir``), a regular UTF-8 file under the size cap, a bounded YAML document.
    """
    base_dir = base_dir or Path.cwd()
    if roots is None:
        roots = [PACKAGE_DIR, base_dir]
    inherited: dict[str, tuple[list[str], list[Any]]] = {}
    if isinstance(raw, str):
        key = "extends" if _chain else "bindings"
        path, text = read_text_confined(raw, base_dir, roots, source, key)
        if path in _chain:
            raise ConfigError(f"{source}: extends: {raw!r} is already in the chain (a loop)")
        if len(_chain) >= MAX_EXTENDS:
            raise ConfigError(f"{source}: extends: chain longer than {MAX_EXTENDS} files (a loop?)")
        source = str(path)
        raw = parse_yaml(text, source)
        if isinstance(raw, dict) and "extends" in raw:
            base = raw["extends"]
            if not isinstance(base, str):
                raise ConfigError(
                    f"{source}: extends: expected a path to a bindings file, got {type(base).__name__}"
                )
            inherited = load_bindings(base, source, path.parent, roots, (*_chain, path)).actions
        raw = raw.get("bindings", raw) if isinstance(raw, dict) else raw
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{source}: bindings: expected a mapping of action name -> {{params, steps}}")
    actions = {}
    for name, b in raw.items():
        where = f"{source}: bindings.{name}"
        if not isinstance(b, dict) or set(b) - {"params", "steps"} or "steps" not in b:
            raise ConfigError(f"{where}: expected keys params (list of names) and steps (list of leaves)")
        params = b.get("params") or []
        if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
            raise ConfigError(f"{where}.params: expected a list of parameter names, got {params!r}")
        if not isinstance(b["steps"], list) or not b["steps"]:
            raise ConfigError(f"{where}.steps: expected a non-empty list of leaves")
        actions[name] = (params, b["steps"])
    return Bindings({**inherited, **actions}, source)


def step_label(step: PlanStep) -> str:
    return f"({step[0]} {' '.join(step[1])})".replace(" )", ")")


_PARAM = re.compile(r"\$\$|\$([A-Za-z_][A-Za-z0-9_]*)")


def _substitute(value: Any, env: dict[str, str], where: str) -> Any:
    """``value`` with each ``$name`` replaced by the action's argument, also inside a longer string
    (``"picked $item"``); ``$$`` is a literal ``$``."""
    if isinstance(value, str) and "$" in value:

        def one(m: re.Match) -> str:
            key = m.group(1)
            if key is None:
                return "$"
            if key not in env:
                raise ConfigError(
                    f"{where}: unknown parameter ${key} (the action has: {', '.join('$' + k for k in env)})"
                )
            return env[key]

        return _PARAM.sub(one, value)
    if isinstance(value, list):
        return [_substitute(v, env, where) for v in value]
    if isinstance(value, dict):
        return {k: _substitute(v, env, where) for k, v in value.items()}
    return value


def _type_ok(value: Any, hint: Any) -> bool | None:
    """Whether ``value`` fits the annotation ``hint``; None when the hint is not one we can check."""
    if hint is Any:
        return True
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        results = [_type_ok(value, h) for h in typing.get_args(hint)]
        return None if all(r is None for r in results) else any(r for r in results if r is not None)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if origin in (tuple, list) or hint in (tuple, list):
        return isinstance(value, (list, tuple))
    return None


def _check_types(factory: Any, kwargs: dict[str, Any], leaf_name: str, where: str) -> None:
    """ConfigError for a parameter whose value does not fit the leaf's annotation (``speed_m_s: fast``)."""
    target = factory.__init__ if inspect.isclass(factory) else factory
    try:
        hints = typing.get_type_hints(target)
    except Exception:  # annotations that do not resolve: nothing to check against
        return
    for key, value in kwargs.items():
        if key in hints and _type_ok(value, hints[key]) is False:
            expected = getattr(hints[key], "__name__", None) or str(hints[key]).replace("typing.", "")
            raise ConfigError(f"{where}: {leaf_name}: parameter {key!r} expects {expected}, got {value!r}")


def _make_leaf(leaf: Step, where: str, index: int) -> py_trees.behaviour.Behaviour:
    leaf_name = leaf.leaf
    try:
        factory = lookup(leaf_name)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    kwargs = dict(leaf.params)
    if "target" in kwargs:
        kwargs["target"] = parse_target(kwargs["target"], where)
    given = leaf.name
    sig = inspect.signature(factory)
    params = sig.parameters
    accepts_var = any(p.kind == p.VAR_KEYWORD for p in params.values())
    unknown = [k for k in kwargs if k not in params and not accepts_var]
    if unknown:
        allowed = [k for k in params if k not in ("self", "name")]
        raise ConfigError(
            f"{where}: {leaf_name}: unknown parameter {unknown[0]!r} (expected: {', '.join(allowed)})"
        )
    missing = [
        k
        for k, p in params.items()
        if k not in ("self", "name")
        and p.default is p.empty
        and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)
        and k not in kwargs
    ]
    if missing:
        raise ConfigError(f"{where}: {leaf_name}: missing parameter {missing[0]!r}")
    _check_types(factory, kwargs, leaf_name, where)
    name = f"{index}. {given}" if given else _default_name(leaf_name, kwargs, index)
    if not inspect.isclass(factory):  # a template expanding to steps
        steps = factory(**kwargs)
        if not isinstance(steps, list) or not all(isinstance(s, Step) for s in steps):
            raise ConfigError(
                f"{where}: {leaf_name}: the registered template returned {type(steps).__name__}, "
                "not a list of Step"
            )
        return py_trees.composites.Sequence(
            name, memory=True, children=[_make_leaf(s, where, i) for i, s in enumerate(steps, 1)]
        )
    node = factory(name=name, **kwargs)
    if not isinstance(node, py_trees.behaviour.Behaviour):
        raise ConfigError(
            f"{where}: {leaf_name}: the registered factory returned {type(node).__name__}, not a behaviour"
        )
    if isinstance(node, Reach) and node.target.watch is not None:
        return TargetGuard(node)
    return node


def _default_name(leaf: str, kwargs: dict[str, Any], index: int) -> str:
    bits = [str(kwargs[k]) for k in ("arm", "item", "drawer") if k in kwargs]
    if "target" in kwargs:
        bits.append(kwargs["target"].describe() + ("" if not kwargs["target"].offset.any() else " (above)"))
    if "width" in kwargs:
        bits.append("open" if kwargs["width"] > 0.04 else "close")
    return " ".join([f"{index}. {leaf}", *(b for b in bits if b)])


def _iter_steps(steps: list[Any], where: str) -> Iterator[Step]:
    """A binding's raw steps (``{Leaf: {params...}}`` each) as Steps; ``name:`` among the parameters names
    the node."""
    for i, s in enumerate(steps):
        if not isinstance(s, dict) or len(s) != 1:
            raise ConfigError(
                f"{where}.steps[{i}]: expected one leaf name mapped to its parameters, got {s!r}"
            )
        ((name, args),) = s.items()
        if args is None:
            args = {}
        if not isinstance(args, dict):
            raise ConfigError(f"{where}.steps[{i}].{name}: expected a mapping of parameters, got {args!r}")
        params = dict(args)
        yield Step(name, params, params.pop("name", None))


def _action_subtree(
    step: PlanStep, bindings: Bindings, domain: Domain | None
) -> py_trees.behaviour.Behaviour:
    name, args = step
    if name not in bindings.actions:
        raise ConfigError(
            f"{bindings.source}: bindings: no binding for plan action {name!r} (bound: {', '.join(sorted(bindings.actions))})"
        )
    params, steps = bindings.actions[name]
    where = f"{bindings.source}: bindings.{name}"
    if domain is not None:
        schema = domain.actions.get(name)
        if schema is None:
            raise ConfigError(f"{where}: action {name!r} is not in domain {domain.name!r}")
        if len(schema.params) != len(params):
            raise ConfigError(
                f"{where}.params: {len(params)} parameters, but the domain's {name} takes {len(schema.params)} "
                f"({' '.join(v for v, _ in schema.params)})"
            )
    if len(args) != len(params):
        raise ConfigError(
            f"{where}: plan step {step_label(step)} has {len(args)} arguments, the binding {len(params)}"
        )
    env = dict(zip(params, args))
    children = []
    for i, raw in enumerate(_iter_steps(steps, where)):
        at = f"{where}.steps[{i}]"
        leaf = Step(raw.leaf, _substitute(raw.params, env, at), _substitute(raw.name, env, at))
        children.append(_make_leaf(leaf, at, i + 1))
    return py_trees.composites.Sequence(step_label(step), memory=True, children=children)


def _tell_successors(
    plan: list[PlanStep], built: list[py_trees.behaviour.Behaviour], split, domain: Domain
) -> None:
    """Each leaf with a ``plan_successors(steps)`` method is told the later plan steps that need what its
    step makes true (the causal links, not the order of an arm or a shared space), each as ``(step,
    preconditions, add effects)`` grounded: OpenDrawer's pull opens the drawer as far as the items later
    put into it need."""
    after: dict[int, list] = {i: [] for i in range(len(plan))}
    for i, deps in split.all_deps.items():
        for d in deps:
            if not d.why.startswith(("arm ", "space ", "sequential")):
                pre, add, _, _, _ = grounded_step(domain, plan[i])
                after[d.before].append((plan[i], pre, add))
    for j, subtree in enumerate(built):
        for node in subtree.iterate():
            hook = getattr(node, "plan_successors", None)
            if callable(hook):
                hook(list(after[j]))


def compile_plan(
    plan: list[PlanStep],
    bindings: Bindings,
    domain: Domain | None,
    name: str = "plan",
    shared: SharedSpaces | None = None,
    order: str = "partial",
) -> py_trees.behaviour.Behaviour:
    """The plan as one tree: a Sequence(memory=True) of the action subtrees when one arm does it all (or
    without a domain to read causal links from); otherwise a Parallel of per-arm chains in which a step
    waits only on the steps it depends on (``vlinbt.tree_builder.partial_order``; ``shared``: the places two
    arms may not work in at once; ``order="sequential"``: each chain waits for the one before)."""
    for k, step in enumerate(plan):
        ok = (
            isinstance(step, (tuple, list))
            and len(step) == 2
            and isinstance(step[0], str)
            and isinstance(step[1], (list, tuple))
            and all(isinstance(a, str) for a in step[1])
        )
        if not ok:
            raise ConfigError(f"plan step {k + 1}: expected (action, [arguments...]) of names, got {step!r}")
        if (
            domain is not None
            and step[0] in domain.actions
            and len(step[1]) != len(domain.actions[step[0]].params)
        ):
            raise ConfigError(
                f"plan step {k + 1} {step_label((step[0], list(step[1])))}: {step[0]} takes "
                f"{len(domain.actions[step[0]].params)} arguments"
            )
    plan = [(s[0], list(s[1])) for s in plan]
    built = [_action_subtree(step, bindings, domain) for step in plan]  # validates every step first
    if not built:
        return py_trees.composites.Sequence(
            name, memory=True, children=[py_trees.behaviours.Success("nothing to do")]
        )
    if domain is None:
        return py_trees.composites.Sequence(name, memory=True, children=built)
    split = chain_steps(plan, domain, shared, order)
    _tell_successors(plan, built, split, domain)
    if len(split.chains) == 1:
        return py_trees.composites.Sequence(name, memory=True, children=built)
    chains = []
    for arm, steps in split.chains.items():
        children: list[py_trees.behaviour.Behaviour] = []
        for i in steps:
            if split.deps[i]:
                waits = [f"{step_label(plan[d.before])} [{d.why}]" for d in split.deps[i]]
                children.append(
                    AwaitSteps(
                        "wait for " + ", ".join(waits),
                        arm,
                        [built[d.before] for d in split.deps[i]],
                        [d.why for d in split.deps[i]],
                    )
                )
            children.append(built[i])
        chains.append(py_trees.composites.Sequence(f"{arm} arm", memory=True, children=children))
    arms = py_trees.composites.Parallel(
        " | ".join(split.chains),
        policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True),
        children=chains,
    )
    return py_trees.composites.Sequence(name, memory=True, children=[arms])

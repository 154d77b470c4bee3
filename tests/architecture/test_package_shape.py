"""The package's shape: no import circle between modules, no oversized module, typed ports on the run context."""

from __future__ import annotations

import ast
import typing
from pathlib import Path

import pytest

import vlinbt
from vlinbt import ports
from vlinbt.behaviours.context import RunContext

ROOT = Path(vlinbt.__file__).parent
MAX_LINES = 450
# data-like modules: tables of words or generated content, not code to read top to bottom
LONG_ALLOWED: frozenset[str] = frozenset()


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _type_checking_only(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """Every vlinbt module this file imports, at module level or inside functions; not the imports under
    ``if TYPE_CHECKING:`` (they never run)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = {id(n) for node in ast.walk(tree) if _type_checking_only(node) for n in ast.walk(node)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in modules)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module not in modules:
                continue
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                found.add(sub if sub in modules else node.module)
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), and modules importing themselves."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_circle_through_three_modules():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_a_module_that_imports_it_back():
    modules = _modules()
    graph = {name: _imports(path, modules) - {name} for name, path in modules.items()}
    # a package's __init__ re-exporting its own modules is not a circle of code
    for name in graph:
        graph[name] = {
            m for m in graph[name] if not (modules[name].name == "__init__.py" and m.startswith(name + "."))
        }
    assert _cycles(graph) == []


def test_no_module_is_longer_than_the_house_limit():
    long = {
        name: n
        for name, path in _modules().items()
        if name not in LONG_ALLOWED and (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert long == {}


def test_the_run_context_is_typed_with_ports_and_nothing_is_any():
    hints = typing.get_type_hints(RunContext)
    assert hints["robots"] is ports.RobotIO
    assert hints["perception"] is ports.PerceptionView
    assert hints["motion"] is ports.MotionPlanner
    assert not any(typing.Any in (h, *typing.get_args(h)) for h in hints.values()), hints


@pytest.mark.parametrize(
    "name, port",
    [("rl", ports.MotionPlanner), ("ik", ports.MotionPlanner), ("waypoints", ports.MotionPlanner)],
)
def test_every_registered_motion_planner_declares_the_port_members(name, port):
    from vlinbt.motion import MOTION_PLANNERS

    class Arms:
        names = ["left", "right"]

    planner = MOTION_PLANNERS[name](Arms(), None)
    assert isinstance(planner, port)
    assert isinstance(planner.closed_loop, bool) and planner.take_planning_time() == 0.0


def test_no_capability_probe_on_a_port():
    """``getattr(x, "member", default)`` on a port's object hides a missing member; ports declare them."""
    members = {
        m
        for p in (ports.RobotIO, ports.PerceptionView, ports.MotionPlanner, ports.TaskPlanner)
        for m in (*dir(p), *typing.get_type_hints(p))
        if not m.startswith("_")
    }
    probes = []
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in ("getattr", "hasattr")
                and len(node.args) >= 2
                and isinstance(node.args[1], ast.Constant)
                and node.args[1].value in members
            ):
                probes.append(f"{name}:{node.lineno} {ast.unparse(node)}")
    assert probes == []

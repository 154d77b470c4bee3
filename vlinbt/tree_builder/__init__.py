"""Plan + bindings (vlinbt/scenarios/bindings/*.yaml) -> py_trees tree, with compile-time checks and
per-arm chains ordered by the plan's causal links (partial-order execution)."""

from vlinbt.tree_builder.builder import Bindings, PlanStep, compile_plan, load_bindings
from vlinbt.tree_builder.partial_order import ORDERS, AwaitSteps, SharedSpaces, chain_steps
from vlinbt.tree_builder.tree import ControlTree

__all__ = [
    "ORDERS",
    "AwaitSteps",
    "Bindings",
    "ControlTree",
    "PlanStep",
    "SharedSpaces",
    "chain_steps",
    "compile_plan",
    "load_bindings",
]

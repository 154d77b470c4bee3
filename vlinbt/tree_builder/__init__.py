"""Plan + bindings (vlinbt/scenarios/bindings/*.yaml) -> py_trees tree, with compile-time checks and causal-link parallelism."""

from vlinbt.tree_builder.builder import Bindings, PlanStep, compile_plan, independent_groups, load_bindings
from vlinbt.tree_builder.tree import ControlTree

__all__ = ["Bindings", "ControlTree", "PlanStep", "compile_plan", "independent_groups", "load_bindings"]

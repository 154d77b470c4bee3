"""Binding parameters as a leaf author expects them: ``$param`` substituted inside strings too, values
checked against the leaf's annotations when the tree is compiled (not when the run crashes), even node
names, and a leaf that raises while the tree ticks reported as the run's failure reason."""

from __future__ import annotations

import py_trees
import pytest

from vlinbt.behaviours import VlinbtBehaviour, register
from vlinbt.errors import ConfigError
from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import DOMAINS_DIR, SCENARIOS_DIR, load_scenario
from vlinbt.tree_builder import compile_plan, load_bindings
from vlinbt.vlin.pddl_reader import read_domain

DOMAIN = read_domain((DOMAINS_DIR / "office.pddl").read_text())
PICK = [("pick", ["left", "mouse", "desk"])]


@register("Note")
class Note(VlinbtBehaviour):
    """A test leaf: succeeds at once, keeping a text it was given."""

    def __init__(self, name: str, text: str, times: int = 1) -> None:
        super().__init__(name)
        self.text, self.times = text, times

    def update(self) -> py_trees.common.Status:
        return py_trees.common.Status.SUCCESS


def _compile(steps):
    b = load_bindings({"pick": {"params": ["arm", "item", "surface"], "steps": steps}}, "custom.yaml")
    return compile_plan(PICK, b, DOMAIN)


def test_params_are_substituted_inside_strings_and_dollar_dollar_is_a_dollar():
    root = _compile([{"Note": {"text": "picked $item with $arm for $$5"}}])
    (leaf,) = [n for n in root.iterate() if isinstance(n, Note)]
    assert leaf.text == "picked mouse with left for $5"


def test_an_unknown_param_inside_a_string_names_it():
    with pytest.raises(ConfigError, match=r"unknown parameter \$colour"):
        _compile([{"Note": {"text": "a $colour mouse"}}])


@pytest.mark.parametrize(
    "step, needle",
    [
        ({"Wait": {"duration_s": "fast"}}, r"Wait: parameter 'duration_s' expects float, got 'fast'"),
        ({"Note": {"text": "x", "times": 2.5}}, r"Note: parameter 'times' expects int, got 2\.5"),
        ({"Gripper": {"arm": "$arm", "width": [0.08]}}, r"Gripper: parameter 'width' expects float"),
    ],
)
def test_a_parameter_of_the_wrong_type_fails_at_compile_time_naming_leaf_and_parameter(step, needle):
    with pytest.raises(ConfigError, match=r"bindings\.pick.*" + needle):
        _compile([step])


def test_node_names_are_numbered_evenly_without_trailing_space():
    root = _compile(
        [{"Note": {"text": "a"}}, {"Note": {"text": "b", "name": "custom"}}, {"Wait": {"duration_s": 0.1}}]
    )
    names = [n.name for n in root.iterate() if not n.children]
    assert names == ["1. Note", "2. custom", "3. Wait"]


@register("Explode")
class Explode(VlinbtBehaviour):
    """A test leaf with a bug: raises on its first update."""

    def update(self) -> py_trees.common.Status:
        raise ZeroDivisionError("the leaf divided by zero")


def test_a_leaf_that_raises_is_the_failure_reason_not_a_traceback(tmp_path):
    import yaml

    raw = yaml.safe_load((SCENARIOS_DIR / "find_mouse.yaml").read_text())
    raw["domain"] = str((DOMAINS_DIR / "office.pddl").resolve())
    office = yaml.safe_load((SCENARIOS_DIR / "bindings" / "office.yaml").read_text())
    bindings = office.get("bindings", office)
    bindings["open-drawer"] = {"params": ["arm", "drawer"], "steps": [{"Explode": {}}]}
    raw["bindings"] = bindings
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(raw))
    rep = Executor(load_scenario(path), RunOptions(motion="ik", telemetry=False)).run()
    assert not rep.success
    assert rep.failure.startswith("leaf-error: 1. Explode raised ZeroDivisionError: the leaf divided by zero")

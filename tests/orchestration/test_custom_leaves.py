"""The authoring API: a third-party leaf registers by decorator or entry point, a scenario's bindings use
it (extending the office bindings), and the tree compiles and runs it."""

from __future__ import annotations

import sys
from pathlib import Path

import py_trees
import pytest

import vlinbt.behaviours.registry as registry
from vlinbt.errors import ConfigError
from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import DOMAINS_DIR, SCENARIOS_DIR, load_scenario
from vlinbt.tree_builder import load_bindings

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "custom_leaf"


@pytest.fixture
def example_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    yield
    sys.modules.pop("vlinbt_examples.leaves", None)
    registry._REGISTRY.pop("Settle", None)


def test_entry_point_group_loads_a_third_party_leaf(tmp_path, monkeypatch, example_on_path):
    # a real distribution on sys.path whose metadata declares the entry point (what `pip install` writes)
    dist = tmp_path / "vlinbt_examples-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: vlinbt-examples\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text("[vlinbt.behaviours]\nsettle = vlinbt_examples.leaves\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    assert "Settle" not in registry._REGISTRY
    assert registry.lookup("Settle").__name__ == "Settle"


def test_bindings_extend_the_office_bindings_and_replace_one_action():
    b = load_bindings("bindings.yaml", "test", EXAMPLE)
    assert set(b.actions) >= {"open-drawer", "pick", "place", "put-in", "inspect"}
    steps = b.actions["put-in"][1]
    assert any("Settle" in s for s in steps)
    assert not any("Settle" in s for s in b.actions["pick"][1])


def test_custom_scenario_compiles_with_the_custom_leaf(example_on_path):
    sc = load_scenario(EXAMPLE / "put_remote_and_settle.yaml")
    ex = Executor(sc, RunOptions(telemetry=False))
    root = ex.compile_first_plan()
    names = [n.name for n in root.iterate()]
    assert any("Settle" in n for n in names)
    settle = next(n for n in root.iterate() if type(n).__name__ == "Settle")
    assert isinstance(settle, py_trees.behaviour.Behaviour) and settle.item == "remote"


def test_unknown_plugin_module_is_a_config_error(tmp_path):
    path = tmp_path / "s.yaml"
    text = (EXAMPLE / "put_remote_and_settle.yaml").read_text()
    text = text.replace("plugins: [vlinbt_examples.leaves]", "plugins: [no_such_leaves]")
    text = text.replace("domain: ../../vlinbt/domains/office.pddl", f"domain: {DOMAINS_DIR / 'office.pddl'}")
    text = text.replace("bindings: bindings.yaml", f"bindings: {SCENARIOS_DIR / 'bindings' / 'office.yaml'}")
    path.write_text(text)
    with pytest.raises(ConfigError, match="cannot import behaviour module 'no_such_leaves'"):
        Executor(load_scenario(path), RunOptions(telemetry=False))


def test_registering_two_leaves_under_one_name_is_refused():
    @registry.register("TwiceLeaf")
    class A(py_trees.behaviour.Behaviour):
        pass

    try:
        with pytest.raises(ConfigError, match="registered twice"):

            @registry.register("TwiceLeaf")
            class B(py_trees.behaviour.Behaviour):
                pass
    finally:
        registry._REGISTRY.pop("TwiceLeaf", None)


def test_settle_leaf_runs_in_a_real_world(example_on_path):
    from vlinbt.behaviours.context import RunContext
    from vlinbt.perception import Perception, PerceptionConfig
    from vlinbt.sim import World

    registry.import_module_leaves("vlinbt_examples.leaves")
    settle_cls = registry.lookup("Settle")
    sc = load_scenario("dynamic_pick_place", seed=0)
    world = World(sc.world)
    try:
        per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
        ctx = RunContext(
            robots=world.robots,
            perception=per,
            motion=None,
            clock=lambda: world.sim_time,
            tick=lambda: 0,
            control_dt=1 / 30,
        )
        leaf = settle_cls(name="settle", item="remote", still_s=0.3)
        leaf.setup(context=ctx)
        status = py_trees.common.Status.RUNNING
        while status == py_trees.common.Status.RUNNING and world.sim_time < 3.0:
            world.step(8)
            per.update(world.sim_time)
            leaf.tick_once()
            status = leaf.status
        assert status == py_trees.common.Status.SUCCESS
        assert 0.3 <= world.sim_time < 1.5
    finally:
        world.close()

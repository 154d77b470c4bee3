"""What docs/architecture.md promises a motion-planner author and an observer author: a planner registered
from a scenario's plugin module runs the arms under ``--motion NAME``, and an observer sees every step."""

from __future__ import annotations

import sys
import textwrap

import pytest
from scenario_copies import copy_scenario

from vlinbt.errors import ConfigError
from vlinbt.executor import Executor, RunOptions
from vlinbt.motion import MOTION_PLANNERS, register_motion_planner
from vlinbt.scenario import load_scenario

PLUGIN = textwrap.dedent(
    """
    from vlinbt.motion import IkServo, register_motion_planner

    class CountingServo(IkServo):
        calls = 0

        def act(self, arms, targets):
            CountingServo.calls += 1
            return super().act(arms, targets)

    register_motion_planner("counting_ik", lambda robots, checkpoint=None: CountingServo(robots))
    """
)


class CountingObserver:
    def __init__(self):
        self.trees, self.steps, self.ticks, self.last_step = 0, 0, 0, 0

    def on_tree(self, tree):
        self.trees += 1

    def on_step(self, tick, sim_time, frames):
        self.steps += 1
        self.last_step = tick

    def on_tick(self, tick, tick_start):
        self.ticks += 1


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    (tmp_path / "counting_motion.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    MOTION_PLANNERS.pop("counting_ik", None)
    sys.modules.pop("counting_motion", None)


def test_a_motion_planner_from_a_plugin_moves_the_arms_and_an_observer_sees_every_step(
    tmp_path, plugin_module
):
    path = copy_scenario(
        tmp_path, lambda raw: raw.update(plugins=["counting_motion"]), name="dynamic_pick_place"
    )
    observer = CountingObserver()
    rep = Executor(
        load_scenario(path, seed=0),
        RunOptions(seed=0, motion="counting_ik", telemetry=False, observers=[observer]),
    ).run()
    assert rep.success, rep.failure
    assert rep.motion == "counting_ik" and sys.modules["counting_motion"].CountingServo.calls > 0
    assert observer.steps == observer.last_step == rep.ticks
    assert 0 < observer.ticks < observer.steps  # waits (looking, settling) step without ticking the tree
    assert observer.trees == 1 + len(rep.replans)


def test_a_motion_planner_name_is_registered_once():
    with pytest.raises(ConfigError, match="'ik' is already registered"):
        register_motion_planner("ik", lambda robots, checkpoint=None: None)

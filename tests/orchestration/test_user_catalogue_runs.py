"""End to end with the user's own classes and instances: the worked example (a mug of the scenario's
catalogue onto a tray of it) run from a folder outside the checkout, and a mouse named by its scene name
moved while the other mouse stays. Real planner, policy, perception and PyBullet; the goal is checked on
ground truth."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scenario_copies import copy_scenario

import vlinbt.executor.loop as loop
from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import load_scenario, restrict_reach
from vlinbt.sim.world import World
from vlinbt.vlin.rule_based import ground_goal

pytestmark = pytest.mark.slow  # whole scenarios through the real stack

CHECKOUT = Path(__file__).resolve().parents[2]
EXAMPLE = CHECKOUT / "examples" / "own_object"


def run_example_outside(tmp_path: Path, scenario_file: str) -> dict:
    """``python -m vlinbt.run`` on a copy of the example folder in ``tmp_path`` (outside the checkout, run
    from there); its report."""
    folder = tmp_path / "own_object"
    shutil.copytree(EXAMPLE, folder)
    report = tmp_path / "report.json"
    done = subprocess.run(
        [sys.executable, "-m", "vlinbt.run", "--scenario", str(folder / scenario_file)]
        + ["--no-telemetry", "--report", str(report)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(CHECKOUT), "OMP_NUM_THREADS": "1"},
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return json.loads(report.read_text())


def test_the_own_object_example_runs_from_a_folder_outside_the_checkout(tmp_path):
    rep = run_example_outside(tmp_path, "scenario.yaml")
    assert rep["plan"] == ["(pick right mug desk)", "(place right mug tray)"] or rep["plan"][-1].endswith(
        "mug tray)"
    )
    (atom,) = rep["goal"]  # checked on ground truth by the evaluator
    assert atom["atom"] == "(on mug tray)" and atom["holds"] and atom["checked"]
    assert atom["measured"]["distance_xy_m"] < 0.05


def test_the_two_cabinet_example_puts_the_mug_on_the_tray_and_opens_the_second_cabinets_drawer(tmp_path):
    # a new item class (a cylinder), a new surface, two cabinets and an instruction naming them, from a folder
    # outside the checkout; each atom is checked on the simulator's ground truth
    rep = run_example_outside(tmp_path, "two_cabinets.yaml")
    assert any(step.endswith("supply_2)") and step.startswith("(open-drawer") for step in rep["final_plan"])
    atoms = {a["atom"]: a for a in rep["goal"]}
    assert set(atoms) == {"(on mug tray)", "(open supply_2)"}
    assert all(a["holds"] and a["checked"] for a in atoms.values())
    assert atoms["(on mug tray)"]["measured"]["distance_xy_m"] < 0.05
    assert atoms["(open supply_2)"]["measured"]["opening_m"] >= 0.10


def two_mice(tmp_path: Path, instruction: str) -> Path:
    def mutate(raw):
        raw["instruction"] = instruction
        raw["success"] = {"placed_on": ["mouse_a", "mouse_pad"]}
        raw["disturbances"] = []
        raw["scene"]["objects"] = {
            # mouse_a on the robot's right, in a colour of its own; mouse_b, graphite like its class, nearer
            "mouse_a": {"class": "mouse", "xy": [0.30, -0.22], "yaw": 0.3, "rgb": [0.1, 0.5, 0.5]},
            "mouse_b": {"class": "mouse", "xy": [0.36, 0.02], "yaw": -0.4},
            "mouse_pad": {"class": "mouse_pad", "xy": [0.26, 0.20]},
        }

    return copy_scenario(tmp_path, mutate, name="find_mouse")


def test_a_qualifier_still_picks_a_mouse_by_where_it_is_seen(tmp_path):
    sc = load_scenario(two_mice(tmp_path, "Put the left mouse on the mouse pad."))
    scene = restrict_reach(sc.initial_scene(), sc)
    assert ground_goal(sc.instruction, scene) == ["(on mouse_b mouse_pad)"]  # left is towards +y
    assert ground_goal("put mouse_a on the mouse pad", scene) == ["(on mouse_a mouse_pad)"]


def test_asked_to_move_mouse_a_the_robot_moves_mouse_a_and_not_mouse_b(tmp_path, monkeypatch):
    final: dict[str, np.ndarray] = {}

    class KeptWorld(World):
        def close(self):  # read the true poses before the world goes
            if self.bodies:
                gt = self.ground_truth()
                final.update({n: gt.pose(n)[0] for n in ("mouse_a", "mouse_b")})
            super().close()

    monkeypatch.setattr(loop, "World", KeptWorld)
    sc = load_scenario(two_mice(tmp_path, "Put mouse_a on the mouse pad."))
    rep = Executor(sc, RunOptions(telemetry=False)).run()
    assert rep.success, rep.failure
    assert [a["atom"] for a in rep.goal] == ["(on mouse_a mouse_pad)"] and rep.goal[0]["holds"]
    start_b = next(o.xy for o in sc.world.objects if o.name == "mouse_b")
    assert np.linalg.norm(final["mouse_b"][:2] - start_b) < 0.01  # mouse_b was left where it lay
    pad = next(o.xy for o in sc.world.objects if o.name == "mouse_pad")
    assert np.linalg.norm(final["mouse_a"][:2] - pad) < 0.05

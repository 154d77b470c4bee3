"""End to end through the real stack: VLIN + Fast Downward plan, py_trees tree, motion leaves on the
shipped policy, perception from rendered frames, PyBullet physics, Rerun recording read back."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vlinbt.executor import Executor, RunOptions
from vlinbt.motion import DEFAULT_MOTION
from vlinbt.scenario import load_scenario
from vlinbt.sim import Disturbance
from vlinbt.telemetry import read_recording

pytestmark = pytest.mark.slow  # whole scenarios through the real stack

# The motion planner the runs use: the default (what `python -m vlinbt.run` uses).
MOTION = os.environ.get("VLINBT_TEST_MOTION", DEFAULT_MOTION)
CHECKOUT = Path(__file__).resolve().parents[2]


def _seed_with_mouse_in(drawer: str) -> int:
    return next(s for s in range(20) if load_scenario("find_mouse", seed=s).hidden_in == drawer)


def test_find_mouse_searches_the_next_drawer_after_an_empty_one(tmp_path):
    seed = _seed_with_mouse_in("drawer_middle")
    rrd, report = tmp_path / "run.rrd", tmp_path / "report.json"
    rep = Executor(
        load_scenario("find_mouse", seed=seed), RunOptions(seed=seed, motion=MOTION, rrd=rrd, report=report)
    ).run()
    assert rep.success, rep.failure
    assert [r["reason"] for r in rep.replans] == ["not-found"]
    assert "drawer_left" in rep.replans[0]["text"]
    assert rep.plans[0][0] == "(open-drawer left drawer_left)"
    assert any("drawer_middle" in step for step in rep.plans[1])
    assert rep.final_pos_error_m is not None and rep.final_pos_error_m < 0.06
    data = json.loads(report.read_text())
    for key in (
        "scenario",
        "seed",
        "success",
        "sim_time_s",
        "wall_time_s",
        "ticks",
        "plan",
        "replans",
        "retargets",
        "collisions",
        "final_pos_error_m",
    ):
        assert key in data
    assert data["success"] is True and data["seed"] == seed

    rec = read_recording(rrd)
    replans = rec.events("replan")
    assert len(replans) == 1 and "not-found" in replans[0].text
    assert rec.document("pddl/plan") and "drawer_middle" in rec.document("pddl/plan")
    # the tree's per-tick statuses: the Inspect of the left drawer ran, then failed
    inspect_paths = [e for e in rec.entities() if e.startswith("/tree/status/") and "Inspect" in e]
    assert inspect_paths
    states = {s for p in inspect_paths for _, s in rec.status_changes(p.removeprefix("/tree/status/"))}
    assert {"RUNNING", "FAILURE", "SUCCESS"} <= states
    assert any(e.startswith("/cameras/overhead") or "overhead" in e for e in rec.entities())


def test_a_mouse_in_a_drawer_comes_out_with_it_and_lands_on_the_pad():
    """find_mouse seeds 4 and 10: the mouse used to slide 4 cm toward the back of its drawer as the drawer
    was pulled (the hand lunged at each joint command, jerking the drawer 30 times a second), ending under
    the cabinet's top. In seed 10 the lift then hit the top and the mouse was set down 2.2 cm off; in
    seed 4 the hand could not get down to it at all and the run failed. With joint commands followed at
    an even speed and the pull's acceleration capped, the mouse moves under 2 mm in its drawer while it is
    pulled (measured; then 0.7-1.6 cm toward the front as the drawer stops at its end), and both land
    within a centimetre of the pad's centre."""
    for seed in (4, 10):
        rep = Executor(
            load_scenario("find_mouse", seed=seed), RunOptions(seed=seed, motion=MOTION, telemetry=False)
        ).run()
        assert rep.success, (seed, rep.failure)
        assert rep.final_pos_error_m is not None and rep.final_pos_error_m < 0.01, seed


def test_dynamic_pick_place_retargets_without_replanning(tmp_path):
    rrd = tmp_path / "dyn.rrd"
    rep = Executor(
        load_scenario("dynamic_pick_place", seed=0), RunOptions(seed=0, motion=MOTION, rrd=rrd)
    ).run()
    assert rep.success, rep.failure
    assert rep.replans == []
    assert rep.retargets >= 2
    assert {r["object"] for r in rep.retarget_log} == {"remote", "box"}
    # the policy acted toward the new goal in the very tick whose camera frame showed the move
    acted = [r for r in rep.retarget_log if "first_action_tick" in r]
    assert acted and all(r["first_action_tick"] == r["frame_tick"] == r["tick"] for r in acted)
    rec = read_recording(rrd)
    assert len(rec.events("retarget")) == rep.retargets
    assert rec.events("result")
    # progress scalars: the right arm closes in on its goals, and the policy's time per call is logged
    dist = [v for _, v in rec.scalars("distance_to_goal/right")]
    # (sampled at 5 Hz: the last centimetres of an approach, a few ticks, may fall between two samples)
    assert len(dist) > 10 and min(dist) < 0.1 and max(dist) > 0.3
    assert dist[-1] < 0.5 * max(dist[-4:])  # the final approach is recorded closing in
    latency = [v for _, v in rec.scalars("policy_latency_ms")]
    assert latency and all(0.0 < v < 1000.0 for v in latency)


def test_injected_grasp_failure_gives_one_replan_then_success():
    sc = load_scenario("dynamic_pick_place", seed=2)
    # the remote slides away just as the fingers close on it
    sc.world.disturbances = [Disturbance("remote", when_near=0.02, delay_s=0.12, move_by=(-0.09, -0.07, 0.0))]
    rep = Executor(sc, RunOptions(seed=2, motion=MOTION, telemetry=False)).run()
    assert rep.success, rep.failure
    assert [r["reason"] for r in rep.replans] == ["grasp-failed"]


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "vlinbt.run", *args],
        capture_output=True,
        text=True,
        cwd=CHECKOUT,
        timeout=120,
    )


def test_cli_bad_scenario_exits_2_with_a_one_line_message(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ninstruction: go\ndomain: nowhere.pddl\nsuccess: {inside: [a, b]}\nscene: {}\n")
    out = _cli("--scenario", str(bad))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert str(bad) in out.stderr and "scene.arms" in out.stderr


def test_cli_print_tree_shows_the_compiled_first_plan(tmp_path):
    dot = tmp_path / "tree.dot"
    out = _cli("--scenario", "find_mouse", "--print-tree", "--dot", str(dot))
    assert out.returncode == 0, out.stderr
    assert "(open-drawer left drawer_left)" in out.stdout and "guard: mouse" in out.stdout
    assert dot.exists() and "digraph" in dot.read_text()


def test_cli_print_tree_shows_each_arms_chain_and_what_it_waits_for():
    out = _cli("--scenario", "stow_remote", "--print-tree")
    assert out.returncode == 0, out.stderr
    lines = [line.strip() for line in out.stdout.splitlines()]
    assert "{-} left arm" in lines and "{-} right arm" in lines
    # the left arm puts the remote in once the right arm has opened the drawer, which it closes after
    assert "--> wait for (open-drawer right drawer_middle) [open drawer_middle]" in lines
    assert "--> wait for (put-in left remote drawer_middle) [open drawer_middle]" in lines


def test_cli_instruction_with_unknown_word_fails_cleanly():
    out = _cli("--scenario", "find_mouse", "--instruction", "Juggle the flamingo.", "--no-telemetry")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and "flamingo" in out.stderr

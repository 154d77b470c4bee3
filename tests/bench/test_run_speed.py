"""``bench run-speed`` runs whole scenarios and reports their wall time, CPU time, real-time factor and
what each camera drew (the figures themselves are not judged here)."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from vlinbt.bench import SUBCOMMANDS, run_speed
from vlinbt.errors import ConfigError


def test_runs_are_parsed_as_scenario_and_seed():
    assert run_speed.parse_runs("find_mouse:1, dynamic_pick_place:0") == [
        ("find_mouse", 1),
        ("dynamic_pick_place", 0),
    ]
    assert SUBCOMMANDS["run-speed"] == "run_speed"


@pytest.mark.parametrize("bad", ["find_mouse", "find_mouse:", ":1", "find_mouse:one"])
def test_a_run_without_a_seed_is_refused_by_name(bad):
    with pytest.raises(ConfigError, match="--runs"):
        run_speed.parse_runs(bad)


@pytest.mark.slow
def test_a_recorded_run_reports_times_and_camera_counts():
    out = run_speed.run(argparse.Namespace(runs="dynamic_pick_place:0", no_telemetry=False, motion="line"))
    (row,) = out["runs"]
    assert out["telemetry"] is True and out["motion"] == "line"
    assert row["success"] is True
    assert row["sim_s"] > 1.0 and row["wall_s"] > 0 and row["cpu_s"] > 0
    assert row["real_time_factor"] == pytest.approx(row["sim_s"] / row["wall_s"], rel=0.02)
    assert row["recording_mb"] > 0
    assert set(row["cameras"]) == {"overhead", "wrist_left", "wrist_right"}
    over = row["cameras"]["overhead"]
    frames = over["rendered"] + over["patched"] + over["reused"]
    # the overhead camera runs at 10 Hz for the whole run
    assert frames == pytest.approx(10 * row["sim_s"], abs=3)
    assert over["rendered"] >= 1 and over["render_ms_total"] > 0
    for name in ("wrist_left", "wrist_right"):  # 5 Hz, each due frame drawn or skipped (nothing to show)
        w = row["cameras"][name]
        assert w["rendered"] + w["patched"] + w["reused"] + w["skipped"] == pytest.approx(
            5 * row["sim_s"], abs=3
        )
    # by default every due wrist frame is drawn (or copied), none skipped
    assert out["wrist_on_demand"] is False and out["wrist_overlap_contact"] is True
    assert all(row["cameras"][n]["skipped"] == 0 for n in ("wrist_left", "wrist_right"))


def test_the_line_planner_runs_without_torch():
    # a fresh interpreter: torch, once imported by another test, stays in sys.modules
    code = (
        "import sys; from vlinbt.motion import make_motion_planner; "
        "planner = make_motion_planner('line', None); "
        "print(type(planner).__name__, 'torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["LinePolicy", "False"]


def test_renderers_are_parsed_and_an_unknown_one_is_refused_by_name():
    assert run_speed.parse_renderers(None) == [None]
    assert run_speed.parse_renderers("tiny, egl") == ["tiny", "egl"]
    with pytest.raises(ConfigError, match="--renderers: unknown renderer 'gl'"):
        run_speed.parse_renderers("tiny,gl")


@pytest.mark.slow
def test_a_run_under_each_renderer_reaches_the_same_result():
    from vlinbt.sim.renderer import egl_works

    works, why = egl_works()
    if not works:
        pytest.skip(f"no EGL renderer here: {why}")
    out = run_speed.run(
        argparse.Namespace(
            runs="dynamic_pick_place:0", no_telemetry=True, motion="line", renderers="tiny,egl"
        )
    )
    tiny, egl = out["runs"]
    assert (tiny["renderer"], egl["renderer"]) == ("tiny", "egl")
    assert set(out["by_renderer"]) == {"tiny", "egl"}
    assert tiny["success"] and egl["success"]
    assert abs(tiny["ticks"] - egl["ticks"]) <= 3
    assert egl["cameras"]["overhead"]["patched"] == 0  # the plugin draws whole frames

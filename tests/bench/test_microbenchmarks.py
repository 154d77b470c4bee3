"""The microbenchmark harnesses run and report what they promise (the figures themselves are not judged
here: speed targets live in the benchmarks, not in unit tests)."""

from __future__ import annotations

import argparse

import pytest

from vlinbt.bench import all as bench_all
from vlinbt.bench import ticks


@pytest.mark.slow
def test_ticks_bench_compares_vlinbt_with_bare_py_trees_on_the_same_tree():
    out = ticks.run(argparse.Namespace(ticks=50, repeats=1, scenario="find_mouse"))
    for key in ("bare_py_trees_us", "vlinbt_us", "vlinbt_telemetry_us", "ratio", "ratio_telemetry"):
        assert out[key] > 0
    # the ratios come from unrounded medians, the microseconds beside them are rounded to 0.01
    assert out["ratio"] == pytest.approx(out["vlinbt_us"] / out["bare_py_trees_us"], rel=2e-3, abs=0.01)
    assert out["tree_nodes"] > 20
    # with telemetry, a window is one flush period of a file recording and ends with its send
    from vlinbt.telemetry.recorder import FILE_FLUSH_EVERY

    assert out["ticks_with_telemetry"] == max(50, FILE_FLUSH_EVERY)
    # timed at the first leaf and at a guarded Reach reached with real physics; the headline is the costlier
    cursors = out["cursors"]
    assert set(cursors) == {"first leaf", "guarded reach"}
    assert cursors["first leaf"]["leaf"].startswith("1. Gripper")
    assert cursors["guarded reach"]["leaf"].endswith(("above handle", "at handle"))
    assert out["headline_cursor"] in {c["leaf"] for c in cursors.values()}
    assert out["vlinbt_telemetry_us"] == max(c["vlinbt_telemetry_us"] for c in cursors.values())
    for c in cursors.values():
        assert c["with_robot_io_us"] > 0 and c["with_robot_io_telemetry_us"] > 0
        # py_trees' tick generator alone, timed (which of two timings is lower is the bench's to report,
        # not a unit test's: under load the two medians cross)
        assert c["bare_root_tick_us"] > 0
        assert c["ratio_to_root_tick"] == pytest.approx(
            c["vlinbt_us"] / c["bare_root_tick_us"], rel=2e-3, abs=0.01
        )


def test_bare_copy_keeps_the_structure():
    import py_trees

    from vlinbt.executor import Executor, RunOptions
    from vlinbt.scenario import load_scenario

    tree = Executor(load_scenario("find_mouse"), RunOptions(telemetry=False)).compile_first_plan()
    bare = ticks.bare_copy(tree)
    assert [n.name for n in tree.iterate()] == [n.name for n in bare.iterate()]
    assert all(
        isinstance(n, py_trees.behaviours.Running)
        for n in bare.iterate()
        if not n.children and not isinstance(n, py_trees.decorators.Decorator)
    )


def test_readme_section_is_generated_between_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n## Performance\n\n<!-- bench:start -->\nold\n<!-- bench:end -->\n\nafter\n")
    out = {
        "generated_utc": "now",
        "results": {
            "ticks": {"vlinbt_us": 60.0, "ratio": 2.0, "vlinbt_telemetry_us": 90.0, "ratio_telemetry": 3.0}
        },
        "errors": {"plan": "Boom: x"},
    }
    bench_all._write_readme(readme, bench_all.render_markdown(out))
    text = readme.read_text()
    assert "old" not in text and "60 µs (2.00×)" in text and "plan | failed: Boom: x" in text
    assert text.endswith("after\n")

"""What a person sees when a real run's recording is opened: the default blueprint read back from the file
beside the data it shows (one document per view, one unit per plot, RGB and depth apart, the tree laid
out in a readable box with short labels, a failure that stays red in its lane)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import rerun.blueprint as rrb

from vlinbt.executor import Executor, RunOptions
from vlinbt.scenario import load_scenario
from vlinbt.telemetry import read_recording
from vlinbt.telemetry.blueprint import METRIC_UNITS
from vlinbt.telemetry.tree_view import COLUMN_W, INDENT, LABEL_MAX, ROW_H, sanitise

pytestmark = pytest.mark.slow  # records a whole run


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """find_mouse with the mouse in the middle drawer: plan, an empty left drawer (the Inspect leaf
    fails), replan, success. The real executor, perception, policy and telemetry."""
    seed = next(s for s in range(20) if load_scenario("find_mouse", seed=s).hidden_in == "drawer_middle")
    rrd = tmp_path_factory.mktemp("viewer") / "run.rrd"
    report = Executor(load_scenario("find_mouse", seed=seed), RunOptions(seed=seed, rrd=rrd)).run()
    assert report.success, report.failure
    return report, read_recording(rrd)


def _carrying(rec, component: str) -> set[str]:
    return {
        e for e, rows in rec.rows_by_entity.items() if any(r.data.get(component) is not None for r in rows)
    }


def test_each_text_document_has_a_view_of_its_own_and_the_plan_comes_first(run):
    _, rec = run
    documents = _carrying(rec, "TextDocument:text")
    assert {"/documents/pddl/plan", "/documents/pddl/problem"} <= documents
    views = rec.blueprint_views("TextDocument")
    shown = [{d for d in documents if v.shows(d)} for v in views]
    assert all(len(s) == 1 for s in shown), shown  # a text view draws one document, else an error
    assert set().union(*shown) == documents
    # the views share a tab container whose first and active tab is the plan
    ids = [v.id.removeprefix("/") for v in views]
    (tabs,) = [c for c in rec.blueprint.values() if set(ids) <= set(c.get("ContainerBlueprint:contents", []))]
    plan = next(v.id.removeprefix("/") for v, s in zip(views, shown) if s == {"/documents/pddl/plan"})
    assert tabs["ContainerBlueprint:contents"][0] == plan
    assert tabs["ContainerBlueprint:active_tab"] == [plan]


def test_every_series_is_plotted_once_beside_series_of_its_own_unit(run):
    report, rec = run
    series = {e for e in _carrying(rec, "Scalars:scalars") if e.startswith("/metrics/")}
    assert {"/metrics/tick_ms", "/metrics/replans", "/metrics/distance_to_goal/left"} <= series
    plots = {v.name: {s for s in series if v.shows(s)} for v in rec.blueprint_views("TimeSeries")}
    assert sorted(plots) == sorted(name for name, _ in METRIC_UNITS)
    assert sorted(s for shown in plots.values() for s in shown) == sorted(series)  # each exactly once
    values = {s: np.array([v for _, v in rec.scalars(s.removeprefix("/metrics/"))]) for s in series}
    for name, shown in plots.items():
        if name.endswith("(ms)"):
            assert all(s.endswith("_ms") for s in shown)
        elif name.endswith("(m)"):  # distances of a hand to its goal on a desk: metres, under 2
            assert all(values[s].min() >= 0.0 and values[s].max() < 2.0 for s in shown)
        else:  # counts
            assert all(np.array_equal(values[s], np.round(values[s])) for s in shown)
    assert max(values["/metrics/replans"]) == len(report.replans) == 1
    assert max(values["/metrics/tick_ms"]) > 2.0  # the scale that flattened everything else


def test_cameras_show_rgb_and_depth_in_views_of_their_own_and_not_in_3d(run):
    _, rec = run
    images = {e for e in rec.entities() if e.startswith("/world/cameras/") and e.endswith(("/rgb", "/depth"))}
    cameras = {e.rsplit("/", 1)[0] for e in images}
    assert {"/world/cameras/overhead", "/world/cameras/wrist_left"} <= cameras
    kinds = {}
    for view in rec.blueprint_views("2D"):
        shown = {e for e in images if view.shows(e)}
        assert len(shown) == 1, (view.name, shown)  # one image a view: no colour map over the picture
        kinds[shown.pop()] = view.name
    assert set(kinds) == images
    (scene,) = rec.blueprint_views("3D")
    assert not any(scene.shows(e) for e in images)
    assert scene.shows("/world/robots/left/panda") and scene.shows("/world/objects/estimated")


def test_scene_opens_on_the_desk_and_both_arms_with_side_panels_collapsed(run):
    _, rec = run
    (scene,) = rec.blueprint_views("3D")
    eye = scene.properties["EyeControls3D"]
    position, target = (
        np.array(eye["EyeControls3D:position"][0]),
        np.array(eye["EyeControls3D:look_target"][0]),
    )
    bases = np.array([[0.0, 0.35, 0.0], [0.0, -0.35, 0.0]])  # find_mouse's arms
    assert np.linalg.norm(position - target) < 2.0  # close enough that the arms fill the view
    assert abs(target[1]) < 0.1 and 0.0 < target[0] < 0.8  # between the arms, over the desk
    assert all(np.linalg.norm(b - position) < 2.0 for b in bases)
    collapsed = rrb.components.PanelState.Collapsed.value
    for panel in ("/blueprint_panel", "/selection_panel"):
        assert rec.blueprint[panel]["PanelBlueprint:state"] == [collapsed]


def test_tree_graph_is_laid_out_compactly_with_short_labels_and_no_forces(run):
    _, rec = run
    (graph,) = rec.blueprint_views("Graph")
    for force in ("ForceLink", "ForceManyBody", "ForcePosition", "ForceCollisionRadius", "ForceCenter"):
        assert graph.properties[force][f"{force}:enabled"] == [False]
    structures = rec.rows("tree/graph", "GraphNodes:positions")
    assert len(structures) == 2  # the first plan's tree and the replanned one
    for row in structures:
        ids, labels = row.data["GraphNodes:node_ids"], row.data["GraphNodes:labels"]
        pos = np.array(row.data["GraphNodes:positions"])
        assert len(ids) > 30 and all(re.fullmatch(r"vlinbt(/[\w.\-]+)*", i) for i in ids)  # full paths
        width, height = np.ptp(pos, axis=0)
        # the layout of the same tree in columns of leaves used to be 3,748 x 583
        assert width <= 1400 and height <= 800 and width / max(height, 1.0) < 3.0
        names = [label.split("\n")[0] for label in labels]
        assert all(len(n) <= LABEL_MAX for n in names) and not any(re.match(r"\d+\. ", n) for n in names)
        # no two labels on top of each other: a row apart, or side by side (7 units a character)
        for i in range(len(ids)):
            for j in range(i + 1, len(ids)):
                dx, dy = abs(pos[i] - pos[j])
                room = 3.5 * (len(names[i]) + len(names[j]))
                assert dy >= ROW_H - 1e-3 or dx >= room, (names[i], names[j])


def _node_paths(rec, tick: int) -> list[str]:
    return rec.latest("tree/graph", "GraphNodes:node_ids", tick)


def test_a_failed_leaf_stays_red_in_its_lane_after_the_replan_removes_it(run):
    report, rec = run
    replan_tick = report.replans[0]["tick"]
    first_tree = _node_paths(rec, replan_tick - 1)
    (inspect,) = [p for p in first_tree if p.rsplit("/", 1)[-1].startswith("1._Inspect")]
    changes = rec.status_changes(inspect)
    assert changes[-1] == (replan_tick, "FAILURE")
    # the bar names its node too
    config = rec.rows(rec.lane(inspect), "StateConfiguration:labels")[0].data
    labels = dict(zip(config["StateConfiguration:values"], config["StateConfiguration:labels"]))
    assert labels["FAILURE"].startswith("Inspect mouse drawer") and labels["FAILURE"].endswith("FAILURE")
    for tick in (replan_tick, replan_tick + 30, report.ticks - 1):
        assert rec.status_at(inspect, tick) == "FAILURE"
    # a lane of the same plan that succeeded ends when the replan removes its node
    opened = [p for p in first_tree if p.startswith("vlinbt/plan_1/") and p.endswith("._grip_handle")]
    assert opened and rec.status_at(opened[0], replan_tick - 1) == "SUCCESS"
    assert rec.status_at(opened[0], replan_tick + 1) is None


def test_status_lanes_are_titled_with_their_node_names_in_tree_order(run):
    _, rec = run
    lanes = [e for e in rec.entities() if e.startswith("/tree/status/")]
    # the viewer titles a lane with its entity path: /tree/status/<n>_<the node's short label>
    first_tree = rec.rows("tree/graph", "GraphNodes:node_ids")[0].data
    paths, labels = first_tree["GraphNodes:node_ids"], first_tree["GraphNodes:labels"]
    titles = [rec.lane(p).removeprefix("/tree/status/") for p in paths]
    assert titles == [f"{i}_{sanitise(label.split(chr(10))[0])}" for i, label in enumerate(labels, 1)]
    assert "1_vlinbt" in titles[0] and any(t.endswith("_Inspect_mouse_drawer_le") for t in titles)
    # short enough for the pane: about 6 px a character of its 11 px font, the pane 500 px or more
    assert max(len(e) for e in lanes) <= len("/tree/status/") + 3 + LABEL_MAX
    (view,) = rec.blueprint_views("StateTimeline")
    assert all(view.shows(e) for e in lanes)


def test_the_roots_failure_stays_visible_while_it_runs_again_after_the_replan(run):
    report, rec = run
    replan_tick = report.replans[0]["tick"]
    rows = rec.lane_states("vlinbt")
    assert (replan_tick, ["FAILURE"]) in rows
    # the root is ticked again at once: its FAILURE is one tick wide, so the lane's second instance
    # says FAILED from the next tick until the root succeeds
    failed = [
        t
        for t in range(report.ticks)
        if "FAILED" in (rec.latest(rec.lane("vlinbt"), "StateChange:state", t) or [])
    ]
    assert failed[0] == replan_tick + 1 and len(failed) > 30
    assert failed == list(range(failed[0], failed[-1] + 1))
    assert rec.status_at("vlinbt", report.ticks - 1) == "SUCCESS"
    assert "FAILED" not in rec.latest(rec.lane("vlinbt"), "StateChange:state", report.ticks - 1)


def test_the_tree_graph_opens_on_the_branch_that_runs_first(run):
    _, rec = run
    (graph,) = rec.blueprint_views("Graph")
    (bounds,) = graph.properties["VisualBounds2D"]["VisualBounds2D:range"]
    (x0, x1), (y0, y1) = bounds["x_range"], bounds["y_range"]
    first = rec.rows("tree/graph", "GraphNodes:positions")[0].data
    pos = dict(zip(first["GraphNodes:node_ids"], map(np.array, first["GraphNodes:positions"])))
    inside = {p for p, (x, y) in pos.items() if x0 <= x <= x1 and y0 <= y <= y1}
    # the root, the leaves that run first (parking the arms) and the first action with all its leaves
    first_action = next(p for p in pos if p.startswith("vlinbt/plan_1/") and p.count("/") == 2)
    assert {"vlinbt", "vlinbt/park_arms/park_left", first_action} <= inside
    assert all(p in inside for p in pos if p.startswith(first_action + "/"))
    # readable: at most three columns wide, so a label keeps most of its size in a 700 px pane
    assert x1 - x0 <= 3 * COLUMN_W + 2 * INDENT + 1e-3 and len(inside) < len(pos)


def test_trajectories_grow_over_the_run_instead_of_appearing_at_its_end(run):
    report, rec = run
    for arm in ("left", "right"):
        rows = rec.rows(f"world/trajectories/{arm}", "LineStrips3D:strips")
        ticks = [r.tick for r in rows]
        assert len(rows) >= 5 and ticks == sorted(ticks), ticks  # a row a second while the hand moves
        assert ticks[0] < report.ticks // 4  # not only once the batch went out at the end
        lengths = [len(r.data["LineStrips3D:strips"][0]) for r in rows]
        assert lengths == sorted(lengths) and lengths[0] < lengths[-1]  # the path so far, each time
        rows_sim = [r.times.get("sim_time") for r in rows]
        assert all(t is not None for t in rows_sim)  # scrubbing on sim_time shows it too


def test_the_desk_and_cabinet_stand_in_the_scene_and_the_opened_drawers_slide_out(run):
    _, rec = run
    desk = rec.rows("world/furniture/desk", "Boxes3D:half_sizes")
    cabinet = rec.rows("world/furniture/cabinet", "Boxes3D:half_sizes")
    assert len(desk) == len(cabinet) == 1 and desk[0].static and cabinet[0].static
    (top,) = np.array(desk[0].data["Boxes3D:centers"]) + np.array(desk[0].data["Boxes3D:half_sizes"])
    assert abs(top[2]) < 1e-6  # the desk's top face is the floor plane the objects stand on
    drawers = rec.rows("world/furniture/drawers", "Boxes3D:centers")
    fronts = [np.array(r.data["Boxes3D:centers"])[:, 0] for r in drawers]
    assert len(fronts) > 2 and all(len(f) == 3 for f in fronts)
    # the left and the middle drawer were pulled open (toward -x) at some point of the run, the right never
    pulled = fronts[0] - np.min(fronts, axis=0)
    assert pulled[0] > 0.1 and pulled[1] > 0.1 and pulled[2] < 0.005

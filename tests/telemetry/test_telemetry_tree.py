"""The tree, events, documents and scalars as they read back from a real .rrd file."""

from __future__ import annotations

import os

import py_trees
import pytest
from conftest import FinishAfter, mission_tree

from vlinbt.errors import ConfigError
from vlinbt.outputs import MASK, refresh_secrets
from vlinbt.telemetry import (
    STATUS_COLORS,
    Telemetry,
    TreeView,
    default_rrd_path,
    read_recording,
    verify_recording,
)
from vlinbt.telemetry.tree_status import FAILED_AGAIN
from vlinbt.telemetry.tree_view import LABEL_MAX, short_label

Status = py_trees.common.Status


def _run(tree, tele, ticks: int) -> None:
    for t in range(ticks):
        tele.set_time(t, t / 30.0)
        tree.tick()


def _recorded(tmp_path, tree, ticks: int, **options):
    """``ticks`` ticks of ``tree`` with telemetry made with ``options``, read back."""
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, **options)
    tele.attach(tree)
    _run(tree, tele, ticks)
    tele.close()
    return read_recording(rrd)


def _label(rec, node: str, tick: int) -> str:
    """A node's label in the graph at ``tick``: its name, and its feedback under it."""
    ids = rec.latest("tree/graph", "GraphNodes:node_ids", tick)
    return dict(zip(ids, rec.latest("tree/graph", "GraphNodes:labels", tick)))[node]


def test_node_statuses_read_back_per_tick(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd)
    tele.attach(tree)
    _run(tree, tele, 5)
    tele.close()

    rec = read_recording(rrd)
    assert rec.status_at("mission/fetch/reach_cup", 0) == "INVALID"
    assert rec.status_at("mission/fetch/reach_cup", 1) == "RUNNING"
    assert rec.status_at("mission/fetch/reach_cup", 2) == "RUNNING"
    assert rec.status_at("mission/fetch/reach_cup", 3) == "SUCCESS"
    assert rec.status_at("mission/fetch/look_in_drawer", 1) == "FAILURE"
    assert rec.status_at("mission/grasp", 2) == "INVALID"
    assert rec.status_at("mission/grasp", 3) == "RUNNING"
    assert rec.status_at("mission", 3) == "RUNNING"
    assert rec.status_at("mission", 4) == "SUCCESS"
    # Logged on change only: one row per transition, not one per tick.
    assert rec.status_changes("mission/fetch/reach_cup") == [(0, "INVALID"), (1, "RUNNING"), (3, "SUCCESS")]
    # py_trees resets the failed first choice of a memory selector to INVALID on the next tick without
    # running it; its lane stays red.
    assert rec.status_changes("mission/fetch/look_in_drawer") == [
        (0, "INVALID"),
        (0, "RUNNING"),
        (1, "FAILURE"),
    ]
    assert rec.status_at("mission/fetch/look_in_drawer", 4) == "FAILURE"
    # Ticks and sim time are both timelines of the lane rows.
    row = rec.rows(rec.lane("mission/grasp"), "StateChange:state")[-1]
    assert row.times["tick"] == 4 and row.times["sim_time"] == pytest.approx(4 / 30.0)


def _parallel_tree() -> py_trees.behaviour.Behaviour:
    """Nodes whose status changes while the same nodes tick: a parallel's children finishing at their
    own pace (and started again), a child whose failure a decorator turns into RUNNING, an inverter."""
    both = py_trees.composites.Parallel(
        "both",
        policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False),
        children=[FinishAfter("left", 3), FinishAfter("right", 5)],
    )
    retry = py_trees.decorators.FailureIsRunning("keep trying", child=FinishAfter("retry", 2, Status.FAILURE))
    flip = py_trees.decorators.Inverter("flip", child=FinishAfter("check", 4, Status.FAILURE))
    ticked = py_trees.composites.Sequence("checked", memory=False, children=[flip, retry])
    return py_trees.composites.Sequence("mission", memory=False, children=[both, ticked])


@pytest.mark.parametrize(
    "shape", ["reactive, 1-tick moves", "reactive, 4-tick moves", "memory", "parallel, decorators"]
)
def test_lanes_from_the_ticked_nodes_hold_every_change_a_full_scan_sees(tmp_path, shape):
    """ControlTree tells telemetry which nodes a tick visited, and telemetry skips reading every node's
    status when those ended as last time (reading only the nodes whose status their parent does not
    fix): the lanes must still hold every change, at its tick."""
    from vlinbt.telemetry.cost import build_mission_tree
    from vlinbt.tree_builder import ControlTree

    if shape == "memory":  # a memory selector resets its failed first choice a tick after it failed
        tree = ControlTree(mission_tree().root)
    elif shape == "parallel, decorators":
        tree = ControlTree(_parallel_tree())
    else:  # reactive subtasks (guards re-ticked, selectors pre-empting, leaves stopped) run through twice
        tree = ControlTree(build_mission_tree(subtasks=4, move_ticks=1 if "1-tick" in shape else 4).root)
    view = TreeView.of(tree.root)
    rrd = tmp_path / "ticked.rrd"
    tele = Telemetry(rrd_path=rrd)
    tele.attach(tree)
    expected = {p: [(0, "INVALID")] for p in view.paths}
    for t in range(120):
        tele.set_time(t, t / 30.0)
        tree.tick()
        for node, path in zip(view.nodes, view.paths):
            shown, status = expected[path][-1][1], node.status.name
            # a lane keeps FAILURE when its node is reset without running
            if shown != status and (shown, status) != ("FAILURE", "INVALID"):
                expected[path].append((t, status))
    tele.close()
    assert tree.ticked is not None
    rec = read_recording(rrd)
    assert sum(len(v) for v in expected.values()) > (10 if shape == "memory" else 100)
    for path in view.paths:
        assert rec.status_changes(path) == expected[path], path


def test_status_lanes_are_configured_with_status_colours_and_the_node_name(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    with Telemetry(rrd_path=rrd) as tele:
        tele.attach(tree)
        _run(tree, tele, 1)
    rec = read_recording(rrd)
    config = rec.rows(rec.lane("mission/grasp"), "StateConfiguration:values")
    assert config and config[0].static
    values = config[0].data["StateConfiguration:values"]
    colors = dict(zip(values, config[0].data["StateConfiguration:colors"]))
    assert colors.pop(FAILED_AGAIN) == 0xB71C1CFF  # dark red: failed earlier, running again
    assert colors == STATUS_COLORS
    # the bar of a state says whose lane it is
    labels = dict(zip(values, config[0].data["StateConfiguration:labels"]))
    assert labels["RUNNING"] == "grasp \u00b7 RUNNING" and labels["FAILURE"] == "grasp \u00b7 FAILURE"


def test_lanes_are_titled_with_node_names_numbered_in_tree_order(tmp_path, tree):
    rec = _recorded(tmp_path, tree, 2)
    lanes = [e for e in rec.entities() if e.startswith("/tree/status/")]

    # the viewer titles a lane with its entity path: the node's short name, numbered in pre-order
    def pre_order(node):
        return [node.name] + [n for c in node.children for n in pre_order(c)]

    order = pre_order(tree.root)
    titles = sorted(lanes, key=lambda e: int(e.rsplit("/", 1)[1].split("_", 1)[0]))
    assert [t.rsplit("/", 1)[1].split("_", 1)[1] for t in titles] == [n.replace(" ", "_") for n in order]
    assert all(len(t) <= len("/tree/status/") + 3 + LABEL_MAX for t in lanes)
    assert (
        rec.lane("mission/fetch/reach_cup") == "/tree/status/4_reach_cup"
    )  # mission, fetch, look_in_drawer, reach_cup


def test_a_node_that_fails_and_runs_again_keeps_a_failed_lane_until_it_succeeds(tmp_path):
    class Script(py_trees.behaviour.Behaviour):
        def __init__(self, name, statuses):
            super().__init__(name)
            self.statuses = list(statuses)

        def update(self):
            return self.statuses.pop(0) if self.statuses else Status.SUCCESS

    S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING
    root = Script("task", [R, F, R, R, R, S])  # fails at tick 1, ticked again at tick 2
    rec = _recorded(tmp_path, py_trees.trees.BehaviourTree(root), 7)
    rows = rec.lane_states("task")
    assert rows[:3] == [(0, ["INVALID"]), (0, ["RUNNING"]), (1, ["FAILURE"])]
    assert rows[3:] == [(2, ["RUNNING", FAILED_AGAIN]), (5, ["SUCCESS"])]
    failed_ticks = [
        t for t in range(7) if FAILED_AGAIN in (rec.latest(rec.lane("task"), "StateChange:state", t))
    ]
    assert failed_ticks == [2, 3, 4]  # visible over the ticks of the retry, not one tick wide


def test_graph_has_directed_edges_layout_and_status_colours(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, graph_every=1)
    tele.attach(tree)
    _run(tree, tele, 5)
    tele.close()

    rec = read_recording(rrd)
    ids = rec.latest("tree/graph", "GraphNodes:node_ids", 4)
    assert ids == [
        "mission",
        "mission/fetch",
        "mission/fetch/look_in_drawer",
        "mission/fetch/reach_cup",
        "mission/grasp",
    ]
    edges = rec.latest("tree/graph", "GraphEdges:edges", 4)
    assert sorted(tuple(e.values()) if isinstance(e, dict) else tuple(e) for e in edges) == sorted(
        [
            ("mission", "mission/fetch"),
            ("mission", "mission/grasp"),
            ("mission/fetch", "mission/fetch/look_in_drawer"),
            ("mission/fetch", "mission/fetch/reach_cup"),
        ]
    )
    assert rec.latest("tree/graph", "GraphEdges:graph_type", 4) == [2]  # 1 undirected, 2 directed
    positions = rec.latest("tree/graph", "GraphNodes:positions", 4)
    by_id = dict(zip(ids, positions))
    assert by_id["mission"][1] < by_id["mission/fetch"][1] < by_id["mission/fetch/reach_cup"][1]
    colors = dict(zip(ids, rec.latest("tree/graph", "GraphNodes:colors", 1)))
    assert colors["mission/fetch/reach_cup"] == STATUS_COLORS["RUNNING"]
    assert colors["mission/fetch/look_in_drawer"] == STATUS_COLORS["FAILURE"]
    assert colors["mission/grasp"] == STATUS_COLORS["INVALID"]
    colors = dict(zip(ids, rec.latest("tree/graph", "GraphNodes:colors", 4)))
    assert colors["mission"] == STATUS_COLORS["SUCCESS"]
    # Re-logged only when something changed: at most once per tick, plus the structure at attach.
    assert len(rec.rows("tree/graph", "GraphNodes:colors")) <= 6


def test_rate_limited_graph_shows_every_change_late_but_never_drops_one(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, graph_every=3)
    tele.attach(tree)
    _run(tree, tele, 5)
    tele.scalars({"tick_ms": 0.3})
    tele.close()
    ok, said = verify_recording(rrd)  # graph, lanes, feedback and scalar batches all load in Rerun
    assert ok, said

    rec = read_recording(rrd)
    rows = rec.rows("tree/graph", "GraphNodes:colors")
    # Structure at attach (0); changes at 1 and 2 wait until 3; the change at 4 is sent by close().
    assert [r.tick for r in rows] == [0, 3, 4]
    ids = rec.latest("tree/graph", "GraphNodes:node_ids", 4)
    final = dict(zip(ids, rows[-1].data["GraphNodes:colors"]))
    assert final["mission"] == STATUS_COLORS["SUCCESS"] and final["mission/grasp"] == STATUS_COLORS["SUCCESS"]
    # The lanes stay exact whatever the graph's rate.
    assert rec.status_changes("mission/fetch/reach_cup") == [(0, "INVALID"), (1, "RUNNING"), (3, "SUCCESS")]


def test_feedback_messages_are_recorded_at_status_changes(tmp_path, tree):
    rec = _recorded(tmp_path, tree, 5, feedback_every=1, graph_every=1)
    lines = [text for _, text in rec.values("tree/feedback", "TextLog:text")]
    assert ["mission/fetch/reach_cup [RUNNING]: step 1 of 3"] in lines
    assert ["mission/fetch/reach_cup [SUCCESS]: step 3 of 3"] in lines
    # The graph labels carry a running node's latest feedback under its name.
    assert _label(rec, "mission/fetch/reach_cup", 2) == "reach cup\nstep 2 of 3"


def test_feedback_that_changes_while_the_same_nodes_tick_reaches_the_graph_labels(tmp_path):
    """Under ControlTree the handler reads only the ticked nodes' feedback between changes: a running
    leaf's progress still shows, and a message set at the tick a node stops is not lost."""
    from vlinbt.tree_builder import ControlTree

    root = py_trees.composites.Sequence(
        "mission", memory=True, children=[FinishAfter("reach cup", 6), FinishAfter("grasp", 2)]
    )
    rec = _recorded(tmp_path, ControlTree(root), 8, feedback_every=2, graph_every=1)
    # reach cup runs ticks 0-5 with the same nodes ticking: its label follows it, every other tick
    assert _label(rec, "mission/reach_cup", 4) == "reach cup\nstep 5 of 6"
    # it succeeded (the ticked nodes changed) and grasp ran; once the mission succeeded both show their
    # names only, and their last messages are in the feedback log
    assert _label(rec, "mission/grasp", 5) == "grasp\nstep 1 of 2"
    assert _label(rec, "mission/reach_cup", 6) == "reach cup"
    assert _label(rec, "mission/grasp", 6) == "grasp"
    lines = [text[0] for _, text in rec.values("tree/feedback", "TextLog:text")]
    assert "mission/reach_cup [SUCCESS]: step 6 of 6" in lines
    assert "mission/grasp [SUCCESS]: step 2 of 2" in lines


def test_replaced_subtree_relogs_the_graph_and_closes_removed_lanes(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd)
    tele.attach(tree)
    _run(tree, tele, 2)
    fetch = tree.root.children[0]
    replacement = py_trees.composites.Sequence(
        "refetch", memory=True, children=[FinishAfter("open drawer", 1)]
    )
    assert tree.replace_subtree(fetch.id, replacement)
    tele.set_time(2, 2 / 30.0)
    tele.tree_changed(tree)
    tree.tick()
    tele.close()

    rec = read_recording(rrd)
    assert rec.latest("tree/graph", "GraphNodes:node_ids", 1)[1] == "mission/fetch"
    assert rec.latest("tree/graph", "GraphNodes:node_ids", 2) == [
        "mission",
        "mission/refetch",
        "mission/refetch/open_drawer",
        "mission/grasp",
    ]
    assert rec.status_at("mission/refetch/open_drawer", 2) == "SUCCESS"
    assert rec.status_at("mission/fetch/reach_cup", 1) == "RUNNING"
    assert rec.status_at("mission/fetch/reach_cup", 2) is None  # lane cleared: the node is gone


def test_unannounced_replace_subtree_is_caught_by_the_structure_check(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=2)
    tele.attach(tree)
    _run(tree, tele, 1)
    tree.replace_subtree(tree.root.children[1].id, FinishAfter("place cup", 5))
    for t in range(1, 4):
        tele.set_time(t, t / 30.0)
        tree.tick()
    tele.close()
    assert "mission/place_cup" in read_recording(rrd).latest("tree/graph", "GraphNodes:node_ids", 3)


def test_a_status_change_in_the_tick_of_a_structure_change_is_not_lost(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=4)
    tele.attach(tree)
    # The structure check runs in the handler of tick 3, the tick reach cup succeeds.
    _run(tree, tele, 3)
    tree.replace_subtree(tree.root.children[1].id, FinishAfter("grasp", 5))  # same path, new node
    tele.set_time(3, 0.1)
    tree.tick()
    tele.close()

    rec = read_recording(rrd)
    assert rec.status_changes("mission/fetch/reach_cup")[-1] == (3, "SUCCESS")
    assert rec.status_at("mission/grasp", 3) == "RUNNING"


def test_an_unannounced_replacement_is_logged_in_the_tick_its_new_node_first_ticks(tmp_path):
    """Under ControlTree a ticked node the view does not know triggers the structure check at once."""
    from vlinbt.tree_builder import ControlTree

    tree = ControlTree(mission_tree().root)
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=1000)  # the periodic check stays far away
    tele.attach(tree)
    _run(tree, tele, 3)
    tree.replace_subtree(tree.root.children[1].id, FinishAfter("place cup", 5))
    tele.set_time(3, 0.1)
    tree.tick()
    tele.close()

    rec = read_recording(rrd)
    assert rec.status_changes("mission/place_cup") == [(3, "RUNNING")]
    assert rec.status_changes("mission/fetch/reach_cup")[-1] == (3, "SUCCESS")


def test_events_keep_text_and_level(tmp_path, tree):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd)
    tele.attach(tree)
    _run(tree, tele, 2)
    tele.event("retarget", "cup moved 0.12 m: reach goal updated", level="INFO")
    tele.set_time(3, 0.1)
    tele.event("replan", "grasp slipped; replanning from the perceived state", level="warning")
    tele.event("result", "task failed after 1 replan", level="ERROR")
    tele.close()

    rec = read_recording(rrd)
    (retarget,) = rec.events("retarget")
    assert (retarget.tick, retarget.level, retarget.text) == (
        1,
        "INFO",
        "cup moved 0.12 m: reach goal updated",
    )
    (replan,) = rec.events("replan")
    assert (replan.tick, replan.level) == (3, "WARN")
    assert replan.text == "grasp slipped; replanning from the perceived state"
    assert [e.kind for e in rec.events()] == ["retarget", "replan", "result"]


def test_unknown_event_level_is_a_config_error(tmp_path):
    with Telemetry(rrd_path=tmp_path / "x.rrd") as tele, pytest.raises(ConfigError, match="LOUD"):
        tele.event("replan", "x", level="LOUD")


def test_documents_keep_every_version(tmp_path):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd)
    tele.set_time(0, 0.0)
    tele.document("problem", "(define (problem p1) (:domain office))")
    tele.set_time(40, 1.33)
    tele.document("problem", "(define (problem p2) (:domain office))")
    tele.document("pddl/plan", "(reach left cup)\n(grasp left cup)")
    tele.close()

    rec = read_recording(rrd)
    assert rec.document("problem") == "(define (problem p2) (:domain office))"
    assert len(rec.rows("documents/problem", "TextDocument:text")) == 2
    assert rec.latest("documents/problem", "TextDocument:text", 10) == [
        "(define (problem p1) (:domain office))"
    ]
    assert rec.document("pddl/plan").splitlines() == ["(reach left cup)", "(grasp left cup)"]


def test_scalars_are_batched_and_complete_after_close(tmp_path):
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=10)
    for t in range(25):
        tele.set_time(t, t / 30.0)
        tele.scalars({"tick_ms": 0.3 + t, "distance_to_goal/left": 1.0 / (t + 1)})
    tele.close()

    rec = read_recording(rrd)
    assert rec.scalars("tick_ms") == [(t, pytest.approx(0.3 + t)) for t in range(25)]
    assert rec.scalars("distance_to_goal/left")[-1] == (24, pytest.approx(1 / 25))
    # Batched: a few multi-row chunks, not 25 single rows with a log_time each.
    rows = rec.rows("metrics/tick_ms", "Scalars:scalars")
    assert all("log_time" not in r.times for r in rows)
    names = rec.rows("metrics/distance_to_goal/left", "SeriesLines:names")
    assert names[0].static and names[0].data["SeriesLines:names"] == ["distance_to_goal/left"]


def test_scalars_at_different_rates_read_back_each_at_its_own_ticks(tmp_path):
    """Series queued at different rates read back each at its own ticks (one sampled every third tick
    has no data in between), and one whose clock went back keeps its rows."""
    rrd = tmp_path / "rates.rrd"
    tele = Telemetry(rrd_path=rrd, flush_every=12)
    for t in range(30):
        tele.set_time(t, t / 30.0)
        tele.scalars({"tick_ms": 0.1 * t})
        if t % 3 == 0:
            tele.scalars({"replans": t // 3, "distance_to_goal/left": 1.0 / (t + 1)})
        if t % 5 == 0:
            tele.scalars({"policy_latency_ms": 0.5})
    for t in (3, 1):  # a clock that went back: not the ticks of tick_ms' rows
        tele.set_time(t, t / 30.0)
        tele.scalars({"restarted": float(t)})
    tele.close()
    ok, said = verify_recording(rrd)
    assert ok, said
    rec = read_recording(rrd)
    assert [t for t, _ in rec.scalars("tick_ms")] == list(range(30))
    assert rec.scalars("replans") == [(t, t // 3) for t in range(0, 30, 3)]
    assert [t for t, _ in rec.scalars("distance_to_goal/left")] == list(range(0, 30, 3))
    assert rec.scalars("policy_latency_ms") == [(t, 0.5) for t in range(0, 30, 5)]
    assert sorted(rec.scalars("restarted")) == [(1, 1.0), (3, 3.0)]
    row = rec.rows("metrics/replans", "Scalars:scalars")[1]
    assert row.times["sim_time"] == pytest.approx(3 / 30.0)


def test_disabled_telemetry_opens_nothing_and_leaves_the_tree_alone(tmp_path, tree):
    rrd = tmp_path / "never.rrd"
    tele = Telemetry(rrd_path=rrd, enabled=False)
    tele.attach(tree)
    for t in range(3):
        tele.set_time(t, t / 30.0)
        tree.tick()
        tele.scalars({"tick_ms": 0.3})
        tele.event("replan", "x")
        tele.document("plan", "(reach)")
        tele.target("left", [0.0, 0.0, 0.0], None)
        tele.objects({"cup": ([0, 0, 0], [0, 0, 0, 1])}, None)
    tele.close()
    tele.close()
    assert not rrd.exists()
    assert list(tmp_path.iterdir()) == []
    assert tree.post_tick_handlers == []
    assert tele.closed


def test_telemetry_needs_a_sink():
    with pytest.raises(ConfigError, match="rrd_path"):
        Telemetry()


def test_close_is_idempotent_and_detaches(tmp_path, tree):
    tele = Telemetry(rrd_path=tmp_path / "run.rrd")
    tele.attach(tree)
    _run(tree, tele, 2)
    tele.close()
    tele.close()
    assert tree.post_tick_handlers == []
    tele.event("replan", "after close is ignored")
    assert read_recording(tmp_path / "run.rrd").events() == []


def test_two_recordings_can_be_written_at_once(tmp_path):
    a, b = mission_tree(), mission_tree()
    ta, tb = Telemetry("a", rrd_path=tmp_path / "a.rrd"), Telemetry("b", rrd_path=tmp_path / "b.rrd")
    ta.attach(a)
    tb.attach(b)
    _run(a, ta, 4)
    _run(b, tb, 2)
    ta.close()
    tb.close()
    ra, rb = read_recording(tmp_path / "a.rrd"), read_recording(tmp_path / "b.rrd")
    assert (ra.application_id, rb.application_id) == ("a", "b")
    assert ra.status_at("mission/grasp", 3) == "RUNNING"
    assert rb.status_at("mission/grasp", 3) == "INVALID"


def test_secrets_never_reach_the_recording(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "zz-test-value-123456789")
    refresh_secrets()
    rrd = tmp_path / "run.rrd"
    tele = Telemetry(rrd_path=rrd)
    tele.event(
        "interpreter", "LLM error: Incorrect API key provided: sk-abcdefghijklmnop1234 (round 1)", "ERROR"
    )
    tele.event("interpreter", "request failed with Authorization: Bearer abcdef0123456789xyz")
    tele.document("problem", "; key=zz-test-value-123456789\n(define (problem p))")
    tele.close()
    refresh_secrets()

    raw = rrd.read_bytes()
    for secret in (b"sk-abcdefghijklmnop1234", b"abcdef0123456789xyz", b"zz-test-value-123456789"):
        assert secret not in raw
    rec = read_recording(rrd)
    assert MASK in rec.events()[0].text and "round 1" in rec.events()[0].text
    assert rec.document("problem").endswith("(define (problem p))")


def test_node_paths_are_readable_unique_and_stable():
    def build():
        return py_trees.composites.Sequence(
            "Deliver cup!",
            memory=True,
            children=[FinishAfter("reach/cup", 1), FinishAfter("reach/cup", 1), FinishAfter("  ", 1)],
        )

    first, second = TreeView.of(build()).paths, TreeView.of(build()).paths
    assert list(first) == [
        "Deliver_cup",
        "Deliver_cup/reach_cup",
        "Deliver_cup/reach_cup_2",
        "Deliver_cup/_",
    ]
    assert first == second  # uuids differ, paths do not


def test_compact_layout_lists_leaves_under_their_parent_and_fans_out_subtrees():
    guard = py_trees.decorators.Inverter(name="guard: cup", child=FinishAfter("a1", 1))
    root = py_trees.composites.Sequence(
        "root",
        memory=True,
        children=[
            py_trees.composites.Selector(
                "a", memory=True, children=[FinishAfter("a0", 1), guard, FinishAfter("a2", 1)]
            ),
            py_trees.composites.Sequence("b", memory=True, children=[FinishAfter("b0", 1)]),
        ],
    )
    view = TreeView.of(root)
    pos = dict(zip(view.paths, view.positions.tolist()))
    assert len({tuple(p) for p in pos.values()}) == len(pos)  # no two nodes on one spot
    # a and b hold chains only: each lists them in rows under itself, in a column of its own
    a0, guard, a1, a2 = (pos[f"root/a/{p}"] for p in ("a0", "guard_cup", "guard_cup/a1", "a2"))
    assert pos["root/a"][1] < a0[1] < guard[1] < a1[1] < a2[1]
    assert a0[0] == guard[0] == a2[0] > pos["root/a"][0] and a1[0] > guard[0]  # the chain indents
    assert pos["root/b"][0] > a1[0] and pos["root/b"][1] == pos["root/a"][1]
    # the root fans out over its two subtrees, centred
    assert pos["root"][1] < pos["root/a"][1]
    assert pos["root"][0] == pytest.approx(0.5 * (pos["root/a"][0] + pos["root/b"][0]))
    assert view.labels[view.paths.index("root/a/guard_cup")] == "guard: cup"


def test_short_labels_drop_ordinals_and_parentheses_and_name_vlinbt_leaves():
    from vlinbt.behaviours import Reach, TargetSpec

    assert short_label(py_trees.composites.Sequence("1. Pick left mouse", memory=True)) == "Pick left mouse"
    assert short_label(py_trees.composites.Sequence("(inspect drawer_left cup)", memory=True)) == (
        "inspect drawer_left cup"
    )
    reach = Reach("above handle", "left", TargetSpec("park", True), tolerance=0.05, orient_tolerance=0.3)
    assert short_label(reach) == "Reach above handle"
    long = short_label(FinishAfter("pick-from-drawer right mouse drawer_middle", 1))
    assert len(long) == LABEL_MAX and long.endswith("\u2026")


def test_default_rrd_path_names_scenario_seed_time_and_a_unique_suffix():
    path = default_rrd_path("office_find_mouse", 7)
    assert path.parent.name == "runs" and path.suffix == ".rrd"
    scenario, seed, date, clock, pid, rand = path.stem.split("-")
    assert (scenario, seed, pid) == ("office_find_mouse", "7", str(os.getpid()))
    assert len(date) == 8 and len(clock) == 6 and (date + clock).isdigit()
    assert len(rand) == 6 and default_rrd_path("office_find_mouse", 7) != path  # same second, other name


def test_recording_carries_the_default_blueprint(tmp_path):
    rrd = tmp_path / "run.rrd"
    Telemetry(rrd_path=rrd, cameras=("front", "wrist")).close()
    views = {(kind, origin, name) for kind, origin, name in read_recording(rrd).views}
    assert views == {
        ("Graph", "tree/graph", "behaviour tree"),
        ("StateTimeline", "tree/status", "node status"),
        ("3D", "world", "scene"),
        ("2D", "world/cameras/front", "front"),
        ("2D", "world/cameras/front", "front depth"),
        ("2D", "world/cameras/wrist", "wrist"),
        ("2D", "world/cameras/wrist", "wrist depth"),
        ("TimeSeries", "metrics", "distance to goal (m)"),
        ("TimeSeries", "metrics", "latency (ms)"),
        ("TimeSeries", "metrics", "count"),
        ("TextLog", "events", "events"),
        ("TextLog", "tree/feedback", "node feedback"),
        ("TextDocument", "documents/pddl/plan", "plan"),
        ("TextDocument", "documents/pddl/problem", "PDDL problem"),
    }


def test_batched_rows_are_written_exactly_as_rerun_writes_them(tmp_path):
    """Our Arrow record batches must be indistinguishable from ``send_columns`` (the viewer relies on it)."""
    import pyarrow as pa
    import rerun as rr
    from rerun.chunk import RrdReader

    from vlinbt.telemetry.arrow_rows import component_field, row_chunks

    rrd = tmp_path / "cmp.rrd"
    rec = rr.RecordingStream("cmp")
    rec.save(rrd)
    idx = [rr.TimeColumn("tick", sequence=[1, 2]), rr.TimeColumn("sim_time", duration=[0.1, 0.2])]
    rec.send_columns("a", indexes=idx, columns=[*rr.Scalars.columns(scalars=[1.0, 2.0])])
    rec.send_columns("c", indexes=idx, columns=[*rr.TextLog.columns(text=["x", "y"], level=["DEBUG"] * 2)])
    rec.send_chunks(
        row_chunks(
            [1, 2],
            [0.1, 0.2],
            [(component_field("b", rr.Scalars.descriptor_scalars(), pa.float64()), pa.array([1.0, 2.0]))],
        )
    )
    rec.send_chunks(
        row_chunks(
            [1, 2],
            [0.1, 0.2],
            [
                (component_field("d", rr.TextLog.descriptor_text(), pa.string()), pa.array(["x", "y"])),
                (component_field("d", rr.TextLog.descriptor_level(), pa.string()), pa.array(["DEBUG"] * 2)),
            ],
        )
    )
    rec.flush()
    rec.disconnect()

    def described(entity):
        (chunk,) = [c for c in RrdReader(rrd).stream().to_chunks() if c.entity_path == entity]
        batch = chunk.to_record_batch()
        schema = {
            f.name: (str(f.type), dict(f.metadata or {}))
            for f in batch.schema
            if f.name != "rerun.controls.RowId"
        }
        return schema, batch.drop_columns(["rerun.controls.RowId"]).to_pylist()

    assert described("/b") == described("/a")
    assert described("/d") == described("/c")

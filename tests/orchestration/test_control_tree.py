"""ControlTree ticks exactly as py_trees' BehaviourTree does, without the empty visitor walk."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from vlinbt.tree_builder import ControlTree


def _tree(cls):
    seq = py_trees.composites.Sequence(
        "seq",
        memory=True,
        children=[
            py_trees.behaviours.TickCounter(name="a", duration=2, completion_status=Status.SUCCESS),
            py_trees.composites.Parallel(
                "par",
                policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True),
                children=[
                    py_trees.behaviours.TickCounter(name="b", duration=1, completion_status=Status.SUCCESS),
                    py_trees.behaviours.TickCounter(name="c", duration=3, completion_status=Status.SUCCESS),
                ],
            ),
            py_trees.behaviours.TickCounter(name="d", duration=1, completion_status=Status.FAILURE),
        ],
    )
    tree = cls(seq)
    tree.setup()
    return tree


def _trace(tree, ticks: int):
    calls = []
    tree.add_pre_tick_handler(lambda t: calls.append(("pre", t.count)))
    tree.add_post_tick_handler(lambda t: calls.append(("post", t.count)))
    statuses = []
    for _ in range(ticks):
        tree.tick(pre_tick_handler=lambda t: calls.append(("once-pre", t.count)))
        statuses.append([(n.name, n.status) for n in tree.root.iterate()])
    return statuses, calls, tree.count


def test_control_tree_ticks_like_behaviour_tree():
    ours = _trace(_tree(ControlTree), 14)
    theirs = _trace(_tree(py_trees.trees.BehaviourTree), 14)
    assert ours == theirs
    statuses, calls, count = ours
    assert count == 14 and calls[:3] == [("once-pre", 0), ("pre", 0), ("post", 0)]
    seq = [dict(s)["seq"] for s in statuses]
    assert Status.RUNNING in seq and Status.FAILURE in seq  # d fails the sequence: the run went through


def test_control_tree_hands_over_to_py_trees_when_a_visitor_is_added():
    tree = _tree(ControlTree)
    visitor = py_trees.visitors.SnapshotVisitor()
    tree.visitors.append(visitor)
    tree.tick()
    # the snapshot visitor saw the nodes ticked, as it does under BehaviourTree
    assert {tree.root.id, tree.root.children[0].id} <= set(visitor.visited)

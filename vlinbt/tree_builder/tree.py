"""The tree vlinbt ticks: a py_trees ``BehaviourTree`` whose tick skips the empty visitor pass.

``py_trees.trees.BehaviourTree.tick`` walks the whole tree after every tick to offer each node to the
"full" visitors, and builds a visitor list per ticked node, even when the tree has no visitors at all.
For a 37-node find_mouse tree that walk costs about three times the tick itself (16 of 22 µs, measured by
``python -m vlinbt.bench ticks``). ``ControlTree.tick`` does exactly what the base class does: pre-tick
handlers, the tick, post-tick handlers, ``count``; it skips only the visitor loops when there are no
visitors, and hands over to the base class as soon as one is added. Everything else (setup, shutdown,
``tip``, ``insert_subtree``, handlers) is py_trees' own.

``ticked`` keeps what the root's tick generator yielded, in order: the nodes that tick visited. Post-tick
handlers (telemetry) can tell from it that nothing changed without looking at every node. A node that is
not ticked changes status only when a ticked one stops it, and py_trees' composites and decorators stop a
child only when their own outcome or their running child changes (a failed choice, a pre-empting one, a
guard that fails, a composite that ends or starts over): in such a tick the ticked nodes, or how they
ended, differ from the tick before. It is None after a tick the base class made (with visitors).
"""

from __future__ import annotations

import typing

import py_trees

__all__ = ["ControlTree"]


class ControlTree(py_trees.trees.BehaviourTree):
    ticked: list[py_trees.behaviour.Behaviour] | None = None

    def tick(
        self,
        pre_tick_handler: typing.Callable[[py_trees.trees.BehaviourTree], None] | None = None,
        post_tick_handler: typing.Callable[[py_trees.trees.BehaviourTree], None] | None = None,
    ) -> None:
        if self.visitors:
            self.ticked = None
            super().tick(pre_tick_handler, post_tick_handler)
            return
        if pre_tick_handler is not None:
            pre_tick_handler(self)
        for handler in self.pre_tick_handlers:
            handler(self)
        self.ticked = list(self.root.tick())
        for handler in self.post_tick_handlers:
            handler(self)
        if post_tick_handler is not None:
            post_tick_handler(self)
        self.count += 1

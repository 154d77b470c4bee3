"""``TreeStatus``: the behaviour tree in a recording, as a graph and one status lane per node.

``attach`` adds a post-tick handler to the tree (``_TickWatch``, a small object of its own) and logs the
graph (nodes, edges, layout) at the tick its structure appears. Cost is kept to what changed:

- the handler looks at the nodes the tick visited (``ControlTree.ticked``): when they are the ones of
  the last tick and ended as they did, nothing in the tree changed and the handler is done; otherwise
  (and for a plain ``BehaviourTree``) every node's status is compared, and a lane is logged only when
  its status changed, with prebuilt ``StateChange`` objects. How the visited nodes ended is read off
  the few whose status their parent does not fix (``_status_follows_parent``): the root and, most
  ticks, the running leaf under its guard;
- the graph re-logs only its colours (and labels) when anything changed, at most every ``graph_every``
  ticks (the lanes are exact per tick; a graph change is shown up to that late, never dropped);
- feedback messages that change without a status change are looked at every ``feedback_every`` ticks,
  on the ticked nodes only between changes (a node's message changes when it ticks);
- a node's feedback at a status change is queued as a line ``<path> [STATUS]: <feedback>`` for
  ``tree/feedback`` and sent with the recorder's batches (``take_feedback_chunks``).

A node's lane is ``tree/status/<n>_<short label>``: the viewer titles a lane with its entity path, so the
path is the node's name, ``n`` numbering the nodes in the order they first appeared (the lanes stand in
the tree's pre-order, the nodes of a replanned subtree after them). Each lane carries its node's full
path (``node_path``, static), which ``Recording.status_at`` looks lanes up by. A failure stays visible:
a FAILURE is held when its node is then reset without running (``_lane_holds``), and a node that fails
and is ticked again (the root, when a replan follows a failure) gets a second lane instance,
``FAILED``, from then until it succeeds. At the first tree the default blueprint is sent again, its
graph view opening on the branch that runs first (``TreeView.opening_bounds``).
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from typing import Any

import numpy as np
import py_trees
import pyarrow as pa
import rerun as rr

from vlinbt.outputs import redact
from vlinbt.telemetry.arrow_rows import component_field, row_chunks
from vlinbt.telemetry.blueprint import TREE_FEEDBACK, TREE_GRAPH, TREE_STATUS, default_blueprint
from vlinbt.telemetry.stream_clock import StreamClock
from vlinbt.telemetry.tree_view import STATUS_NAMES, TreeView, sanitise

__all__ = ["TreeStatus", "STATUS_COLORS"]

Status = py_trees.common.Status

# RGBA as 0xRRGGBBAA: SUCCESS green, FAILURE red, RUNNING blue, INVALID grey.
STATUS_COLORS: dict[str, int] = {
    "SUCCESS": 0x43A047FF,
    "FAILURE": 0xE53935FF,
    "RUNNING": 0x1E88E5FF,
    "INVALID": 0x9E9E9EFF,
}
FAILED_AGAIN = "FAILED"  # a lane's second instance: the node failed and was ticked again since
_FAILED_AGAIN_COLOR = 0xB71C1CFF
_FEEDBACK_MAX = 32  # characters of a running node's feedback shown under its label
_STATUS_OF = operator.attrgetter("status")
_SEQUENCE_TICK, _SEQUENCE_STOP = py_trees.composites.Sequence.tick, py_trees.composites.Sequence.stop
_GRAPH_COLORS = rr.GraphNodes.descriptor_colors()
_GRAPH_LABELS = rr.GraphNodes.descriptor_labels()
_FEEDBACK_TEXT = component_field(TREE_FEEDBACK, rr.TextLog.descriptor_text(), pa.string())
_FEEDBACK_LEVEL = component_field(TREE_FEEDBACK, rr.TextLog.descriptor_level(), pa.string())


class _TickWatch:
    """The post-tick handler (``after_control_tick``, or ``after_tick`` for a plain ``BehaviourTree``):
    hands the ticks where the tree perhaps changed, and every ``countdown`` ticks, to ``slow``
    (``TreeStatus.look_at_tree``).

    What most ticks need is in this small object: it is read cold every tick (the tick before it pushed
    it out of the CPU caches).
    """

    __slots__ = ("ticked", "witnesses", "statuses", "countdown", "slow")

    def __init__(self, slow: Any) -> None:
        self.ticked: list[py_trees.behaviour.Behaviour] | None = None  # the last tick's visited nodes,
        # those of them whose status fixes the others' (two: a pair to compare without a list, the same
        # node twice where there is one; else all of them), and how they ended
        self.witnesses: tuple[py_trees.behaviour.Behaviour, ...] = ()
        self.statuses: tuple[Status, ...] = ()
        self.countdown = 0  # ticks with nothing changed until the handler looks at more than that
        self.slow = slow

    def after_tick(self, tree: py_trees.trees.BehaviourTree) -> None:
        """A plain ``BehaviourTree``'s handler: every node's status is compared."""
        self.slow(tree, None, True)

    def after_control_tick(self, tree: Any) -> None:
        """A ``ControlTree``'s handler (it keeps ``ticked``, the nodes this tick visited)."""
        # The same nodes ticked as last time, ending as they did: no node changed (a node that is not
        # ticked changes only when a ticked one stops it, which changes what ticked or how it ended; see
        # ControlTree). One C-level list compare and the witnesses' statuses, not every node's: most
        # ticks end here. (ticked is None before the first tick of a structure.)
        ticked = tree.ticked
        if ticked is None:  # a tick the base class made (the tree had visitors)
            self.slow(tree, None, True)
            return
        if ticked == self.ticked:
            witnesses = self.witnesses
            if len(witnesses) == 2:  # no list made: this runs every tick
                a, b = witnesses
                was_a, was_b = self.statuses
                same = a.status is was_a and b.status is was_b
            else:
                same = tuple(map(_STATUS_OF, witnesses)) == self.statuses
            if same:
                self.countdown -= 1
                if self.countdown <= 0:
                    self.slow(tree, None, False)
                return
        self.ticked = ticked
        witnesses = tuple(n for n in ticked if n is tree.root or not _status_follows_parent(n))
        if 0 < len(witnesses) <= 2:
            witnesses = (witnesses[0], witnesses[-1])
        self.witnesses, self.statuses = witnesses, tuple(map(_STATUS_OF, witnesses))
        self.slow(tree, ticked, True)

    def handler(self, tree: py_trees.trees.BehaviourTree) -> Any:
        """The post-tick handler for ``tree``: the short way for a tree that keeps ``ticked``, bound
        once (a ``getattr`` with a default every tick costs a call)."""
        return self.after_control_tick if hasattr(tree, "ticked") else self.after_tick


def _status_follows_parent(node: py_trees.behaviour.Behaviour) -> bool:
    """Whether a visited node's status at the end of a tick is fixed by its parent's and by which nodes
    the tick visited: true of a child of a py_trees ``Sequence`` (its own ``tick`` and ``stop``). The
    sequence ticks its children in turn until one does not succeed: one it went past ended SUCCESS, the
    one it stopped at (or its last) ended with the status the sequence took from it, and when the
    sequence is stopped INVALID so are they all. So with the same nodes visited as the tick before, the
    statuses of the nodes this is false of (the root, the children of decorators, selectors and
    parallels) decide every visited node's (see the module docstring)."""
    parent = node.parent
    kind = type(parent)
    return parent is not None and kind.tick is _SEQUENCE_TICK and kind.stop is _SEQUENCE_STOP


class TreeStatus:
    """Follows one tree at a time into the recording of ``clock`` (see the module docstring).

    ``revision`` counts the ticks after which the handler found the tree perhaps changed (it visited
    other nodes, or they ended otherwise): between two such ticks every node has the status it had, so a
    caller may keep what it derived from the statuses until this moves. ``status_changes`` counts the
    lane rows logged by the handler.
    """

    def __init__(
        self,
        clock: StreamClock,
        feedback_every: int,
        graph_every: int,
        structure_every: int,
        cameras: Sequence[str] | None = None,
    ) -> None:
        self.revision = 0
        self._cameras = (
            None if cameras is None else tuple(cameras)
        )  # for the default blueprint sent at the first tree (None: none sent)
        self.status_changes = 0
        self._clock = clock
        self._watch = _TickWatch(self.look_at_tree)
        self._stopped = False
        self._structure_every = structure_every  # ticks between safety-net structure checks
        self._feedback_every = feedback_every
        self._graph_every = graph_every
        self._graph_colors_stale = self._graph_labels_stale = False
        self._last_graph_tick = -(10**9)
        self._tree: py_trees.trees.BehaviourTree | None = None
        self._view: TreeView | None = None
        self._view_ids: set[int] = set()
        self._view_index: dict[int, int] = {}
        self._feedback_all = True  # the next feedback check reads every node
        self._statuses: list[Status] = []
        self._feedback: list[str] = []
        self._lane_feedback: list[str] = []
        self._feedback_rows: list[tuple[int, float | None, str]] = []
        self._color_arr = np.zeros(0, dtype=np.uint32)
        self._last_feedback_check = 0
        self._last_structure_check = 0  # the tree's ticks (this one included) at the last structure check
        self._lanes: list[str] = []
        self._lane_state: dict[str, Status] = {}  # the status last logged to each lane
        self._configured_lanes: set[str] = set()
        self._lane_of: dict[str, str] = {}  # node path -> its lane entity, for the whole recording
        self._failed_again: set[str] = set()  # lanes whose node failed and was ticked again since
        self._state_changes = {s: rr.StateChange(state=name) for s, name in STATUS_NAMES.items()}
        self._state_changes_failed = {
            s: rr.StateChange(state=[name, FAILED_AGAIN]) for s, name in STATUS_NAMES.items()
        }
        self._state_colors = np.array([*STATUS_COLORS.values(), _FAILED_AGAIN_COLOR], dtype=np.uint32)
        self._color_of = {s: STATUS_COLORS[name] for s, name in STATUS_NAMES.items()}

    # ------------------------------------------------------------------------------- which tree

    def attach(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Follow ``tree``: log its graph now and, after every tick, what changed in it."""
        if self._tree is not None and self._tree is not tree:
            self.detach()
        first = self._view is None
        self._tree = tree
        handler = self._watch.handler(tree)
        if handler not in tree.post_tick_handlers:
            tree.add_post_tick_handler(handler)
        self._log_structure(tree)
        if first and self._cameras is not None:
            # The default blueprint again, now that the layout is known: the graph opens on the branch
            # that runs first. (The viewer takes the last default blueprint of the file.)
            bounds = self._view.opening_bounds()
            self._clock.stream().send_blueprint(default_blueprint(self._cameras, bounds))

    def tree_changed(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Re-log the graph's nodes, edges and layout after ``replace_subtree`` or a new tree."""
        if tree is not self._tree:
            self.attach(tree)
            return
        self._log_structure(tree)

    def detach(self) -> None:
        """Take the post-tick handler off the tree followed."""
        if self._tree is not None:
            handler = self._watch.handler(self._tree)
            if handler in self._tree.post_tick_handlers:
                self._tree.post_tick_handlers.remove(handler)
        self._tree = None

    def stop(self) -> None:
        """Detach for good: the recording is finished."""
        self._stopped = True
        self.detach()

    # ------------------------------------------------------------------------------- what is sent

    def flush_graph(self) -> None:
        """Send the graph's colours and labels now if they changed since its last row (a batch is due)."""
        if self._graph_colors_stale or self._graph_labels_stale:
            self._log_graph_update()

    def take_feedback_chunks(self) -> list:
        """The queued feedback lines as chunks for ``tree/feedback`` (one record batch), and forget them."""
        if not self._feedback_rows:
            return []
        rows, self._feedback_rows = self._feedback_rows, []
        return row_chunks(
            [t for t, _, _ in rows],
            [s for _, s, _ in rows],
            [
                (_FEEDBACK_TEXT, pa.array([redact(x) for _, _, x in rows], type=pa.string())),
                (_FEEDBACK_LEVEL, pa.array(["DEBUG"] * len(rows), type=pa.string())),
            ],
        )

    # ------------------------------------------------------------------------------- the handler's work

    def _log_structure(self, tree: py_trees.trees.BehaviourTree) -> None:
        view = TreeView.of(tree.root)
        old_lanes = set(self._lanes)
        self._watch.ticked = None  # the next tick compares every node
        self._view = view
        self._view_ids = set(view.ids)
        self._view_index = {id(node): i for i, node in enumerate(view.nodes)}
        self._feedback_all = True
        self._lanes = [self._lane_for(p, label) for p, label in zip(view.paths, view.labels)]
        self._statuses = [n.status for n in view.nodes]
        self._feedback = [n.feedback_message for n in view.nodes]
        self._color_arr = self._colors()
        self._lane_feedback = [""] * len(view.nodes)
        self._graph_colors_stale = self._graph_labels_stale = False
        self._last_graph_tick = self._clock.tick
        rec = self._clock.stream()
        # Edges are logged at the tick the structure appeared (not static), so scrubbing back shows
        # the tree as it was before a replan replaced part of it.
        rec.log(
            TREE_GRAPH,
            rr.GraphNodes(
                list(view.paths),
                positions=view.positions,
                labels=self._labels(),
                colors=self._color_arr,
                show_labels=True,
            ),
            rr.GraphEdges(view.edges, graph_type="directed"),
        )
        for lane, node, label, path in zip(self._lanes, view.nodes, view.labels, view.paths):
            if lane not in self._configured_lanes:
                # The viewer writes a state's label in its bar: the node's name with the status.
                config = rr.StateConfiguration(
                    values=[*STATUS_COLORS, FAILED_AGAIN],
                    labels=[f"{label} \u00b7 {status}" for status in STATUS_COLORS]
                    + [f"{label} \u00b7 failed, ticked again"],
                    colors=self._state_colors,
                )
                rec.log(lane, config, rr.AnyValues(node_path=path), static=True)
                self._configured_lanes.add(lane)
            # New lanes, and kept lanes whose node (possibly a new one at the same path) changed state.
            if self._lane_state.get(lane) is not node.status:
                self._log_lane(lane, node.status)
        for lane in old_lanes - set(self._lanes):
            # The node is gone: a gap, except after a failure, which stays shown (see _lane_holds).
            self._failed_again.discard(lane)
            if self._lane_state.pop(lane, None) is not Status.FAILURE:
                rec.log(lane, rr.StateChange.from_fields(clear_unset=True))

    def _lane_for(self, path: str, label: str) -> str:
        """The lane entity of the node at ``path``: numbered at its first sight, the same for the run."""
        lane = self._lane_of.get(path)
        if lane is None:
            lane = f"{TREE_STATUS}/{len(self._lane_of) + 1}_{sanitise(label)}"
            self._lane_of[path] = lane
        return lane

    def _log_lane(self, lane: str, status: Status) -> None:
        """Log ``status`` to ``lane`` unless the lane holds a FAILURE (``_lane_holds``); a node that
        failed and runs again gets the ``FAILED`` instance beside its status until it succeeds."""
        if self._lane_holds(lane, status):
            return
        failed = self._failed_again
        if status is Status.SUCCESS:
            failed.discard(lane)
        elif status is Status.RUNNING and self._lane_state.get(lane) is Status.FAILURE:
            failed.add(lane)
        changes = self._state_changes_failed if lane in failed else self._state_changes
        self._clock.stream().log(lane, changes[status])
        self._lane_state[lane] = status

    def _labels(self) -> list[str]:
        """Each node's short label, and under it the feedback of a node that is running."""
        assert self._view is not None
        running = Status.RUNNING
        return [
            f"{name}\n{fb[:_FEEDBACK_MAX]}" if fb and status is running else name
            for name, fb, status in zip(self._view.labels, self._feedback, self._statuses)
        ]

    def _lane_holds(self, lane: str, status: Status) -> bool:
        """Whether ``lane`` keeps showing what it shows instead of ``status``: a lane that shows FAILURE
        keeps it when its node is reset to INVALID without running (a parent stopping it, a replan
        removing it), so a failure stays red until the node runs again."""
        return status is Status.INVALID and self._lane_state.get(lane) is Status.FAILURE

    def _colors(self) -> np.ndarray:
        return np.fromiter(
            (self._color_of[s] for s in self._statuses), dtype=np.uint32, count=len(self._statuses)
        )

    def look_at_tree(self, tree: py_trees.trees.BehaviourTree, ticked: list | None, changed: bool) -> None:
        """The post-tick handler's work on a tick where the tree perhaps ``changed`` (or a plain
        ``BehaviourTree``, ``ticked`` None) and every ``feedback_every`` ticks (see ``_TickWatch``)."""
        if self._stopped:
            return
        if changed:
            self.revision += 1
            self._feedback_all = True
        self._periodic(tree, full=changed, ticked=ticked)

    def _periodic(self, tree: py_trees.trees.BehaviourTree, full: bool, ticked: list | None = None) -> None:
        """What the handler does on a tick where something may have changed (``full``: compare every
        node) and every ``feedback_every`` ticks: the structure check when a node ticked that the view
        does not know, and now and then anyway (a safety net for a replace_subtree the executor did not
        announce, and for statuses changed outside a tick), the feedback messages, a graph row when due."""
        view = self._view
        known = self._view_ids
        if (
            tree.root is not view.nodes[0]
            or abs(tree.count + 1 - self._last_structure_check) >= self._structure_every
            or (ticked is not None and not all(id(n) in known for n in ticked))
        ):
            self._last_structure_check = tree.count + 1  # the ticks so far, this one included
            full = self._feedback_all = True
            if tuple(map(id, tree.root.iterate())) != view.ids:
                self._log_structure(tree)
                view = self._view
        if full:
            now = list(map(_STATUS_OF, view.nodes))
            if now != self._statuses:  # one C-level list compare on a tick where nothing changed
                self._log_status_changes(now)
        tick = self._clock.tick
        if abs(tick - self._last_feedback_check) >= self._feedback_every:
            self._check_feedback()
        wait = self._feedback_every - abs(tick - self._last_feedback_check)
        if self._graph_colors_stale or self._graph_labels_stale:
            due = self._graph_every - abs(tick - self._last_graph_tick)
            if due <= 0:
                self._log_graph_update()
            else:
                wait = min(wait, due)
        self._watch.countdown = max(1, wait)  # handler calls until this runs again, if nothing changes

    def _log_status_changes(self, now: list[Status]) -> None:
        view, statuses, clock = self._view, self._statuses, self._clock
        for i in range(len(now)):
            status = now[i]
            if status is statuses[i]:
                continue
            statuses[i] = status
            self._color_arr[i] = self._color_of[status]
            self.status_changes += 1
            self._log_lane(self._lanes[i], status)
            fb = view.nodes[i].feedback_message
            if fb or self._feedback[i]:  # a running node's label shows its feedback, others not
                self._feedback[i] = fb
                self._graph_labels_stale = True
            if fb != self._lane_feedback[i]:
                self._lane_feedback[i] = fb
                self._feedback_rows.append(
                    (clock.tick, clock.sim, f"{view.paths[i]} [{STATUS_NAMES[status]}]: {fb}")
                )
        self._graph_colors_stale = True

    def _check_feedback(self) -> None:
        """Feedback messages that changed without a status change go to the graph labels.

        A node's message changes when it is ticked (or stopped, which changes what ticks): after ticks
        that visited the nodes of the tick before, ending as they did, only those are read (they are in
        the cache; the others, most of a tree, are not); after any other tick, and with the structure
        check, every node is."""
        self._last_feedback_check = self._clock.tick
        ticked = self._watch.ticked
        if self._feedback_all or ticked is None:
            self._feedback_all = False
            fresh = [n.feedback_message for n in self._view.nodes]
            if fresh != self._feedback:
                self._feedback = fresh
                self._graph_labels_stale = True
            return
        index, known = self._view_index, self._feedback
        for node in ticked:
            i = index.get(id(node))
            if i is None:  # not in the view (the structure check will catch up): read every node
                self._feedback_all = True
                self._check_feedback()
                return
            if node.feedback_message != known[i]:
                known[i] = node.feedback_message
                self._graph_labels_stale = True

    def _log_graph_update(self) -> None:
        """Send the graph's colours and/or labels that changed since the last graph row."""
        parts = []
        if self._graph_colors_stale:
            parts.append(rr.components.ColorBatch(self._color_arr).described(_GRAPH_COLORS))
        if self._graph_labels_stale:
            parts.append(rr.components.TextBatch(self._labels()).described(_GRAPH_LABELS))
        self._graph_colors_stale = self._graph_labels_stale = False
        self._last_graph_tick = self._clock.tick
        self._clock.stream().log(TREE_GRAPH, parts)

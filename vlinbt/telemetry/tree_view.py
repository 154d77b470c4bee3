"""A py_trees tree as the viewer draws it: stable node paths, short labels, edges and a compact layout.

Pure py_trees + numpy (no rerun) so the layout and the naming can be tested and reused on their own.
A node's path is the chain of its ancestors' names, sanitised for use as a Rerun entity path
(``root/Deliver_cup/Reach_cup``); siblings with the same name get ``_2``, ``_3``... in child order, so
the path of a node does not depend on uuids and stays the same from run to run.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np
import py_trees

__all__ = ["TreeView", "sanitise", "short_label", "STATUS_NAMES"]

_UNSAFE = re.compile(r"[^A-Za-z0-9_\-.]+")

# py_trees status -> the state string logged to the viewer lanes.
STATUS_NAMES: dict[py_trees.common.Status, str] = {
    py_trees.common.Status.SUCCESS: "SUCCESS",
    py_trees.common.Status.FAILURE: "FAILURE",
    py_trees.common.Status.RUNNING: "RUNNING",
    py_trees.common.Status.INVALID: "INVALID",
}

# The layout's grid, in graph-view units (a label's text is about 12 units high and 7 a character):
# one row of a list, a list's indent, the gap between two depths where subtrees fan out, and the width of
# one column, wide enough for a full-length label indented twice beside its neighbour's.
LABEL_MAX = 24  # characters of a short label
ROW_H = 30.0
INDENT = 14.0
DEPTH_H = 70.0
COLUMN_W = 7.0 * LABEL_MAX + 2 * INDENT + 12.0

_ORDINAL = re.compile(r"^\d+\.\s+")


@functools.lru_cache(maxsize=4096)
def sanitise(name: str) -> str:
    """One entity-path segment from a behaviour name: unsafe runs become ``_``; never empty (cached: the
    same few names are sanitised on every tick)."""
    cleaned = _UNSAFE.sub("_", name).strip("_")
    return cleaned or "_"


def _walk(root: py_trees.behaviour.Behaviour) -> list[tuple[py_trees.behaviour.Behaviour, str]]:
    out: list[tuple[py_trees.behaviour.Behaviour, str]] = []
    stack: list[tuple[py_trees.behaviour.Behaviour, str]] = [(root, sanitise(root.name))]
    while stack:
        node, path = stack.pop()
        out.append((node, path))
        seen: dict[str, int] = {}
        kids = []
        for child in node.children:
            seg = sanitise(child.name)
            seen[seg] = seen.get(seg, 0) + 1
            if seen[seg] > 1:
                seg = f"{seg}_{seen[seg]}"
            kids.append((child, f"{path}/{seg}"))
        stack.extend(reversed(kids))  # pre-order, children left to right
    return out


@dataclass(frozen=True)
class TreeView:
    """A snapshot of a tree's structure: nodes in pre-order with paths, labels, parents, edges, positions.

    ``nodes[i]`` is the behaviour object, ``paths[i]`` its stable path, ``labels[i]`` its short label
    (``short_label``), ``parents[i]`` the index of its parent (-1 for the root), ``positions`` an (n, 2)
    array for the graph view (``_compact_layout``: root on top, y down); ``ids`` the nodes' object
    identities in ``root.iterate()`` order, which the post-tick handler compares to tell a changed
    structure.
    """

    nodes: tuple[py_trees.behaviour.Behaviour, ...]
    paths: tuple[str, ...]
    labels: tuple[str, ...]
    parents: tuple[int, ...]
    positions: np.ndarray
    ids: tuple[int, ...]

    @classmethod
    def of(cls, root: py_trees.behaviour.Behaviour) -> TreeView:
        """Take a snapshot of the tree under ``root`` and compute its layout."""
        walked = _walk(root)
        nodes = tuple(n for n, _ in walked)
        paths = tuple(p for _, p in walked)
        index = {id(n): i for i, n in enumerate(nodes)}
        parents = tuple(
            -1 if i == 0 or n.parent is None else index.get(id(n.parent), -1) for i, n in enumerate(nodes)
        )
        return cls(
            nodes=nodes,
            paths=paths,
            labels=tuple(short_label(n) for n in nodes),
            parents=parents,
            positions=_compact_layout(parents),
            ids=tuple(map(id, root.iterate())),
        )

    def opening_bounds(self, columns: int = 3) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where the graph view opens, ``(x_range, y_range)``: the column of the leaf that runs first (the
        first leaf in pre-order) and the ``columns - 1`` columns right of it, top to bottom, with a margin;
        the whole tree when it is narrower. Labels are drawn centred on their node, so half a column is
        added on the left."""
        pos = self.positions
        if not len(pos):
            return (0.0, COLUMN_W), (0.0, DEPTH_H)
        has_child = set(self.parents)
        first_leaf = next(i for i in range(len(pos)) if i not in has_child)
        left = float(pos[first_leaf, 0] // COLUMN_W * COLUMN_W) - 0.5 * COLUMN_W
        right = min(left + columns * COLUMN_W, float(pos[:, 0].max()) + 0.5 * COLUMN_W) + 2 * INDENT
        inside = (pos[:, 0] >= left) & (pos[:, 0] <= right)
        top, bottom = float(pos[inside, 1].min()), float(pos[inside, 1].max())
        return (left, right), (top - ROW_H, bottom + ROW_H)

    @property
    def edges(self) -> list[tuple[str, str]]:
        """Directed parent -> child edges as pairs of node paths."""
        return [(self.paths[p], self.paths[i]) for i, p in enumerate(self.parents) if p >= 0]


def short_label(node: py_trees.behaviour.Behaviour) -> str:
    """What the graph writes on a node: its name without the builder's ordinal (``3. ``) or an action's
    parentheses; a vlinbt leaf's behaviour class in front when the name does not say it (``Reach above
    handle``); at most ``LABEL_MAX`` characters. The node's full path is its id in the graph."""
    name = _ORDINAL.sub("", node.name.strip()).strip()
    if name.startswith("(") and name.endswith(")"):
        name = name[1:-1].strip()
    kind = type(node).__name__
    if not node.children and type(node).__module__.startswith("vlinbt") and kind not in name:
        name = f"{kind} {name}"
    return name if len(name) <= LABEL_MAX else name[: LABEL_MAX - 1] + "\u2026"


def _compact_layout(parents: tuple[int, ...]) -> np.ndarray:
    """A top-down layout in columns: depth grows downwards, and a node whose children are all chains
    (a leaf, or a node with one child that is a chain: a guard over its leaf) lists them in rows under
    itself, indented by their depth in the chain, in one column; any other node's subtrees stand side by
    side, the node centred over its first and last child. A plan's action lists its leaves like a
    to-do list, so the width is about one column per action, not one per leaf. O(n); never an overlap.
    """
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for i in range(1, n):
        if parents[i] >= 0:
            children[parents[i]].append(i)
    chain = [False] * n
    for i in reversed(range(n)):  # pre-order reversed: children before parents
        kids = children[i]
        chain[i] = not kids or (len(kids) == 1 and chain[kids[0]])
    pos = np.zeros((n, 2))
    next_column = 0
    # Iterative pre-order: (node, y); a listed node's rows are placed with it.
    stack: list[tuple[int, float]] = [(0, 0.0)] if n else []
    order: list[int] = []  # nodes laid out as columns/fans, in pre-order (to centre parents afterwards)
    while stack:
        i, y = stack.pop()
        kids = children[i]
        pos[i, 1] = y
        order.append(i)
        if not kids:
            pos[i, 0] = next_column * COLUMN_W
            next_column += 1
        elif all(chain[k] for k in kids):  # a list: one column, a row per chain node
            x = next_column * COLUMN_W
            next_column += 1
            pos[i, 0] = x
            row = 0
            for k in kids:
                level = 1
                while True:
                    row += 1
                    pos[k] = (x + INDENT * level, y + DEPTH_H * 0.5 + ROW_H * row)
                    if not children[k]:
                        break
                    k = children[k][0]
                    level += 1
            children[i] = []  # placed: nothing to centre over
        else:
            stack.extend((k, y + DEPTH_H) for k in reversed(kids))
    for i in reversed(order):
        if children[i]:
            pos[i, 0] = 0.5 * (pos[children[i][0], 0] + pos[children[i][-1], 0])
    return pos.astype(np.float32)

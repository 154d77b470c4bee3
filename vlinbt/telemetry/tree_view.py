"""A py_trees tree as the viewer draws it: stable node paths, edges and a tidy top-down layout.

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

__all__ = ["TreeView", "sanitise", "node_paths", "structure_signature", "STATUS_NAMES"]

_UNSAFE = re.compile(r"[^A-Za-z0-9_\-.]+")

# py_trees status -> the state string logged to the viewer lanes.
STATUS_NAMES: dict[py_trees.common.Status, str] = {
    py_trees.common.Status.SUCCESS: "SUCCESS",
    py_trees.common.Status.FAILURE: "FAILURE",
    py_trees.common.Status.RUNNING: "RUNNING",
    py_trees.common.Status.INVALID: "INVALID",
}

# Horizontal gap between neighbouring leaves and vertical gap between depths, in graph-view units.
X_GAP = 150.0
Y_GAP = 110.0


@functools.lru_cache(maxsize=4096)
def sanitise(name: str) -> str:
    """One entity-path segment from a behaviour name: unsafe runs become ``_``; never empty (cached: the
    same few names are sanitised on every tick)."""
    cleaned = _UNSAFE.sub("_", name).strip("_")
    return cleaned or "_"


def node_paths(root: py_trees.behaviour.Behaviour) -> dict[object, str]:
    """Map each node's ``id`` (uuid) to its stable, readable path of sanitised names."""
    return {node.id: path for node, path in _walk(root)}


def structure_signature(root: py_trees.behaviour.Behaviour) -> tuple[tuple[int, str], ...]:
    """What identifies a tree's structure: each node's object identity and path, in pre-order."""
    return tuple((id(n), p) for n, p in _walk(root))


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
    """A snapshot of a tree's structure: nodes in pre-order with paths, parents, edges and positions.

    ``nodes[i]`` is the behaviour object, ``paths[i]`` its stable path, ``parents[i]`` the index of its
    parent (-1 for the root), ``positions`` an (n, 2) array for the graph view (root on top, y down).
    ``signature`` identifies the structure (object identities and paths) so a change can be detected;
    ``ids`` is the cheaper check the post-tick handler runs.
    """

    nodes: tuple[py_trees.behaviour.Behaviour, ...]
    paths: tuple[str, ...]
    labels: tuple[str, ...]
    parents: tuple[int, ...]
    positions: np.ndarray
    signature: tuple[tuple[int, str], ...]
    ids: tuple[int, ...]  # object identities in ``root.iterate()`` order: a cheap structure check

    @classmethod
    def of(cls, root: py_trees.behaviour.Behaviour) -> TreeView:
        """Take a snapshot of the tree under ``root`` and compute its tidy layout."""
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
            labels=tuple(n.name for n in nodes),
            parents=parents,
            positions=_tidy_layout(nodes, parents),
            signature=tuple((id(n), p) for n, p in walked),
            ids=tuple(map(id, root.iterate())),
        )

    @property
    def edges(self) -> list[tuple[str, str]]:
        """Directed parent -> child edges as pairs of node paths."""
        return [(self.paths[p], self.paths[i]) for i, p in enumerate(self.parents) if p >= 0]

    def __len__(self) -> int:
        return len(self.nodes)


def _tidy_layout(nodes: tuple[py_trees.behaviour.Behaviour, ...], parents: tuple[int, ...]) -> np.ndarray:
    """Leaves on consecutive columns in left-to-right order, each parent centred over its children.

    The simple half of Reingold-Tilford: no subtree compaction, but never an overlap, and O(n).
    """
    n = len(nodes)
    children: list[list[int]] = [[] for _ in range(n)]
    depth = np.zeros(n)
    for i in range(1, n):
        if parents[i] >= 0:
            children[parents[i]].append(i)
            depth[i] = depth[parents[i]] + 1
    x = np.zeros(n)
    next_leaf = 0.0
    for i in range(n):  # pre-order puts leaves left to right
        if not children[i]:
            x[i] = next_leaf
            next_leaf += 1.0
    # Reversed pre-order reaches every child before its parent, so a parent can centre over them.
    for i in reversed(range(n)):
        if children[i]:
            x[i] = 0.5 * (x[children[i][0]] + x[children[i][-1]])
    return np.stack([x * X_GAP, depth * Y_GAP], axis=1).astype(np.float32)

"""Which pixels are which object: one class's detections grouped into objects and matched to names.

A detection's points are a ``Fragment``; an occluder (an arm, another object) can cut one object into
several, so fragments that together still fit the class's footprint form one ``Cluster``. Clusters are
then matched to the object names of that class: a tracked object takes the nearest cluster, the rest go
to the untracked names by size. A fragment the detector tied to one object (``Detection.instance``: the
object's own colour, or the oracle's segmentation) only ever goes to that object, so objects of one class
that look different keep their names however they move.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vlinbt.perception.catalogue import ClassModel
from vlinbt.perception.detection import Detection
from vlinbt.perception.localisation import fit_footprint
from vlinbt.perception.tracking import ObjectTrack

__all__ = ["Fragment", "Cluster", "cluster_fragments", "assign_clusters", "assign_fragments"]


@dataclass
class Fragment:
    """One detection with its back-projected world points; ``complete``: its box does not touch the
    image border (the object may continue outside the frame when it does)."""

    det: Detection
    points: np.ndarray
    complete: bool


@dataclass
class Cluster:
    """Fragments taken for one object."""

    fragments: list[Fragment] = field(default_factory=list)

    @property
    def points(self) -> np.ndarray:
        return np.concatenate([f.points for f in self.fragments])

    @property
    def mask(self) -> np.ndarray:
        out = self.fragments[0].det.mask.copy()
        for f in self.fragments[1:]:
            out |= f.det.mask
        return out

    @property
    def complete(self) -> bool:
        return all(f.complete for f in self.fragments)


def cluster_fragments(frags: list[Fragment], model: ClassModel) -> list[Cluster]:
    """Group fragments of one class into objects: a fragment joins a group when the union still fits
    the class's footprint (an occluder cut the object apart), else it starts its own."""
    clusters: list[Cluster] = []
    limit_long, limit_short = model.size[0] * 1.15 + 0.01, model.size[1] * 1.3 + 0.01
    for f in sorted(frags, key=lambda f: -len(f.points)):
        for c in clusters:
            union = np.concatenate([c.points[:, :2], f.points[:, :2]])
            _, _, ext, _ = fit_footprint(union, model)
            if ext[0] <= limit_long and ext[1] <= limit_short:
                c.fragments.append(f)
                break
        else:
            clusters.append(Cluster([f]))
    return clusters


def assign_clusters(
    names: list[str], clusters: list[Cluster], tracks: dict[str, ObjectTrack]
) -> dict[str, Cluster]:
    """Match clusters to object names: tracked objects take the nearest cluster, the rest go to
    untracked names by size."""
    out: dict[str, Cluster] = {}
    free = list(clusters)
    centres = [c.points[:, :2].mean(0) for c in free]
    tracked = [n for n in names if tracks[n].position is not None]
    pairs = sorted(
        (float(np.linalg.norm(centres[i] - tracks[n].position[:2])), n, i)
        for n in tracked
        for i in range(len(free))
    )
    used: set[int] = set()
    for _, n, i in pairs:
        if n in out or i in used:
            continue
        out[n] = free[i]
        used.add(i)
    rest = sorted((i for i in range(len(free)) if i not in used), key=lambda i: -len(free[i].points))
    for n, i in zip((n for n in names if n not in out), rest):
        out[n] = free[i]
    return out


def assign_fragments(
    names: list[str],
    frags: list[Fragment],
    model: ClassModel,
    tracks: dict[str, ObjectTrack],
    own_look: frozenset[str] | set[str] = frozenset(),
) -> dict[str, Cluster]:
    """One class's fragments matched to its object names: those tied to an object (``det.instance``) are
    that object's alone; the rest are clustered and shared out among the names no detection is tied to
    and that have no look of their own (``own_look``: never the class's colour)."""
    tied: dict[str, list[Fragment]] = {}
    loose: list[Fragment] = []
    for f in frags:
        if f.det.instance is None:
            loose.append(f)
        elif f.det.instance in names:
            tied.setdefault(f.det.instance, []).append(f)
    out: dict[str, Cluster] = {}
    for name, own in tied.items():
        out.update(assign_clusters([name], cluster_fragments(own, model), tracks))
    if loose:
        rest = [n for n in names if n not in tied and n not in own_look]
        out.update(assign_clusters(rest, cluster_fragments(loose, model), tracks))
    return out

"""Read a recording back with Rerun's own reader (``rerun.chunk.RrdReader``), for tests and tools.

``read_recording(path)`` loads every chunk of the file's first recording into plain Python rows, with
helpers for what vlinbt logs: node status at a tick, events, documents, scalar series, images; and
the default blueprint stored beside it (``BlueprintView``: each view's kind, origin, contents and
properties; ``Recording.blueprint``: every blueprint entity's components).
No datafusion needed: chunks are turned into rows from their Arrow record batches.
"""

from __future__ import annotations

import bisect
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from vlinbt.telemetry.blueprint import DOCUMENTS, EVENTS, METRICS, TREE_STATUS

__all__ = ["Row", "Event", "BlueprintView", "Recording", "read_recording", "verify_recording"]


@dataclass(frozen=True)
class Row:
    """One logged row: its entity, whether static, its times (``tick`` int, ``sim_time`` s) and components.

    ``data`` maps a column name such as ``"TextLog:text"`` to the row's list of instances; blobs and
    image buffers come as numpy uint8 arrays.
    """

    entity: str
    static: bool
    times: dict[str, float | int]
    data: dict[str, Any]
    row_id: bytes = b""

    @property
    def tick(self) -> int | None:
        t = self.times.get("tick")
        return None if t is None else int(t)


@dataclass(frozen=True)
class Event:
    """A TextLog line under ``events/<kind>``."""

    tick: int | None
    kind: str
    level: str | None
    text: str


@dataclass(frozen=True)
class BlueprintView:
    """One view of the default blueprint: ``id`` its blueprint entity (``/view/<uuid>``), ``kind``
    (``"TextDocument"``, ``"TimeSeries"``...), ``origin``, ``name``, ``contents`` (its entity-path
    query lines) and ``properties`` (archetype name, such as ``"ForceLink"``, -> its components)."""

    id: str
    kind: str
    origin: str
    name: str
    contents: tuple[str, ...]
    properties: dict[str, dict[str, Any]]

    def shows(self, entity: str) -> bool:
        """Whether the view's contents take ``entity`` (``$origin`` substituted; ``path/**`` is the path
        and everything under it; an exclusion wins over an inclusion)."""
        entity = _abs(entity)
        included = False
        for line in self.contents:
            line = line.strip()
            sign, expr = (line[0], line[1:].strip()) if line[:1] in "+-" else ("+", line)
            if _matches(_abs(expr.replace("$origin", self.origin)), entity):
                if sign == "-":
                    return False
                included = True
        return included


def _matches(expr: str, entity: str) -> bool:
    if expr.endswith("/**"):
        base = expr[:-3].rstrip("/") or "/"
        return entity == base or entity.startswith(base.rstrip("/") + "/")
    return entity == expr.rstrip("/")


def _column_values(col: pa.Array) -> list[Any]:
    typ = col.type
    if (
        pa.types.is_list(typ)
        and pa.types.is_list(typ.value_type)
        and pa.types.is_uint8(typ.value_type.value_type)
    ):
        out: list[Any] = []
        for i in range(len(col)):
            cell = col[i]
            if not cell.is_valid:
                out.append(None)
                continue
            inner = cell.values
            out.append(
                [np.asarray(inner[j].values.to_numpy(zero_copy_only=False)) for j in range(len(inner))]
            )
        return out
    return col.to_pylist()


def _index_values(col: pa.Array) -> list[float | int | None]:
    if pa.types.is_duration(col.type):
        unit = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[col.type.unit]
        return [None if v is None else v * unit for v in col.cast(pa.int64()).to_pylist()]
    if pa.types.is_timestamp(col.type):
        return col.cast(pa.int64()).to_pylist()
    return col.to_pylist()


@dataclass
class Recording:
    """All rows of one recording, by entity path (``/tree/status/root/leaf``), in time order."""

    path: Path
    application_id: str
    rows_by_entity: dict[str, list[Row]] = field(default_factory=dict)
    views: list[tuple[str, str, str]] = field(default_factory=list)  # default blueprint: (kind, origin, name)
    blueprint: dict[str, dict[str, Any]] = field(default_factory=dict)  # blueprint entity -> components
    _lanes: dict[str, str] | None = field(default=None, repr=False)  # node path -> lane (``lane``)

    def blueprint_views(self, kind: str | None = None) -> list[BlueprintView]:
        """The default blueprint's views (of one kind), in the order of their blueprint entities."""
        out = []
        for entity, comp in sorted(self.blueprint.items()):
            if "ViewBlueprint:class_identifier" not in comp:
                continue
            view_kind = comp["ViewBlueprint:class_identifier"][0]
            if kind is not None and view_kind != kind:
                continue
            props = {
                sub[len(entity) + 1 :]: c for sub, c in self.blueprint.items() if sub.startswith(entity + "/")
            }
            contents = tuple(props.get("ViewContents", {}).get("ViewContents:query", ["$origin/**"]))
            name = comp.get("ViewBlueprint:display_name") or [""]
            origin = _abs(comp["ViewBlueprint:space_origin"][0])
            out.append(BlueprintView(entity, view_kind, origin, name[0], contents, props))
        return out

    def entities(self) -> list[str]:
        """Every entity path that has at least one row."""
        return sorted(self.rows_by_entity)

    def rows(self, entity: str, component: str | None = None) -> list[Row]:
        """Rows of ``entity`` (static first, then by tick), only those carrying ``component`` if given."""
        rows = self.rows_by_entity.get(_abs(entity), [])
        return [r for r in rows if component is None or r.data.get(component) is not None]

    def values(self, entity: str, component: str) -> list[tuple[int | None, Any]]:
        """``(tick, instances)`` for every row of ``entity`` that carries ``component``."""
        return [(r.tick, r.data[component]) for r in self.rows(entity, component)]

    def latest(self, entity: str, component: str, tick: int) -> Any:
        """The instances of ``component`` as the viewer shows them at ``tick`` (latest at, static wins)."""
        rows = self.rows(entity, component)
        static = [r for r in rows if r.static]
        if static:
            return static[-1].data[component]
        temporal = [r for r in rows if r.tick is not None]
        ticks = [r.tick for r in temporal]
        i = bisect.bisect_right(ticks, tick)
        return temporal[i - 1].data[component] if i else None

    def lane(self, node_path: str) -> str:
        """The status lane entity of the node at ``node_path`` (``vlinbt/plan_1/...``): the lane whose
        ``node_path`` says so (``/tree/status/7_Reach_above_handle``), else ``/tree/status/<node_path>``
        (recordings made before lanes were named after their nodes)."""
        if self._lanes is None:
            prefix = f"/{TREE_STATUS}/"
            self._lanes = {
                r.data["node_path"][0]: e
                for e, rows in self.rows_by_entity.items()
                if e.startswith(prefix)
                for r in rows
                if r.static and r.data.get("node_path")
            }
        return self._lanes.get(node_path, _abs(f"{TREE_STATUS}/{node_path}"))

    def lane_states(self, node_path: str) -> list[tuple[int | None, list[str]]]:
        """Every row of a node's lane as ``(tick, states)``: its status first, then ``FAILED`` while a
        node that failed is ticked again (``[]`` where the lane was cleared)."""
        return [(t, list(v)) for t, v in self.values(self.lane(node_path), "StateChange:state")]

    def status_at(self, node_path: str, tick: int) -> str | None:
        """A node's status lane at ``tick`` (``"RUNNING"``...), None before its first state."""
        v = self.latest(self.lane(node_path), "StateChange:state", tick)
        return v[0] if v else None

    def status_changes(self, node_path: str) -> list[tuple[int | None, str | None]]:
        """Every status change logged for a node, as ``(tick, state)``."""
        return [(t, v[0] if v else None) for t, v in self.values(self.lane(node_path), "StateChange:state")]

    def events(self, kind: str | None = None) -> list[Event]:
        """Event lines, in tick order, of one kind or of all kinds."""
        out = []
        prefix = f"/{EVENTS}/"
        for entity, rows in self.rows_by_entity.items():
            if not entity.startswith(prefix):
                continue
            k = entity[len(prefix) :]  # nested kinds read back as "a/b"
            if kind is not None and k != kind:
                continue
            for r in rows:
                if r.data.get("TextLog:text"):
                    lvl = r.data.get("TextLog:level")
                    out.append(Event(r.tick, k, lvl[0] if lvl else None, r.data["TextLog:text"][0]))
        return sorted(out, key=lambda e: e.tick if e.tick is not None else -1)

    def document(self, name: str) -> str | None:
        """The last version of a text document."""
        rows = self.rows(f"{DOCUMENTS}/{name}", "TextDocument:text")
        return rows[-1].data["TextDocument:text"][0] if rows else None

    def scalars(self, name: str) -> list[tuple[int | None, float]]:
        """A scalar series as ``(tick, value)``."""
        path = METRICS + "/" + name
        return [(t, v[0]) for t, v in self.values(path, "Scalars:scalars")]


def _abs(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity


def read_recording(path: Path | str) -> Recording:
    """Load the first recording store of an ``.rrd`` file into rows (raises if the file is unreadable)."""
    path = Path(path)
    reader = RrdReader(str(path))
    stores = reader.recordings()
    app = stores[0].application_id if stores else ""
    by_entity: dict[str, list[Row]] = defaultdict(list)
    for chunk in reader.stream().to_chunks():
        batch = chunk.to_record_batch()
        index_cols: dict[str, list[Any]] = {}
        data_cols: dict[str, list[Any]] = {}
        row_ids: list[bytes] = [b""] * batch.num_rows
        for i, f in enumerate(batch.schema):
            kind = (f.metadata or {}).get(b"rerun:kind", b"").decode()
            if kind == "index":
                index_cols[f.name] = _index_values(batch.column(i))
            elif kind == "data":
                data_cols[f.name] = _column_values(batch.column(i))
            elif f.name == "rerun.controls.RowId":
                row_ids = batch.column(i).to_pylist()
        static = chunk.is_static
        for r in range(batch.num_rows):
            times = {k: v[r] for k, v in index_cols.items() if v[r] is not None}
            data = {k: v[r] for k, v in data_cols.items() if v[r] is not None}
            by_entity[chunk.entity_path].append(Row(chunk.entity_path, static, times, data, row_ids[r]))
    for rows in by_entity.values():
        # Row ids are time-ordered TUIDs: within one tick, rows keep the order they were logged in.
        rows.sort(key=lambda r: (not r.static, r.times.get("tick", -1), r.row_id))
    blueprint = _blueprint(reader)
    views = sorted(
        (
            c["ViewBlueprint:class_identifier"][0],
            c["ViewBlueprint:space_origin"][0],
            (c.get("ViewBlueprint:display_name") or [""])[0],
        )
        for c in blueprint.values()
        if c.get("ViewBlueprint:class_identifier") and c.get("ViewBlueprint:space_origin")
    )
    return Recording(path, app, dict(by_entity), views, blueprint)


def _blueprint(reader: RrdReader) -> dict[str, dict[str, Any]]:
    """The file's last blueprint store (the default blueprint the viewer opens): each entity's components,
    the last value logged of each (static rows win)."""
    out: dict[str, dict[str, Any]] = defaultdict(dict)
    stores = [reader.stream(store=store).to_chunks() for store in reader.blueprints()]
    if not stores:
        return {}
    # the last one sent is the default the viewer opens: the store with the newest row (row ids are
    # time-ordered TUIDs; the reader lists stores in no particular order)
    chunks = max(stores, key=lambda cs: max((_last_row_id(c) for c in cs), default=b""))
    for chunk in chunks:
        batch = chunk.to_record_batch()
        names = [
            f.name for f in batch.schema if (f.metadata or {}).get(b"rerun:kind", b"").decode() == "data"
        ]
        for row in batch.select(names).to_pylist():
            out[chunk.entity_path].update({k: v for k, v in row.items() if v is not None})
    return dict(out)


def _last_row_id(chunk: Any) -> bytes:
    ids = chunk.to_record_batch().column("rerun.controls.RowId").to_pylist()
    return max(ids, default=b"")


def verify_recording(path: Path | str, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Run Rerun's own ``rerun rrd verify`` (footer included) on a file: ``(ok, what it said)``.

    This is the viewer's loader checking that every chunk can be loaded and interpreted, and that the
    file was finished (a recording cut off mid-write has no footer and fails).
    """
    cmd = [sys.executable, "-m", "rerun", "rrd", "verify", "--check-footers", "true", str(path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    lines = [ln for ln in (done.stdout + done.stderr).splitlines() if ln.strip()]
    # The CLI prints a first-run analytics notice; keep only its verdict lines.
    verdict = [
        ln.strip()
        for ln in lines
        if "verif" in ln.lower() or "error" in ln.lower() or "missing" in ln.lower()
    ]
    return done.returncode == 0, "\n".join(verdict)

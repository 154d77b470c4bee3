"""Queued rows sent to Rerun as one Arrow record batch: the cheap way to flush many series at once.

``send_columns`` builds its Arrow arrays through Rerun's archetype machinery, about 0.2 ms per call on
this machine, one call per entity. A record batch whose columns carry Rerun's field metadata
(``rerun:kind``, ``rerun:entity_path``, ``rerun:component``...) is split into one chunk per entity by
Rerun itself, so many series sharing their ticks go out in a single ``send_record_batch`` call.
``row_chunks`` builds those chunks without sending them: one ``send_chunks`` call can then take every
batch of a flush (each call has a fixed cost of some hundred microseconds once the caches are cold).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyarrow as pa
from rerun.chunk import Chunk

__all__ = ["component_field", "flat_array", "row_chunks", "skip_pyarrow_pandas_probe"]

_TICK = pa.field(
    "tick", pa.int64(), nullable=False, metadata={b"rerun:kind": b"index", b"rerun:index_name": b"tick"}
)
_SIM = pa.field(
    "sim_time",
    pa.duration("ns"),
    nullable=False,
    metadata={b"rerun:kind": b"index", b"rerun:index_name": b"sim_time"},
)


def component_field(entity: str, descriptor: object, value_type: pa.DataType) -> pa.Field:
    """The Arrow field of one component column of ``entity`` (one instance per row)."""
    entity = entity if entity.startswith("/") else "/" + entity
    return pa.field(
        f"{entity}:{descriptor.component}",
        pa.list_(value_type),
        nullable=True,
        metadata={
            b"rerun:kind": b"data",
            b"rerun:entity_path": entity.encode(),
            b"rerun:component": descriptor.component.encode(),
            b"rerun:archetype": (descriptor.archetype or "").encode(),
            b"rerun:component_type": (descriptor.component_type or "").encode(),
        },
    )


def flat_array(
    values: np.ndarray | Sequence[float], dtype: type = np.float64, type_: pa.DataType | None = None
) -> pa.Array:
    """A numpy vector as an Arrow array without nulls, sharing its memory: ``pa.array`` takes a slower
    path (through pandas compatibility code, for a duration type), which a flush pays cold."""
    data = np.ascontiguousarray(values, dtype=dtype)
    kind = type_ if type_ is not None else pa.from_numpy_dtype(data.dtype)
    return pa.Array.from_buffers(kind, len(data), [None, pa.py_buffer(data)])


def row_chunks(
    ticks: Sequence[int] | np.ndarray,
    sims: Sequence[float | None] | np.ndarray,
    columns: Sequence[tuple[pa.Field, pa.Array] | tuple[pa.Field, pa.Array, np.ndarray]],
) -> list[Chunk]:
    """``len(ticks)`` rows as chunks (one per entity), for one ``send_chunks`` call that takes many
    batches at once (``Chunk.from_record_batch`` + ``send_chunks`` is about 3x cheaper than
    ``send_record_batch`` for small batches). Each column is a flat array with one value per row;
    ``sim_time`` (seconds; None or NaN where a row has none) is included only when every row has one.

    A column may come with a mask (``(field, values, present)``): then it has a value only in the rows
    where ``present`` is True (``values`` holds those, in order) and null in the others, which Rerun
    reads as "not logged in this row", as in the chunks its own batcher merges from ``log`` calls. One
    batch for series at different rates costs one ``from_record_batch``, not one a rate.
    """
    n = len(ticks)
    if n == 0 or not columns:
        return []
    fields = [_TICK]
    arrays: list[pa.Array] = [flat_array(ticks, np.int64)]
    seconds = np.asarray(sims, dtype=np.float64)  # None -> NaN
    if not np.isnan(seconds).any():
        fields.append(_SIM)
        arrays.append(flat_array(np.round(seconds * 1e9), np.int64, _SIM.type))
    # Lists built from their buffers: ``ListArray.from_arrays`` with a mask imports pyarrow.compute (0.2 s
    # of a run's first flush) to invert it, and validates every array it makes.
    offsets = pa.py_buffer(np.arange(n + 1, dtype=np.int32))
    sparse: dict[int, tuple[pa.Buffer, pa.Buffer, int]] = {}  # per mask object: validity, offsets, nulls
    for f, values, *present in columns:
        fields.append(f)
        if present:
            key = id(present[0])
            if key not in sparse:
                valid = np.asarray(present[0], dtype=bool)
                at = np.zeros(n + 1, dtype=np.int32)
                np.cumsum(valid, out=at[1:])
                bits = pa.py_buffer(np.packbits(valid, bitorder="little"))
                sparse[key] = (bits, pa.py_buffer(at), n - int(at[-1]))
            bits, starts, nulls = sparse[key]
            if len(values) != int(np.frombuffer(starts, dtype=np.int32)[-1]):
                raise ValueError(f"row_chunks: {f.name} has {len(values)} values for its present rows")
            arrays.append(pa.Array.from_buffers(f.type, n, [bits, starts], nulls, children=[values]))
        else:
            if len(values) != n:
                raise ValueError(f"row_chunks: {f.name} has {len(values)} values for {n} rows")
            arrays.append(pa.Array.from_buffers(f.type, n, [None, offsets], 0, children=[values]))
    batch = pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))
    return Chunk.from_record_batch(batch)


def skip_pyarrow_pandas_probe() -> None:
    """Spare the run pyarrow's import of pandas (0.7 s of a run's start-up, more than anything else it
    imports). pyarrow's first ``pa.array`` of a Python list (Rerun makes one for every string component)
    asks whether the list is a pandas object by importing pandas once. Answered here with pandas hidden,
    pyarrow notes "no pandas" for those checks only: what needs pandas (``to_pandas``) imports it again.
    Nothing is done when pandas is already imported (the check is then free)."""
    import sys

    if "pandas" in sys.modules:
        return

    class _NoPandas:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name == "pandas":
                raise ModuleNotFoundError("pandas is hidden from pyarrow's probe", name=name)

    sys.meta_path.insert(0, _NoPandas)
    try:
        pa.array(["probe"])
    finally:
        sys.meta_path.remove(_NoPandas)

"""A recording run does not import pandas (pyarrow would, 0.7 s of start-up, to ask whether a list is a
pandas object) nor pyarrow.compute (0.2 s; it inverted a mask); what does need pandas still gets it. The
lists ``row_chunks`` builds from buffers are the ones ``ListArray.from_arrays`` builds; a camera frame's JPEG
(OpenCV's encoder, cheaper than Rerun's through Pillow) decodes to the frame."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys
from vlinbt.telemetry import Telemetry
with Telemetry(rrd_path=sys.argv[1]) as tele:
    tele.set_time(0, 0.0)
    tele.event("plan", "(open-drawer left drawer_left)")
    tele.document("pddl/plan", "(open-drawer left drawer_left)")
    tele.batches.scalar_columns([0, 1, 2], [0.0, 0.1, 0.2], {"a": [1.0, 2.0, 3.0], "b": ([4.0], [False, True, False])})
print("pandas" in sys.modules, "pyarrow.compute" in sys.modules)
import pyarrow as pa
print(type(pa.table({"a": [1, 2]}).to_pandas()).__name__)
"""


def test_a_recording_imports_no_pandas_and_pyarrow_still_converts_to_pandas(tmp_path):
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path / "x.rrd")], capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["False", "False", "DataFrame"], out.stderr
    assert (tmp_path / "x.rrd").stat().st_size > 0


def test_row_chunks_lists_are_the_ones_from_arrays_builds():
    import numpy as np
    import pyarrow as pa

    from vlinbt.telemetry.arrow_rows import flat_array, row_chunks

    rng = np.random.default_rng(0)
    n = 37
    present = rng.random(n) < 0.4
    dense = flat_array(rng.random(n))
    sparse = flat_array(rng.random(int(present.sum())))
    field = pa.field("x", pa.list_(pa.float64()))
    sparse_field = pa.field("y", pa.list_(pa.float64()))
    (chunk,) = row_chunks(np.arange(n), np.arange(n) * 0.1, [(field, dense), (sparse_field, sparse, present)])
    batch = chunk.to_record_batch()
    at = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(present, out=at[1:])
    want_sparse = pa.ListArray.from_arrays(pa.array(at), sparse, mask=pa.array(~present))
    want_dense = pa.ListArray.from_arrays(pa.array(np.arange(n + 1, dtype=np.int32)), dense)
    names = batch.schema.names
    got_dense = batch.column(next(i for i, c in enumerate(names) if c.endswith("x")))
    got_sparse = batch.column(next(i for i, c in enumerate(names) if c.endswith("y")))
    assert got_dense.equals(want_dense)
    assert got_sparse.equals(want_sparse) and got_sparse.null_count == n - int(present.sum())


def test_a_jpeg_frame_decodes_to_the_frame_it_was_made_from():
    import cv2
    import numpy as np

    from vlinbt.telemetry.camera_frames import jpeg_image

    yy, xx = np.mgrid[0:240, 0:320]
    rgb = np.stack([xx * 255 // 320, yy * 255 // 240, np.full_like(xx, 90)], axis=2).astype(np.uint8)
    rgb[100:140, 150:200] = (20, 60, 200)  # a blue box on the gradient
    enc = jpeg_image(rgb)
    assert enc.media_type.as_arrow_array().to_pylist() == ["image/jpeg"]
    blob = np.asarray(enc.blob.as_arrow_array().to_pylist()[0], dtype=np.uint8)
    back = cv2.cvtColor(cv2.imdecode(blob, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert back.shape == rgb.shape
    assert np.abs(back.astype(int) - rgb).mean() < 3
    assert np.abs(back[110:130, 160:190].astype(int) - (20, 60, 200)).max() < 25  # colours keep their channel

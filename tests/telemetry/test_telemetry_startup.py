"""A recording run does not import pandas (pyarrow would, 0.7 s of start-up, to ask whether a list is a
pandas object); what does need pandas still gets it."""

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
print("pandas" in sys.modules)
import pyarrow as pa
print(type(pa.table({"a": [1, 2]}).to_pandas()).__name__)
"""


def test_a_recording_imports_no_pandas_and_pyarrow_still_converts_to_pandas(tmp_path):
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path / "x.rrd")], capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["False", "DataFrame"], out.stderr
    assert (tmp_path / "x.rrd").stat().st_size > 0

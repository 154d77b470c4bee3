"""Ctrl-C during the tables stops the runs still going and reports the seeds every method finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest


@pytest.mark.slow
def test_ctrl_c_reports_the_finished_seeds_and_stops_the_workers(tmp_path):
    records, out = tmp_path / "records.jsonl", tmp_path / "tables.json"
    # A terminal's Ctrl-C reaches a bench whose SIGINT is Python's default; a test suite started in the
    # background of a non-interactive shell (`.ci/run &`) hands its children SIGINT ignored, so the bench is
    # started with the default handler put back, as a terminal would have it.
    restore = (
        "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "sys.argv[0] = 'vlinbt.bench'; runpy.run_module('vlinbt.bench', run_name='__main__', alter_sys=True)"
    )
    cmd = [sys.executable, "-c", restore, "tables", "--runs", "6", "--workers", "2",
           "--scenarios", "dynamic_pick_place", "--methods", "vlinbt", "--llm-latency-s", "0",
           "--max-sim-s", "2", "--no-progress", "--records", str(records), "--json", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})  # fmt: skip
    deadline = time.monotonic() + 400
    while not (records.exists() and records.read_text().count("\n") >= 1):
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)  # what a terminal's Ctrl-C sends the bench
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-2000:]
    assert "tables: interrupted; reporting seeds" in err
    entry = json.loads(out.read_text())["dynamic_pick_place"]["vlinbt"]
    done = [json.loads(x)["seed"] for x in records.read_text().splitlines()]
    assert 1 <= entry["runs"] < 6 and set(entry["seeds"]) <= set(done)
    assert entry["seeds"] == sorted(entry["seeds"])

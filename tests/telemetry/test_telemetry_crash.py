"""A run that raises, is interrupted, or never calls close still leaves a complete, readable recording."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import vlinbt
from vlinbt.telemetry import read_recording, verify_recording

pytestmark = pytest.mark.slow  # records in subprocesses that crash or are interrupted

REPO = Path(vlinbt.__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent

# The producer: the mission tree from conftest, ticked with telemetry, scalars, a tick trace (as the
# executor hands its ticks over) and events each tick.
PRODUCER = textwrap.dedent(
    """
    import signal, sys, time
    from pathlib import Path
    # Ctrl-C as a shell delivers it, whatever SIGINT disposition the child inherited (an ignored one
    # would mean no KeyboardInterrupt). The inherited disposition is printed, so a run that hangs here
    # says whether an ignored SIGINT is why.
    print("inherited SIGINT:", signal.getsignal(signal.SIGINT), file=sys.stderr, flush=True)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.path.insert(0, {here!r})
    from conftest import mission_tree
    from vlinbt.telemetry import Telemetry

    mode, rrd = sys.argv[1], Path(sys.argv[2])
    tree = mission_tree()
    tele = Telemetry(rrd_path=rrd, flush_every=100)  # nothing batched is sent before the crash
    tele.attach(tree)
    trace = tele.tick_trace([], 0, {{}})  # no robots to draw

    def run():
        for t in range(10_000):
            tele.set_time(t, t / 30.0)
            tree.tick()
            tele.scalars({{"tick_ms": 0.3 + t}})
            trace.sample(t, t / 30.0, [], [], t, 0, False)  # (tick_ms comes from the scalars above)
            if t == 2:
                tele.event("replan", "grasp slipped; replanning", "WARN")
                if mode == "raise":
                    raise RuntimeError("simulated crash at tick 2")
                if mode == "interrupt":
                    (rrd.parent / "ready").write_text("ready")
            if mode == "interrupt":
                time.sleep(0.01)
            if mode == "no_close" and t == 3:
                raise RuntimeError("crash without a finally")

    if mode == "no_close":
        run()  # the atexit hook is all that closes the recording
    else:
        try:
            run()
        except BaseException as exc:
            tele.event("result", f"run aborted: {{type(exc).__name__}}", "ERROR")
            raise
        finally:
            tele.close()
    """
)


def _start(tmp_path: Path, mode: str) -> tuple[subprocess.Popen, Path]:
    script = tmp_path / "producer.py"
    script.write_text(PRODUCER.format(here=str(HERE)))
    rrd = tmp_path / "run.rrd"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, str(script), mode, str(rrd)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return proc, rrd


def _assert_complete(rrd: Path, last_tick: int) -> None:
    ok, said = verify_recording(rrd)  # Rerun's own loader, footer included: the file was finished
    assert ok, said
    rec = read_recording(rrd)
    assert rec.status_at("mission/fetch/reach_cup", 2) == "RUNNING"
    assert rec.status_at("mission/fetch/look_in_drawer", 1) == "FAILURE"
    (replan,) = rec.events("replan")
    assert (replan.tick, replan.level, replan.text) == (2, "WARN", "grasp slipped; replanning")
    # The batched scalars were still queued at the crash: close() sent them.
    ticks = [t for t, _ in rec.scalars("tick_ms")]
    assert ticks[:3] == [0, 1, 2] and ticks[-1] >= last_tick
    # and so were the tick trace's rows (its series are derived when they are sent)
    retargets = rec.scalars("retargets")
    assert retargets[:3] == [(0, 0.0), (1, 1.0), (2, 2.0)] and retargets[-1][0] >= last_tick - 1


def test_recording_is_complete_after_the_producer_raised(tmp_path):
    proc, rrd = _start(tmp_path, "raise")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "simulated crash at tick 2" in err
    _assert_complete(rrd, last_tick=2)
    (result,) = read_recording(rrd).events("result")
    assert (result.level, result.text) == ("ERROR", "run aborted: RuntimeError")


def test_recording_is_complete_after_ctrl_c(tmp_path):
    proc, rrd = _start(tmp_path, "interrupt")
    deadline = time.monotonic() + 60
    while not (tmp_path / "ready").exists():
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    _assert_complete(rrd, last_tick=2)
    (result,) = read_recording(rrd).events("result")
    assert result.text == "run aborted: KeyboardInterrupt"


def test_recording_is_closed_at_exit_when_nobody_called_close(tmp_path):
    proc, rrd = _start(tmp_path, "no_close")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "crash without a finally" in err
    _assert_complete(rrd, last_tick=3)


def test_verifier_rejects_a_recording_cut_off_mid_write(tmp_path):
    proc, rrd = _start(tmp_path, "raise")
    proc.communicate(timeout=60)
    data = rrd.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) // 2])
    ok, said = verify_recording(cut)
    assert not ok and said

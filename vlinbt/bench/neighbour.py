"""A busy neighbour: another process that keeps one core busy while a benchmark times something.

A user's machine is rarely quiet (a Rerun viewer, a second run, a table worker), and code that waits on
another core, such as a BLAS thread pool, is slow only then. ``busy_neighbour()`` starts a Python process
that spins, pinned to the last core this process may use (the "other core" of a 2-core machine), and
ends it when the block ends.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["busy_neighbour"]

_SPIN = "while True:\n    pass\n"


@contextmanager
def busy_neighbour(settle_s: float = 0.3) -> Iterator[int | None]:
    """Run the block beside a spinning process; yields the core it is pinned to (None if not pinned)."""
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    proc = subprocess.Popen([sys.executable, "-c", _SPIN], stdin=subprocess.DEVNULL)
    core = None
    try:
        if len(cores) > 1:
            core = cores[-1]
            os.sched_setaffinity(proc.pid, {core})
        time.sleep(settle_s)  # let it start spinning before the timing starts
        yield core
    finally:
        proc.kill()
        proc.wait()

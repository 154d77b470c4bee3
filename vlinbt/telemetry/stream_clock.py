"""``StreamClock``: a recording's Rerun stream and the run's time that what is logged next carries.

The executor sets the time once a tick (``Telemetry.set_time``: the tick and the sim time); the parts of
the recorder (the tree's status, the batches, the facade's events and frames) read it from here. The
clock also keeps when the batches are due (``flushed``, ``flush_every``), so that a per-tick caller
holding the clock (``RunRecording``) can set the time itself and call ``set_time`` only when a send is
due. The
stream's own timelines are set lazily, by ``stream()``, when something is logged row by row: most ticks
log nothing directly (batched rows carry their own time columns), and setting the stream's time on
every tick would cost more than the rest of an idle tick's telemetry.
"""

from __future__ import annotations

import rerun as rr

from vlinbt.telemetry.tree_view import sanitise

__all__ = ["StreamClock", "entity_path"]


class StreamClock:
    """The recording stream ``rec`` and the current ``tick`` (sequence) and ``sim`` time (seconds, or
    None before the executor gave one); the batches are due when ``tick`` is ``flush_every`` or more
    ticks from ``flushed``, the tick they were last sent at (either way: a restarted clock still sends)."""

    __slots__ = ("tick", "sim", "flushed", "flush_every", "rec", "_stamped")

    def __init__(self, rec: rr.RecordingStream, flush_every: int) -> None:
        self.tick = 0
        self.sim: float | None = None
        self.flushed = 0
        self.flush_every = flush_every
        self.rec = rec
        self._stamped: tuple[int, float | None] | None = None  # the time the stream's timelines are at

    def stream(self) -> rr.RecordingStream:
        """The recording stream with its timelines ``tick`` and ``sim_time`` at the current time."""
        now = (self.tick, self.sim)
        if now != self._stamped:
            self._stamped = now
            self.rec.set_time("tick", sequence=now[0])
            if now[1] is not None:
                self.rec.set_time("sim_time", duration=now[1])
        return self.rec


def entity_path(root: str, name: str) -> str:
    """``root/<name>`` with each ``/``-separated part of ``name`` sanitised."""
    return root + "/" + "/".join(sanitise(part) for part in name.split("/") if part)

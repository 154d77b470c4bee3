"""``StreamClock``: a recording's Rerun stream and the run's time that what is logged next carries.

The executor sets the time once a tick (``Telemetry.set_time``: the tick and the sim time); the parts of
the recorder (the tree's status, the batches, the facade's events and frames) read it from here. The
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
    None before the executor gave one)."""

    __slots__ = ("tick", "sim", "rec", "_stamped")

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.tick = 0
        self.sim: float | None = None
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

"""Ctrl-C (SIGINT) and SIGTERM end a run the same way, and never get lost.

``install()`` (the CLIs call it first) replaces both handlers: the signal is remembered and ``Interrupted``
(a ``KeyboardInterrupt``) is raised in the main thread. Code that might swallow the exception (a library
catching everything around a subprocess) cannot swallow the request: the control loop and the planner
call ``check()``, which raises again while a request is pending. Inside ``deferred()`` (writing the report
and closing the recording) a signal is only remembered, so a second Ctrl-C cannot cut the report short. Child processes (Fast Downward) run in a
session of their own, so a terminal's Ctrl-C reaches only vlinbt, which stops them.

Exit codes follow the shell's convention: 128 + the signal number (130 for SIGINT, 143 for SIGTERM).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "install", "check", "requested", "exit_code", "clear", "deferred"]

_pending: int | None = None
_defer_depth = 0


class Interrupted(KeyboardInterrupt):
    """The run was asked to stop by ``signum`` (SIGINT or SIGTERM)."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _handler(signum: int, frame: object) -> None:
    global _pending
    _pending = signum
    if _defer_depth == 0:
        raise Interrupted(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Inside, a signal is only remembered (the report and the recording are being written); a pending
    request is raised by the next ``check()`` after the block, not in the middle of it."""
    global _defer_depth
    _defer_depth += 1
    try:
        yield
    finally:
        _defer_depth -= 1


def install() -> None:
    """Handle SIGINT and SIGTERM as ``Interrupted`` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _handler)


def requested() -> int | None:
    """The signal number of a pending stop request, or None."""
    return _pending


def check() -> None:
    """Raise ``Interrupted`` if a stop was requested (also after something swallowed the first raise)."""
    if _pending is not None:
        raise Interrupted(_pending)


def exit_code(exc: BaseException | None = None) -> int:
    """128 + the signal that stopped the run (130 for a bare KeyboardInterrupt)."""
    signum = getattr(exc, "signum", None) or _pending or signal.SIGINT
    return 128 + int(signum)


def clear() -> None:
    """Forget a pending request (tests, and a library user who handled it)."""
    global _pending
    _pending = None

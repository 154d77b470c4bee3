"""One BLAS thread for the small matrix products of a control tick.

numpy's BLAS (OpenBLAS) splits a product over its thread pool once it passes a few hundred thousand
flops, as the actor's (2, 173) x (173, 1024) input product does. Each such call then waits for a worker
thread on another core; when another process keeps that core busy, the wait is a scheduler time slice,
and a 0.5 ms policy step becomes 7-20 ms. ``one_blas_thread`` runs a function with the BLAS pool set to
one thread and restores the pool's size afterwards, so the rest of the process keeps its threads.

The pool's size is the process's: while a decorated call runs, other threads' products also get one
thread. The limit is entered once however deeply decorated functions nest: inner calls only count.
BLAS splits a product over the rows and columns of its result, not its inner sum, so one thread gives
the same numbers to the bit (the tests compare them).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = ["one_blas_thread", "blas_limit"]

F = TypeVar("F", bound=Callable[..., Any])

_lock = threading.Lock()
_depth = 0  # decorated calls in progress (any thread): the limit is set by the first, restored by the last
_saved: list[tuple[Any, int]] = []  # (library controller, its thread count before the limit)
_libs: list[Any] | None = None  # threadpoolctl's controllers of the loaded BLAS libraries, found once
_enabled = True


def _blas_libraries() -> list[Any]:
    global _libs
    if _libs is None:
        import numpy  # noqa: F401  (its BLAS must be loaded before the libraries are looked up)
        from threadpoolctl import ThreadpoolController

        _libs = list(ThreadpoolController().select(user_api="blas").lib_controllers)
    return _libs


def _enter() -> None:
    global _depth
    with _lock:
        _depth += 1
        if _depth == 1 and _enabled:
            for lib in _blas_libraries():
                n = lib.get_num_threads()
                if n != 1:
                    _saved.append((lib, n))
                    lib.set_num_threads(1)


def _exit() -> None:
    global _depth
    with _lock:
        _depth -= 1
        if _depth == 0:
            while _saved:
                lib, n = _saved.pop()
                lib.set_num_threads(n)


def one_blas_thread(fn: F) -> F:
    """Decorator: ``fn`` runs with numpy's BLAS limited to one thread (restored when it returns)."""

    @functools.wraps(fn)
    def limited(*args, **kwargs):
        _enter()
        try:
            return fn(*args, **kwargs)
        finally:
            _exit()

    return limited  # type: ignore[return-value]


@contextmanager
def blas_limit(enabled: bool) -> Iterator[None]:
    """Within the block, ``one_blas_thread`` limits the pool (True, the default) or leaves it as it is
    (False: for benchmarks that show what the limit saves)."""
    global _enabled
    with _lock:
        before, _enabled = _enabled, enabled
    try:
        yield
    finally:
        with _lock:
            _enabled = before

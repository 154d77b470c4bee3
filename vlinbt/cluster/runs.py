"""Runs to records, on a local process pool or as Ray tasks: the one code path every sweep uses.

``map_runs(run, tasks, workers=, ray=, initializer=, lost=)`` yields ``run(task)`` for every task as the
runs finish (finishing order, so a caller can stream them to disk and stop early). ``ray=None`` runs
them in ``workers`` spawned processes (in this process when ``workers <= 1``); ``ray=LOCAL`` starts Ray
on this machine with ``workers`` CPUs, any other value joins the Ray cluster at that address. Either way
each run sits on one CPU and the worker that runs it has called ``initializer`` first.

A run whose worker dies (killed, out of memory, a node lost) or whose function raises is run once more;
if it fails again it is answered by ``lost(task, reason)``, a record saying so: no task is dropped.
Leaving the loop early (a time budget, Ctrl-C) cancels the runs not yet finished.
"""

from __future__ import annotations

import contextlib
import multiprocessing
from collections import deque
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from vlinbt.cluster.session import connect, disconnect

__all__ = ["map_runs", "ATTEMPTS"]

T = TypeVar("T")
R = TypeVar("R")

ATTEMPTS = 2  # a failed run is tried once more before it is recorded as lost


def map_runs(
    run: Callable[[T], R],
    tasks: Sequence[T],
    *,
    workers: int,
    ray: str | None = None,
    initializer: Callable[[], None] | None = None,
    lost: Callable[[T, str], R],
    attempts: int = ATTEMPTS,
) -> Generator[R, None, None]:
    """Each task's record, in the order the runs finish (see the module docstring)."""
    if ray is not None:
        return _ray_runs(run, tasks, ray, workers, initializer, lost, attempts)
    if workers <= 1:
        return _in_process(run, tasks, initializer)
    return _process_pool(run, tasks, workers, initializer, lost, attempts)


def _in_process(
    run: Callable[[T], R], tasks: Sequence[T], initializer: Callable[[], None] | None
) -> Generator[R, None, None]:
    if initializer is not None:
        initializer()
    for task in tasks:
        yield run(task)


def _reason(exc: BaseException, tries: int) -> str:
    cause = getattr(exc, "cause", None)  # a Ray task that raised carries the run's own exception
    if isinstance(cause, BaseException):
        exc = cause
    first = (str(exc).strip().splitlines() or [""])[0][:300]
    return f"run lost after {tries} tries: {type(exc).__name__}: {first}"


def _process_pool(
    run: Callable[[T], R],
    tasks: Sequence[T],
    workers: int,
    initializer: Callable[[], None] | None,
    lost: Callable[[T, str], R],
    attempts: int,
) -> Generator[R, None, None]:
    # spawn: a fresh interpreter per worker, nothing inherited from PyBullet or torch threads here.
    # At most `workers` runs are handed out at a time, so a pool broken by a dead worker charges a try
    # only to the runs that were running in it; those are tried again one at a time, so that the run
    # that kills its worker cannot take an innocent one down with it twice.
    ctx = multiprocessing.get_context("spawn")
    todo: deque[int] = deque(range(len(tasks)))
    again: deque[int] = deque()
    tries = [0] * len(tasks)
    running: dict[Future, int] = {}
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=initializer)
    broken = False
    try:
        while todo or again or running:
            if broken and not running:
                pool.shutdown(wait=True)
                pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=initializer)
                broken = False
            if not broken and again:
                if not running:
                    i = again.popleft()
                    running[pool.submit(run, tasks[i])] = i
            elif not broken:
                while todo and len(running) < workers:
                    i = todo.popleft()
                    running[pool.submit(run, tasks[i])] = i
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                i = running.pop(fut)
                exc = fut.exception()
                if exc is None:
                    yield fut.result()
                    continue
                broken = broken or isinstance(exc, BrokenProcessPool)
                tries[i] += 1
                if tries[i] < attempts:
                    again.append(i)
                else:
                    yield lost(tasks[i], _reason(exc, tries[i]))
    finally:
        _stop_pool(pool)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the workers now (a run in progress is abandoned, not awaited)."""
    pool.shutdown(wait=False, cancel_futures=True)
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14+
    if terminate is not None:
        terminate()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.join(timeout=5)


_initialised: set[str] = set()


def _call_in_worker(run: Callable[[Any], Any], initializer: Callable[[], None] | None, task: Any) -> Any:
    """The body of a Ray task: the worker's initializer once per worker process, then the run."""
    if initializer is not None:
        key = f"{initializer.__module__}.{initializer.__qualname__}"
        if key not in _initialised:
            initializer()
            _initialised.add(key)
    return run(task)


def _ray_runs(
    run: Callable[[T], R],
    tasks: Sequence[T],
    address: str,
    workers: int,
    initializer: Callable[[], None] | None,
    lost: Callable[[T, str], R],
    attempts: int,
) -> Generator[R, None, None]:
    ray, connected_here = connect(address, num_cpus=workers)
    # Ray's own retry is off: one rule for both backends (a dead worker and a raising run are retried
    # once here, then recorded), and the task count is exact.
    remote = ray.remote(num_cpus=1, max_retries=0, retry_exceptions=False)(_call_in_worker)
    tries = [0] * len(tasks)
    pending: dict[Any, int] = {}
    try:
        for i, task in enumerate(tasks):
            pending[remote.remote(run, initializer, task)] = i
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    rec = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    tries[i] += 1
                    if tries[i] < attempts:
                        pending[remote.remote(run, initializer, tasks[i])] = i
                    else:
                        yield lost(tasks[i], _reason(exc, tries[i]))
                    continue
                yield rec
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):  # already finished, or its node is gone
                ray.cancel(ref, force=True)
        if connected_here:
            disconnect()

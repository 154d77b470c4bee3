"""Rollout collection in Ray actors: ``RayCollectorPool``, the Ray twin of the trainer's local pool.

Each of the ``n`` collectors is a Ray actor on one CPU and one thread, holding one
``RolloutCollector(config, seed, index)`` (``vlinbt.policy.collect``) for index 0..n-1, so the same
config and seed collect the same rollouts here as in local collector processes. The learner stays in the
calling process (a laptop, or a GPU node joined to the cluster); only actor weights go out and rollouts
come back.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

import numpy as np

from vlinbt.cluster.session import LOCAL, connect, disconnect

__all__ = ["RayCollectorPool"]

CollectorFactory = Callable[[dict, int, int], Any]


def _rollout_collector(config: dict, seed: int, index: int) -> Any:
    from vlinbt.policy.collect import RolloutCollector

    return RolloutCollector(config, seed, index)


class _CollectorHost:
    """The body of one collector actor: a single-threaded process holding one collector."""

    def __init__(self, factory: CollectorFactory, config: dict, seed: int, index: int) -> None:
        import torch
        from threadpoolctl import threadpool_limits

        torch.set_num_threads(1)
        self._limits = threadpool_limits(1)  # kept: the BLAS pool stays at one thread for the actor's life
        self.collector = factory(config, seed, index)

    def ready(self) -> bool:
        return True

    def set_actor(self, state: dict[str, np.ndarray] | None) -> None:
        self.collector.set_actor(state)

    def collect(self, n_steps: int) -> dict[str, np.ndarray]:
        return self.collector.collect(n_steps)

    def close(self) -> None:
        close = getattr(self.collector, "close", None)
        if close is not None:
            close()


class RayCollectorPool:
    """``n`` rollout collectors as Ray actors: ``set_actor(state)`` sends the learner's actor weights to
    all of them, ``collect(n_steps)`` returns each collector's batch, in index order; ``submit`` and
    ``gather`` split ``collect`` so the learner can update while the collectors step (the methods of the
    trainer's ``LocalCollectorPool``).

    ``address``: ``"local"`` starts Ray on this machine with ``n`` CPUs, ``"auto"`` or ``ray://HOST:PORT``
    joins a cluster. ``factory(config, seed, index)`` builds a collector (default: the trainer's
    ``RolloutCollector``); it must be importable on every node."""

    def __init__(
        self,
        config: dict,
        seed: int,
        n: int,
        address: str = LOCAL,
        factory: CollectorFactory | None = None,
    ) -> None:
        if n < 1:
            raise ValueError(f"RayCollectorPool: n={n}; give at least one collector")
        self._ray, self._connected_here = connect(address, num_cpus=n)
        host = self._ray.remote(num_cpus=1, max_concurrency=1)(_CollectorHost)
        make = factory or _rollout_collector
        self.actors = [host.remote(make, config, seed, i) for i in range(n)]
        self._pending: list[Any] = []
        self._ray.get([a.ready.remote() for a in self.actors])  # a constructor's error surfaces here

    def __len__(self) -> int:
        return len(self.actors)

    def set_actor(self, state: dict[str, np.ndarray] | None) -> None:
        """The same weights to every collector (put in Ray's object store once, not once per actor)."""
        ref = self._ray.put(state)
        self._ray.get([a.set_actor.remote(ref) for a in self.actors])

    def submit(self, n_steps: int) -> None:
        """Start ``n_steps`` steps on every collector; ``gather`` waits for them."""
        self._pending = [a.collect.remote(int(n_steps)) for a in self.actors]

    def gather(self) -> list[dict[str, np.ndarray]]:
        """The batches of the last ``submit``, in index order."""
        refs, self._pending = self._pending, []
        return self._ray.get(refs)

    def collect(self, n_steps: int) -> list[dict[str, np.ndarray]]:
        """``n_steps`` steps from every collector at once; their batches in index order."""
        self.submit(n_steps)
        return self.gather()

    def close(self) -> None:
        """End the actors (and a Ray this pool started)."""
        if self.actors:
            with contextlib.suppress(Exception):  # a collector that fails to close still ends below
                self._ray.get([a.close.remote() for a in self.actors], timeout=60)
        for a in self.actors:
            self._ray.kill(a)
        self.actors = []
        if self._connected_here:
            disconnect()

    def __enter__(self) -> RayCollectorPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

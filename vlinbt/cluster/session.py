"""Joining Ray: ``--ray`` alone starts a private one-machine Ray; ``--ray auto`` or ``--ray ray://HOST:PORT``
joins a running cluster. Ray is imported here and only here, when a run asks for it."""

from __future__ import annotations

import argparse
import logging
import os
from types import ModuleType

from vlinbt.errors import VlinbtError

__all__ = ["INSTALL_LINE", "LOCAL", "RayMissing", "add_ray_argument", "import_ray", "connect", "disconnect"]

INSTALL_LINE = 'pip install "vlinbt[cluster]"'
LOCAL = "local"  # the value of a bare --ray: start Ray on this machine


class RayMissing(VlinbtError):
    """``--ray`` was asked for, but Ray (the ``cluster`` extra) is not installed."""


def add_ray_argument(parser: argparse.ArgumentParser) -> None:
    """``--ray [ADDRESS]`` on a CLI: bare starts a local Ray, ``auto`` or ``ray://HOST:PORT`` joins one."""
    parser.add_argument(
        "--ray",
        nargs="?",
        const=LOCAL,
        default=None,
        metavar="ADDRESS",
        help="run on Ray: bare starts Ray on this machine; 'auto' or ray://HOST:PORT joins a cluster "
        f"(needs {INSTALL_LINE})",
    )


def import_ray() -> ModuleType:
    """The ``ray`` module, or RayMissing with the install line."""
    try:
        import ray
    except ImportError:
        raise RayMissing(
            f"--ray needs Ray, which is not installed; install it with: {INSTALL_LINE}"
        ) from None
    return ray


def connect(address: str, num_cpus: int | None = None) -> tuple[ModuleType, bool]:
    """Start (``address == LOCAL``, with ``num_cpus`` CPUs) or join Ray; returns ``ray`` and whether this
    call connected (False: the process was already on Ray, and whoever connected it disconnects it).

    A local Ray has no dashboard and keeps its logs to itself (a worker's output is not echoed here; a
    run's error travels in its record). Ray gives each worker one OpenMP thread per CPU it holds."""
    ray = import_ray()
    if address.startswith("ray://"):
        try:
            import grpc  # noqa: F401  (Ray Client's transport, not in plain ray)
        except ImportError:
            raise RayMissing(
                f'--ray {address}: Ray Client (ray://) needs grpcio: pip install "ray[client]==2.61.0"; '
                "or run the command on a node of the cluster with --ray auto"
            ) from None
    if ray.is_initialized():
        return ray, False
    common = dict(logging_level=logging.ERROR, log_to_driver=False, configure_logging=True)
    try:
        if address == LOCAL:
            # Ray starts its workers 15 nice levels below the driver; on a machine shared with other
            # work that starves the runs (measured here: 2.1x the local pool's wall time). A local Ray's
            # runs run at the driver's priority, as the local pool's do.
            os.environ.setdefault("RAY_worker_niceness", "0")
            # address="local": a Ray of this process's own, even where a `ray start` node runs or ran here
            # (a bare ray.init() joins the node /tmp/ray/ray_current_cluster names, and refuses num_cpus)
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **common)
        else:
            ray.init(address=address, **common)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise VlinbtError(f"--ray {address}: cannot reach a Ray cluster there ({exc})") from None
    return ray, True


def disconnect() -> None:
    """Leave Ray; a Ray this process started is stopped with it."""
    try:
        import ray
    except ImportError:
        return
    if ray.is_initialized():
        ray.shutdown()

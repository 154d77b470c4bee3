"""Runs and rollout collection on Ray (the optional extra ``vlinbt[cluster]``).

``runs.map_runs`` maps runs to records with either a local process pool or Ray tasks (one code path for
``bench tables``, ``bench faults`` and ``policy.evaluate``); ``collectors.RayCollectorPool`` steps
training rollouts in Ray actors. Nothing here imports Ray until a ``--ray`` run asks for it, so the base
install works without it.
"""

__all__ = ["INSTALL_LINE", "RayMissing", "add_ray_argument", "import_ray", "connect", "disconnect"]

from vlinbt.cluster.session import INSTALL_LINE, RayMissing, add_ray_argument, connect, disconnect, import_ray

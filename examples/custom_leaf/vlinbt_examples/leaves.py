"""``Settle``: wait until perception sees an item lie still. A custom leaf in 30 lines.

Register it with ``@register("Settle")``; a scenario's bindings then use it like any built-in leaf::

    - Settle: {item: $item, still_s: 0.5}
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from vlinbt.behaviours import VlinbtBehaviour, register


@register("Settle")
class Settle(VlinbtBehaviour):
    """SUCCESS once ``item`` has stayed within ``tolerance_m`` for ``still_s`` of sim time; FAILURE after
    ``timeout_s`` (it keeps rolling, or perception lost it)."""

    def __init__(
        self, name: str, item: str, still_s: float = 0.5, tolerance_m: float = 0.003, timeout_s: float = 4.0
    ):
        super().__init__(name)  # configure only: no world access before setup()
        self.item, self.still_s, self.tolerance_m, self.timeout_s = item, still_s, tolerance_m, timeout_s

    def initialise(self) -> None:
        self.t0 = self.since = self.now()
        self.anchor = None
        self.feedback_message = f"waiting for {self.item} to settle"

    def update(self) -> Status:  # one non-blocking step
        est = self.ctx.perception.estimate(self.item)
        if est is not None and est.visible:
            if self.anchor is None or np.linalg.norm(est.position - self.anchor) > self.tolerance_m:
                self.anchor, self.since = np.asarray(est.position).copy(), self.now()
            elif self.now() - self.since >= self.still_s:
                self.feedback_message = f"{self.item} is still"
                return Status.SUCCESS
        if self.now() - self.t0 > self.timeout_s:
            return self.failed(
                "not-settled", f"{self.item} did not come to rest in {self.timeout_s:.0f} s", item=self.item
            )
        return Status.RUNNING

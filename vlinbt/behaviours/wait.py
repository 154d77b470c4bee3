"""``Wait``: a pause of sim time in a subtree."""

from __future__ import annotations

from py_trees.common import Status

from vlinbt.behaviours.base import VlinbtBehaviour
from vlinbt.behaviours.registry import register

__all__ = ["Wait"]


@register("Wait")
class Wait(VlinbtBehaviour):
    """Succeed after ``duration_s`` of sim time."""

    def __init__(self, name: str, duration_s: float):
        super().__init__(name)
        self.duration_s = duration_s

    def initialise(self) -> None:
        self.t0 = self.now()

    def update(self) -> Status:
        return Status.SUCCESS if self.now() - self.t0 >= self.duration_s else Status.RUNNING

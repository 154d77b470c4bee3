"""The default escalation policy: only a failed subtask escalates to VLIN (``vlinbt.ports.Escalation``)."""

from __future__ import annotations

from vlinbt.behaviours.context import RunContext
from vlinbt.ports import Failure

__all__ = ["EscalateOnFailure"]


class EscalateOnFailure:
    """Never asks for a replan while the tree runs: guards re-target the running leaves when perception
    sees a target move, and the tree's own FAILURE is what escalates."""

    def watch(self, ctx: RunContext) -> Failure | None:
        return None

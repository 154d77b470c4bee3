"""vlinbt: behaviour trees joining VLIN task planning (PDDL + Fast Downward) with RL motion leaves.

The parts meet at the typed ports of ``vlinbt.ports``; ``docs/architecture.md`` draws them: sim,
perception, vlin, motion, policy, behaviours, tree_builder, executor, telemetry, bench. The command line is
``python -m vlinbt.run``.
"""

from vlinbt.errors import VlinbtError

__all__ = ["VlinbtError", "__version__"]
__version__ = "0.1.0"

"""The one exception type for errors a user can cause.

A ``VlinbtError`` carries a message that names the file, key or symbol at fault and what was expected.
The CLIs print it in one or two lines, without a traceback, and exit 2.
"""

from __future__ import annotations

__all__ = ["VlinbtError", "ConfigError", "CheckpointError", "PlanningError", "LLMError", "ResourceError"]


class VlinbtError(Exception):
    """An error a user can cause and fix: bad YAML, bad PDDL, unknown word, missing checkpoint, ..."""


class ConfigError(VlinbtError):
    """A scenario, tree or config file is malformed (the message names the file and the key path)."""


class CheckpointError(VlinbtError):
    """A policy checkpoint is missing, truncated or does not match the network it is loaded into."""


class PlanningError(VlinbtError):
    """The task planner could not produce a usable plan (bad problem, unsolvable, timeout)."""


class LLMError(VlinbtError):
    """The language-model endpoint is unreachable, slow, or answered something unusable."""


class ResourceError(VlinbtError):
    """The machine ran out of something the run needs (disk space, a file-size limit): not the user's
    input. The CLIs exit 1 for it, not 2."""

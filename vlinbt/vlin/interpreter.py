"""The one interpreter interface, the record of a feedback round, and the interpreter registry.

Each interpreter module registers its factory here when it is imported (``rule_based``: "rule",
``llm``: "openai"); importing ``vlinbt.vlin`` imports both, so the registry is full whenever this module
is in use.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from vlinbt.errors import ConfigError, VlinbtError
from vlinbt.vlin.scene import SceneDescription

__all__ = [
    "InstructionError",
    "Round",
    "Interpreter",
    "INTERPRETERS",
    "register_interpreter",
    "make_interpreter",
]


class InstructionError(VlinbtError):
    """The instruction cannot be grounded in the scene (unknown word, absent or ambiguous object)."""


@dataclass
class Round:
    """One interpret -> check -> plan attempt.

    problem:    the PDDL problem text the interpreter wrote.
    ok:         it passed every check and Fast Downward planned it (and the plan replayed).
    category:   None when ok, else one of ``vlinbt.vlin.checks.CATEGORIES``.
    message:    what was wrong, naming the symbol (sent back to the interpreter in the next round).
    latency_ms: wall time of the round: interpret + check + plan + replay.
    timings_ms: the parts: {"interpret", "check", "planner", "validate"}.
    """

    index: int
    problem: str
    ok: bool
    category: str | None
    message: str
    latency_ms: float
    timings_ms: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "index": self.index,
            "problem": self.problem,
            "ok": self.ok,
            "category": self.category,
            "message": self.message,
            "latency_ms": round(self.latency_ms, 3),
            "timings_ms": {k: round(v, 3) for k, v in self.timings_ms.items()},
        }


@runtime_checkable
class Interpreter(Protocol):
    """Writes a PDDL problem from an instruction and what is known of the scene.

    ``feedback`` holds the earlier, rejected rounds of this request (oldest first); an interpreter that
    can learn (the LLM) uses their messages, a deterministic one may ignore them. Raise a VlinbtError
    subclass for an instruction that cannot be grounded (unknown word, object not in the scene) and
    LLMError for an endpoint that fails.
    """

    name: str

    def interpret(
        self, instruction: str, scene: SceneDescription, domain_text: str, feedback: Sequence[Round] = ()
    ) -> str: ...


# name -> factory; keyword arguments go to the interpreter (e.g. base_url=, model= for "openai").
INTERPRETERS: dict[str, Callable[..., Interpreter]] = {}


def register_interpreter(name: str, factory: Callable[..., Interpreter]) -> None:
    """Make ``make_interpreter(name, **kwargs)`` call ``factory(**kwargs)``."""
    INTERPRETERS[name] = factory


def make_interpreter(name: str, **kwargs) -> Interpreter:
    """Build an interpreter by registry name ("rule", "openai" or one registered since)."""
    try:
        factory = INTERPRETERS[name]
    except KeyError:
        raise ConfigError(
            f"unknown interpreter '{name}' (known: {', '.join(sorted(INTERPRETERS))})"
        ) from None
    return factory(**kwargs)

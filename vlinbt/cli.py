"""What the command lines share: the interpreter flags, the bounded-number argument types and the JSON
result every benchmark and measuring CLI prints (and writes with ``--json PATH`` / ``--out PATH``)."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vlinbt.outputs import redact, write_text_atomic

__all__ = ["seconds", "bounded_int", "add_llm_arguments", "llm_options", "emit_json"]


def seconds(text: str) -> float:
    """argparse type: a finite number of seconds, > 0 and at most an hour."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not math.isfinite(v) or not 0 < v <= 3600:
        raise argparse.ArgumentTypeError(f"expected seconds > 0 and <= 3600, got {text!r}")
    return v


def bounded_int(lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer from ``lo`` to ``hi``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected {lo} to {hi}, got {v}")
        return v

    return parse


def add_llm_arguments(parser: argparse.ArgumentParser) -> None:
    """``--llm`` (which interpreter writes the PDDL problem) and the endpoint's flags."""
    # Imported here, not at the top: vlinbt.run imports this module before it installs its signal handlers,
    # so the top of this module stays as light as vlinbt.outputs.
    from vlinbt.vlin.interpreter import INTERPRETERS

    parser.add_argument(
        "--llm",
        choices=sorted(INTERPRETERS),
        default="rule",
        help="interpreter: rule (default, offline) or openai",
    )
    parser.add_argument("--llm-base-url", help="OpenAI-compatible endpoint (else $VLINBT_LLM_BASE_URL)")
    parser.add_argument(
        "--llm-model", help="model name (else $VLINBT_LLM_MODEL); the key is read from $VLINBT_LLM_API_KEY"
    )
    parser.add_argument(
        "--llm-timeout", type=seconds, default=60.0, help="seconds per LLM request attempt, in all"
    )
    parser.add_argument(
        "--llm-retries", type=bounded_int(0, 10), default=2, help="retries per LLM request (0-10)"
    )


def llm_options(args: argparse.Namespace) -> dict[str, str | float]:
    """The keyword arguments for ``make_interpreter(args.llm, ...)`` from the flags above: none for the
    offline interpreter; for ``openai`` the limits, and the endpoint and model where given (else the
    interpreter reads them from the environment)."""
    if args.llm != "openai":
        return {}
    given = {"base_url": args.llm_base_url, "model": args.llm_model}
    return {
        **{k: v for k, v in given.items() if v is not None},
        "timeout_s": args.llm_timeout,
        "max_retries": args.llm_retries,
    }


def emit_json(result: Any, path: Path | None) -> None:
    """Print ``result`` as indented, key-sorted JSON; with ``path``, also write it there (redacted, atomically)."""
    text = json.dumps(result, indent=2, sort_keys=True)
    print(text)
    if path is not None:
        write_text_atomic(path, redact(text) + "\n")

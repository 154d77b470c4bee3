"""Shared pieces for the reliability tests (imported as ``reliability_support``): the scripted chat-completions
server of ``tests/chat_server.py`` (it can also misbehave: HTTP errors, broken JSON, hanging), and a runner for
the project's CLIs as subprocesses."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from chat_server import ChatServer, closed_port_url, completion

ROOT = Path(__file__).resolve().parents[2]
SECRET = "sk-reliability-7op5ecret-never-log-me"

__all__ = ["ROOT", "SECRET", "ChatServer", "completion", "closed_port_url", "run_cli", "assert_clean_failure"]


def run_cli(
    module: str, *args: str, env: dict | None = None, timeout: float = 120
) -> subprocess.CompletedProcess:
    """``python -m MODULE ARGS`` from the project root with the key planted in the environment."""
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), "VLINBT_LLM_API_KEY": SECRET, "OMP_NUM_THREADS": "1"}
    full_env.pop("VLINBT_LLM_BASE_URL", None)
    full_env.pop("VLINBT_LLM_MODEL", None)
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=ROOT,
        env=full_env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def assert_clean_failure(p: subprocess.CompletedProcess, codes=(2,), *needles: str) -> str:
    """The run failed with one of ``codes``, without a traceback, and stderr names every needle."""
    assert p.returncode in codes, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    both = p.stdout + p.stderr
    assert "Traceback" not in both, both[-3000:]
    for n in needles:
        assert n in both, (n, both[-2000:])
    assert SECRET not in both
    return both

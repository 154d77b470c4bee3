"""The one choke point for what vlinbt writes that may carry outside text.

Text from a language model, a scenario file or an endpoint's error can hold an API key or terminal escape
sequences. Every channel passes through here:

- ``redact`` masks key-shaped substrings and the literal value of every secret environment variable
  (``VLINBT_LLM_API_KEY`` is read afresh on each call, others once per process), also inside longer strings.
- ``printable`` escapes control characters (ESC, OSC, C1, DEL ...) so nothing reaches the terminal as a
  command: a title change or an OSC 52 clipboard write is shown as ``\\x1b]52;...``, not executed.
- ``install_safe_streams`` wraps ``sys.stdout`` / ``sys.stderr`` (and so ``print``, ``logging`` and
  ``warnings``) with both; the CLIs call it first thing.
- ``write_text_atomic`` writes a report as a temporary file, fsyncs it and renames it over the target,
  so a full disk leaves the old file or none, never a truncated one.
- ``OutputLock`` takes an exclusive lock on an output path, so two runs given the same ``--rrd`` or
  ``--report`` refuse instead of corrupting each other.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import io
import os
import re
import secrets
import sys
import tempfile
from pathlib import Path
from typing import Any, TextIO

from vlinbt.errors import ConfigError

__all__ = [
    "MASK",
    "redact",
    "redact_data",
    "refresh_secrets",
    "printable",
    "SafeStream",
    "install_safe_streams",
    "write_text_atomic",
    "OutputLock",
    "unique_suffix",
]

MASK = "[redacted]"
API_KEY_ENV = "VLINBT_LLM_API_KEY"

_PATTERNS = (
    re.compile(r"sk-[A-Za-z0-9_\-]{12,}"),  # OpenAI-style keys, also glued into a longer word
    re.compile(r"(?i)(\bbearer\s+)[A-Za-z0-9._~+/\-]{8,}=*"),
    re.compile(
        r"(?i)(\b(?:api[_-]?key|access[_-]?token|auth[_-]?token|secret|password)\b\s*[=:]\s*)[^\s,;\"']+"
    ),
)
_SECRET_NAME = re.compile(r"(?i)(KEY|TOKEN|SECRET|PASSWORD|PASSWD|CREDENTIAL)")
# Short values (e.g. "1") would mask ordinary text; real secrets are long.
_MIN_SECRET_LEN = 8


@functools.lru_cache(maxsize=1)
def _secret_values() -> tuple[str, ...]:
    # Read once per process: scanning the environment on every log line would cost more than the log.
    return tuple(v for k, v in os.environ.items() if _SECRET_NAME.search(k) and len(v) >= _MIN_SECRET_LEN)


def redact(text: str) -> str:
    """``text`` with key-like substrings and secret environment values replaced by ``[redacted]``."""
    if not text:
        return text
    values = set(_secret_values())
    key = os.environ.get(API_KEY_ENV, "")
    if len(key) >= _MIN_SECRET_LEN:
        values.add(key)
    for value in sorted(values, key=len, reverse=True):
        if value in text:
            text = text.replace(value, MASK)
    for pattern in _PATTERNS:
        text = pattern.sub(lambda m: (m.group(1) if m.groups() else "") + MASK, text)
    return text


def redact_data(value: Any) -> Any:
    """``value`` (JSON-like: dicts, lists, strings) with every string redacted; keys too."""
    if isinstance(value, str):
        return redact(value)
    if isinstance(value, dict):
        return {redact_data(k): redact_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [redact_data(v) for v in value]
    return value


def refresh_secrets() -> None:
    """Forget the cached secret environment values (after the environment changed)."""
    _secret_values.cache_clear()


# C0 controls but tab and newline, DEL, and the C1 block (U+0080-U+009F: 8-bit CSI, OSC, ...).
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text: str) -> str:
    """``text`` with every control character but ``\\n`` and ``\\t`` shown as an escape (``\\x1b``)."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


class SafeStream(io.TextIOBase):
    """A text stream that redacts and escapes what is written, then passes it to ``raw``."""

    def __init__(self, raw: TextIO) -> None:
        self.raw = raw

    def write(self, s: str) -> int:
        self.raw.write(printable(redact(s)))
        return len(s)

    def flush(self) -> None:
        self.raw.flush()

    def isatty(self) -> bool:
        return self.raw.isatty()

    def fileno(self) -> int:
        return self.raw.fileno()

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return getattr(self.raw, "encoding", "utf-8")


def install_safe_streams() -> None:
    """Wrap ``sys.stdout`` and ``sys.stderr`` in ``SafeStream`` (idempotent)."""
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, SafeStream):
            setattr(sys, name, SafeStream(stream))


def unique_suffix() -> str:
    """A short suffix no other run on this machine picks: the process id and 24 random bits."""
    return f"{os.getpid()}-{secrets.token_hex(3)}"


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder, fsynced, then renamed.

    Raises OSError (e.g. ENOSPC) with nothing left behind: the target keeps its old content or stays absent.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o644)  # mkstemp's 0600 would make a shared report unreadable to others
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class OutputLock:
    """An exclusive, advisory lock on an output file (``.NAME.lock`` beside it), held for the run.

    ``acquire`` raises ConfigError naming the flag and the path when another process holds it. The lock
    dies with the process, so a crashed run never leaves a path taken. The empty lock file stays: removing
    it would let a run that opened it just before lock an orphaned inode beside a third run's new file.
    """

    def __init__(self, flag: str, path: Path) -> None:
        self.flag = flag
        self.path = Path(path)
        self.lock_path = self.path.parent / f".{self.path.name}.lock"
        self._fd: int | None = None

    def acquire(self) -> OutputLock:
        import fcntl

        try:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ConfigError(f"{self.flag}: cannot lock {self.path} ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise ConfigError(
                    f"{self.flag}: {self.path} is being written by another run; give another path"
                ) from None
            raise ConfigError(f"{self.flag}: cannot lock {self.path} ({exc.strerror or exc})") from None
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        os.close(self._fd)
        self._fd = None

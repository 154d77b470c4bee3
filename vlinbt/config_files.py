"""Reading the files a scenario names (domain, bindings, every ``extends:`` link, catalogues) by one rule.

A scenario is trusted like a Makefile only for the code it names under ``plugins:``; the files it points
at are read as data and confined:

- a path must resolve (symlinks followed) inside one of the allowed roots: the installed ``vlinbt``
  package (its shipped scenarios, bindings and domains) and the folder of the scenario file; a path
  written ``vlinbt:REST`` names ``REST`` inside the installed package (``vlinbt:domains/office.pddl``),
  so a scenario folder anywhere can use the shipped domain and bindings;
- it must be a regular file (no folder, FIFO, device such as ``/dev/zero``) of at most ``max_bytes``;
- its text must be UTF-8;
- YAML is read with the safe loader, and the document's expanded size is bounded (``MAX_YAML_NODES``
  nodes with aliases counted each time they are used, ``MAX_YAML_DEPTH`` levels), so an alias bomb or a
  deeply nested file is refused instead of hanging or overflowing the stack.

Error messages name the file, the key that named it and what was wrong; they never quote the file's
content beyond the offending token.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from vlinbt.errors import ConfigError

__all__ = [
    "PACKAGE_DIR",
    "PACKAGE_PREFIX",
    "MAX_TEXT_BYTES",
    "MAX_YAML_NODES",
    "MAX_YAML_DEPTH",
    "resolve_confined",
    "read_text_confined",
    "read_text_file",
    "parse_yaml",
    "read_yaml_file",
    "check_yaml_size",
]

PACKAGE_DIR = Path(__file__).resolve().parent  # the vlinbt package, wherever it is installed
PACKAGE_PREFIX = "vlinbt:"  # a path inside the package: "vlinbt:domains/office.pddl"
MAX_TEXT_BYTES = 1 << 20  # 1 MiB: the office domain is 3 kB, its bindings 6 kB
MAX_YAML_NODES = 100_000
MAX_YAML_DEPTH = 64


def resolve_confined(raw: str, base_dir: Path, roots: Sequence[Path], source: str, key: str) -> Path:
    """``raw`` resolved against ``base_dir``; ConfigError unless it lies inside one of ``roots``."""
    if not isinstance(raw, str) or not raw.strip():
        raise ConfigError(f"{source}: {key}: expected a file path, got {type(raw).__name__}")
    if "\x00" in raw:
        raise ConfigError(f"{source}: {key}: a path may not contain a NUL character")
    if raw.startswith(PACKAGE_PREFIX):
        base_dir, raw = PACKAGE_DIR, raw[len(PACKAGE_PREFIX) :]
    path = (base_dir / raw).resolve()
    if not any(path.is_relative_to(Path(r).resolve()) for r in roots):
        allowed = ", ".join(str(Path(r).resolve()) for r in roots)
        raise ConfigError(
            f"{source}: {key}: {raw!r} resolves outside the package and the scenario's folder "
            f"(to {path}; allowed: {allowed})"
        )
    return path


def read_text_file(path: Path, source: str, key: str, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; ConfigError naming ``source: key``."""
    where = f"{path} ({key})" if str(path) == source else f"{source}: {key}: {path}"
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"{where}: file not found") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{where}: is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{where}: not a regular file (a device, FIFO or socket)")
    if st.st_size > max_bytes:
        raise ConfigError(f"{where}: {st.st_size:,} bytes, more than the {max_bytes:,} allowed")
    try:
        # O_NONBLOCK: if the path was swapped for a FIFO since the stat, open() must not wait for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise ConfigError(f"{where}: not a regular file")
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise ConfigError(f"{where}: more than the {max_bytes:,} bytes allowed")
    if b"\x00" in data:
        raise ConfigError(f"{where}: a binary file, not text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{where}: not UTF-8 text (byte {exc.start})") from None


def read_text_confined(
    raw: str,
    base_dir: Path,
    roots: Sequence[Path],
    source: str,
    key: str,
    max_bytes: int = MAX_TEXT_BYTES,
) -> tuple[Path, str]:
    """Resolve ``raw`` by the confinement rule and read it: ``(resolved path, text)``."""
    path = resolve_confined(raw, base_dir, roots, source, key)
    return path, read_text_file(path, source, key, max_bytes)


def check_yaml_size(
    value: Any, source: str, max_nodes: int = MAX_YAML_NODES, max_depth: int = MAX_YAML_DEPTH
) -> None:
    """ConfigError when ``value`` expands (aliases counted at every use) past the node or depth bound."""
    count = 0
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        count += 1
        if count > max_nodes:
            raise ConfigError(
                f"{source}: the document expands to more than {max_nodes:,} values (YAML aliases?); refused"
            )
        if depth > max_depth:
            raise ConfigError(f"{source}: nested more than {max_depth} levels deep; refused")
        if isinstance(v, dict):
            stack.extend((x, depth + 1) for x in v.values())
            stack.extend((k, depth + 1) for k in v if isinstance(k, (tuple, list, dict)))
        elif isinstance(v, (list, tuple)):
            stack.extend((x, depth + 1) for x in v)


def parse_yaml(text: str, source: str) -> Any:
    """Safe-load ``text`` and bound its expanded size; errors name ``source`` and the line, not the content."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1} column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ConfigError(f"{source}:{where}: not valid YAML ({problem})") from None
    except RecursionError:
        raise ConfigError(
            f"{source}: nested too deeply to read (more than {MAX_YAML_DEPTH} levels)"
        ) from None
    check_yaml_size(value, source)
    return value


def read_yaml_file(path: str | Path, source: str | None = None, key: str = "file") -> Any:
    """The YAML document of a file the program ships or is pointed at (a catalogue, a lexicon), read by
    ``read_text_file``'s rule and ``parse_yaml``'s bounds. ``source`` names it in errors (default: the
    path), ``key`` says what it is."""
    path = Path(path)
    source = str(path) if source is None else source
    return parse_yaml(read_text_file(path, source, key), source)

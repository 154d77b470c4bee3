"""A small strict validator for YAML-loaded config: unknown keys, wrong types and missing fields are
errors that name the file, the key path and what was expected."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from vlinbt.errors import ConfigError

__all__ = ["Field", "validate"]


@dataclass
class Field:
    """Expected shape of one value.

    kind: "float", "int", "str", "bool", "vec" (``n`` numbers), "list" (of ``item``), "dict" (fixed
    ``schema``), "map" (free names to ``item``), "any".
    Numbers ("float", "int" and each of a "vec") are always finite; ``lo`` / ``hi`` bound them (inclusive,
    or exclusive at ``lo`` with ``lo_open``; for a "vec" they bound every component).
    """

    kind: str
    required: bool = False
    default: Any = None
    schema: dict[str, Field] = field(default_factory=dict)
    item: Field | None = None
    n: int | None = None
    choices: tuple | None = None
    help: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False

    def range_text(self) -> str:
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        return " and ".join(parts)

    def in_range(self, v: float) -> bool:
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        return self.hi is None or v <= self.hi


def _fail(source: str, path: str, expected: str, got: Any) -> ConfigError:
    if not path:  # the whole document: say what it is, never quote a file that is not a config
        return ConfigError(f"{source}: <top>: expected {expected}, got {type(got).__name__}")
    shown = repr(got)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return ConfigError(f"{source}: {path or '<top>'}: expected {expected}, got {shown}")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(value: Any, spec: Field, source: str, path: str, expected: str) -> None:
    """Raise unless ``value`` is finite and inside ``spec``'s range."""
    if not math.isfinite(value):
        raise _fail(source, path, f"a finite number{_range_suffix(spec)}", value)
    if not spec.in_range(value):
        raise _fail(source, path, f"{expected} {spec.range_text()}", value)


def _range_suffix(spec: Field) -> str:
    text = spec.range_text()
    return f" {text}" if text else ""


def validate(value: Any, spec: Field, source: str, path: str = "") -> Any:
    """Check ``value`` against ``spec``; returns it with defaults filled in, or raises ConfigError."""
    k = spec.kind
    if k == "any":
        return value
    if k == "float":
        if not _is_number(value):
            raise _fail(source, path, f"a number{_range_suffix(spec)}", value)
        _number(float(value), spec, source, path, "a number")
        return float(value)
    if k == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            raise _fail(source, path, f"an integer{_range_suffix(spec)}", value)
        _number(value, spec, source, path, "an integer")
        return value
    if k == "bool":
        if not isinstance(value, bool):
            raise _fail(source, path, "true or false", value)
        return value
    if k == "str":
        if not isinstance(value, str) or not value.strip():
            raise _fail(source, path, "a non-empty string", value)
        if spec.choices and value not in spec.choices:
            raise _fail(source, path, "one of " + ", ".join(map(str, spec.choices)), value)
        return value
    if k == "vec":
        if not isinstance(value, (list, tuple)) or len(value) != spec.n or not all(map(_is_number, value)):
            raise _fail(source, path, f"a list of {spec.n} numbers", value)
        for i, v in enumerate(value):
            _number(float(v), spec, source, f"{path}[{i}]", "a number")
        return [float(v) for v in value]
    if k == "list":
        if not isinstance(value, list):
            raise _fail(source, path, "a list", value)
        return [validate(v, spec.item, source, f"{path}[{i}]") for i, v in enumerate(value)]
    if k == "map":
        if not isinstance(value, dict) or not value:
            raise _fail(source, path, "a non-empty mapping of names", value)
        out = {}
        for name, v in value.items():
            if not isinstance(name, str):
                raise _fail(source, path, "string keys", name)
            out[name] = validate(v, spec.item, source, f"{path}.{name}" if path else name)
        return out
    if k == "dict":
        if not isinstance(value, dict):
            raise _fail(source, path, "a mapping with keys " + ", ".join(spec.schema), value)
        unknown = [key for key in value if key not in spec.schema]
        if unknown:
            where = f"{path}.{unknown[0]}" if path else str(unknown[0])
            raise ConfigError(f"{source}: {where}: unknown key (expected one of: {', '.join(spec.schema)})")
        out = {}
        for key, sub in spec.schema.items():
            sub_path = f"{path}.{key}" if path else key
            if key in value:
                out[key] = validate(value[key], sub, source, sub_path)
            elif sub.required:
                raise ConfigError(f"{source}: {sub_path}: missing required key ({sub.help or sub.kind})")
            elif sub.kind == "dict":
                out[key] = validate({}, sub, source, sub_path)  # fill the nested defaults
            else:
                out[key] = sub.default
        return out
    raise ValueError(f"unknown schema kind {k}")

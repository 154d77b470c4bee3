"""A shipped scenario copied to a folder of the test's own, changed, with its domain and bindings pointing
back at the project's files (importable as ``scenario_copies``: pytest puts ``tests/`` on the path)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import yaml

from vlinbt.scenario import SCENARIOS_DIR

__all__ = ["copy_scenario"]


def copy_scenario(
    folder: Path,
    mutate: Callable[[dict], None] | None = None,
    name: str = "find_mouse",
    filename: str = "s.yaml",
) -> Path:
    """``vlinbt/scenarios/NAME.yaml`` written to ``folder/filename`` after ``mutate(raw)`` changed it; returns the path."""
    raw = yaml.safe_load((SCENARIOS_DIR / f"{name}.yaml").read_text())
    raw["domain"] = str((SCENARIOS_DIR / raw["domain"]).resolve())
    raw["bindings"] = str((SCENARIOS_DIR / raw["bindings"]).resolve())
    if mutate is not None:
        mutate(raw)
    path = Path(folder) / filename
    path.write_text(yaml.safe_dump(raw))
    return path

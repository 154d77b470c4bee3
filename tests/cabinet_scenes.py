"""A scene with two cabinets of two drawers each and a named desk region, written to a test's folder
(importable as ``cabinet_scenes``: pytest puts ``tests/`` on the path)."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path

import yaml

from vlinbt.scenario import SCENARIOS_DIR

__all__ = ["TWO_CABINETS", "write_two_cabinets"]

TWO_CABINETS = {
    "name": "two_cabinets",
    "description": "Two cabinets of two drawers each; the remote lies on the desk.",
    "instruction": "Put the remote in supply_1.",
    "domain": str((SCENARIOS_DIR / "../domains/office.pddl").resolve()),
    "rates": {"physics_hz": 240, "control_hz": 30, "camera_hz": 10},
    "limits": {"max_sim_time_s": 90, "max_replans": 3, "max_rounds": 3, "reach_timeout_s": 8.0},
    "scene": {
        "arms": {
            # the left arm serves the filing cabinet, the right one the supply cabinet
            "left": {"base": [0.0, 0.35, 0.0], "reach": ["filing", "desk", "left_side"]},
            "right": {"base": [0.0, -0.35, 0.0], "reach": ["supply", "desk"]},
        },
        "cabinets": {
            "filing": {"xy": [0.62, 0.22], "drawers": 2},  # filing_1 (left), filing_2
            "supply": {"xy": [0.62, -0.22], "drawers": 2},  # supply_1, supply_2 (right)
        },
        "surfaces": {"left_side": {"xy": [0.30, 0.25], "size": [0.20, 0.16]}},
        "objects": {
            "remote": {"class": "remote", "xy": [0.25, -0.32], "yaw": 0.0}
        },  # clear of the open drawers
        "cameras": {
            "overhead": {"eye": [0.42, 0.0, 1.25], "target": [0.42, 0.0, 0.0], "width": 320, "height": 240},
            "wrist_left": {"mount": "left", "rate_hz": 5.0},
            "wrist_right": {"mount": "right", "rate_hz": 5.0},
        },
    },
    "bindings": str((SCENARIOS_DIR / "bindings/office.yaml").resolve()),
}


def write_two_cabinets(folder: Path, mutate: Callable[[dict], None] | None = None) -> Path:
    """TWO_CABINETS written to ``folder/two_cabinets.yaml`` after ``mutate(raw)`` changed it."""
    raw = copy.deepcopy(TWO_CABINETS)
    if mutate is not None:
        mutate(raw)
    path = Path(folder) / "two_cabinets.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path

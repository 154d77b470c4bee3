"""Hand-built office scenes, as perception would describe them at the start of each scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlinbt.vlin.scene import SceneDescription, SceneObject

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "vlinbt" / "domains" / "office.pddl"
BAD_PROBLEMS = ROOT / "tests" / "data" / "bad_problems"

DRAWERS = ("drawer_left", "drawer_middle", "drawer_right")
LEFT_REACH = ["drawer_left", "drawer_middle", "desk", "mouse_pad", "box"]
RIGHT_REACH = ["drawer_middle", "drawer_right", "desk", "mouse_pad", "box"]


def office_scene(*items: SceneObject, box: bool = True, pad: bool = True) -> SceneDescription:
    """Desk, three closed drawers, optional mouse pad and box, and the given items."""
    objects = [SceneObject("desk", "desk", "surface")]
    objects += [SceneObject(d, "drawer", "drawer", is_open=False) for d in DRAWERS]
    if pad:
        objects.append(SceneObject("mouse_pad", "mouse_pad", "surface", position=(0.26, 0.0, 0.002)))
    if box:
        objects.append(SceneObject("box", "box", "box", position=(0.34, 0.18, 0.05)))
    objects += list(items)
    names = {o.name for o in objects}
    return SceneDescription(
        arms=["left", "right"],
        objects=objects,
        reach={
            "left": [p for p in LEFT_REACH if p in names],
            "right": [p for p in RIGHT_REACH if p in names],
        },
        holding={"left": None, "right": None},
    )


@pytest.fixture
def find_mouse_scene() -> SceneDescription:
    """The mouse is in some closed drawer; no camera sees it."""
    return office_scene(SceneObject("mouse", "mouse", "item", visible=False), box=False)


@pytest.fixture
def pick_place_scene() -> SceneDescription:
    """The remote and the box on the desk."""
    return office_scene(
        SceneObject("remote", "remote", "item", position=(0.4, -0.15, 0.01), on="desk"), pad=False
    )


@pytest.fixture
def mouse_and_box_scene() -> SceneDescription:
    """The mouse and the remote on the desk; the pad, the box and three closed drawers."""
    return office_scene(
        SceneObject("mouse", "mouse", "item", position=(0.3, 0.1, 0.01), on="desk"),
        SceneObject("remote", "remote", "item", position=(0.4, -0.15, 0.01), on="desk"),
    )


@pytest.fixture
def two_mice_scene() -> SceneDescription:
    """Two mice on the desk, mouse_a towards the left arm (+y), mouse_b towards the right."""
    return office_scene(
        SceneObject("mouse_a", "mouse", "item", position=(0.30, 0.12, 0.01), on="desk"),
        SceneObject("mouse_b", "mouse", "item", position=(0.32, -0.10, 0.01), on="desk"),
    )


@pytest.fixture
def domain_text() -> str:
    return DOMAIN.read_text()

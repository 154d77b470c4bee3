"""The one object catalogue: the built-in office classes, a scenario's own merged over them, the errors a bad
entry gives (file and key path), and the simulator building each shape to its entry."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import yaml
from scenario_copies import copy_scenario

from vlinbt.catalogue import (
    GRIPPER_OPENING_M,
    ColourModel,
    builtin_catalogue,
    load_catalogue,
)
from vlinbt.errors import ConfigError
from vlinbt.scenario import load_scenario
from vlinbt.sim import panda
from vlinbt.sim.objects import create_object

CHECKOUT = Path(__file__).resolve().parents[2]
EXAMPLE = CHECKOUT / "examples" / "own_object"
MUG = {
    "kind": "item",
    "shape": "cylinder",
    "size": [0.065, 0.065, 0.09],
    "mass": 0.3,
    "rgb": [0.9, 0.8, 0.1],
    "words": ["mug", "cup", "coffee mug"],
    "home": None,
}


def with_catalogue(
    tmp_path: Path, catalogue, objects: dict | None = None, name: str = "dynamic_pick_place"
) -> Path:
    """dynamic_pick_place with ``catalogue:`` set and ``objects`` added to its scene."""

    def mutate(raw):
        raw["catalogue"] = catalogue
        raw["disturbances"] = []
        raw["scene"]["objects"].update(objects or {})

    return copy_scenario(tmp_path, mutate, name=name)


def test_the_built_in_classes_keep_their_physics_and_kinds():
    cat = builtin_catalogue()
    assert list(cat) == ["mouse", "remote", "mouse_pad", "box"]
    phys = {n: (c.mass, c.friction) for n, c in cat.classes.items()}
    assert phys == {"mouse": (0.09, 1.2), "remote": (0.12, 1.2), "mouse_pad": (0.05, 1.3), "box": (0.25, 0.9)}
    assert [cat.kind(n) for n in cat] == ["item", "item", "surface", "box"]
    assert cat["box"].kind == "container" and cat["box"].open_top
    assert cat["mouse"].home == "mouse_pad" and "computer mouse" in cat["mouse"].words


def test_the_gripper_opening_is_the_pandas():
    assert pytest.approx(2 * panda.FINGER_OPEN) == GRIPPER_OPENING_M


def test_a_scenario_catalogue_is_merged_over_the_built_in_classes_and_travels_with_it(tmp_path):
    path = with_catalogue(tmp_path, {"mug": MUG}, {"mug": {"class": "mug", "xy": [0.2, -0.3]}})
    sc = load_scenario(path)
    assert list(sc.catalogue) == ["mouse", "remote", "mouse_pad", "box", "mug"]
    mug = sc.catalogue["mug"]
    assert (mug.shape, mug.size, mug.mass, mug.kind) == ("cylinder", (0.065, 0.065, 0.09), 0.3, "item")
    assert mug.colour == ColourModel.derived(MUG["rgb"])  # no colour: given, so derived from the albedo
    assert next(o for o in sc.world.objects if o.name == "mug").model is mug
    assert sc.initial_scene().get("mug").kind == "item"
    # the built-in catalogue is not changed by loading a scenario that extends it
    assert "mug" not in builtin_catalogue() and "mug" not in load_scenario("dynamic_pick_place").catalogue


def test_a_catalogue_file_is_read_relative_to_the_scenario():
    sc = load_scenario(EXAMPLE / "scenario.yaml")
    assert sc.catalogue["mug"].source == str((EXAMPLE / "catalogue.yaml").resolve())
    assert sc.catalogue["tray"].kind == "surface"
    # "tray" named the built-in box; the example's tray class takes the word
    assert "tray" in sc.catalogue["tray"].words and "tray" not in sc.catalogue["box"].words


@pytest.mark.parametrize(
    "change, needle",
    [
        ({"colr": [1, 0, 0]}, r"catalogue\.mug\.colr: unknown key"),
        ({"size": [0.06, 0.06]}, r"catalogue\.mug\.size: expected a list of 3 numbers"),
        ({"mass": "heavy"}, r"catalogue\.mug\.mass: expected a number"),
        ({"kind": "thing"}, r"catalogue\.mug\.kind: expected one of item, surface, container"),
        ({"shape": "sphere"}, r"catalogue\.mug\.shape: expected one of box, cylinder, open_box"),
        ({"size": [0.065, 0.05, 0.09]}, r"catalogue\.mug\.size: a cylinder's x and y are both its diameter"),
        ({"shape": "open_box"}, r"catalogue\.mug\.shape: a container is an open_box"),
        ({"rgb": [1.2, 0.8, 0.1]}, r"catalogue\.mug\.rgb\[0\]: expected a number >= 0 and <= 1"),
        ({"words": ["mug", "left"]}, r"catalogue\.mug\.words: 'left' is a word of the lexicon's qualifiers"),
        ({"words": ["desk"]}, r"catalogue\.mug\.words: 'desk' names the desk"),
    ],
)
def test_a_bad_entry_names_the_file_and_key_path(tmp_path, change, needle):
    path = with_catalogue(tmp_path, {"mug": {**MUG, **change}})
    with pytest.raises(ConfigError, match=needle) as err:
        load_scenario(path)
    assert str(err.value).startswith(str(path))


def test_a_colour_the_detector_could_not_tell_from_a_class_is_refused(tmp_path):
    # nearly the remote's red: the remote's window takes its pixels
    path = with_catalogue(
        tmp_path, {"stapler": {**MUG, "shape": "box", "size": [0.15, 0.04, 0.05], "rgb": [0.6, 0.1, 0.12]}}
    )
    with pytest.raises(ConfigError, match=r"catalogue\.stapler\.rgb: .* too close to class remote") as err:
        load_scenario(path)
    assert "could not tell them apart" in str(err.value)
    white = with_catalogue(tmp_path, {"mug": {**MUG, "rgb": [0.9, 0.9, 0.9]}})
    with pytest.raises(ConfigError, match=r"catalogue\.mug\.rgb: .* too close to the (cabinet|drawer|desk)"):
        load_scenario(white)


def test_the_same_window_test_as_the_detector():
    """confused_with is what mask() does to each pixel: a pixel of one albedo that one window takes."""
    remote = builtin_catalogue()["remote"].colour
    near = ColourModel.derived([0.6, 0.1, 0.12])
    far = ColourModel.derived([0.1, 0.5, 0.5])
    import cv2

    def pixel_hsv(rgb, shade):
        px = np.clip(np.round(np.asarray(rgb) * shade * 255), 0, 255).astype(np.uint8).reshape(1, 1, 3)
        return cv2.cvtColor(px, cv2.COLOR_RGB2HSV)

    assert remote.confused_with(near) and remote.mask(pixel_hsv([0.6, 0.1, 0.12], 0.9))[0, 0]
    assert not remote.confused_with(far) and not remote.mask(pixel_hsv([0.1, 0.5, 0.5], 0.9))[0, 0]


@pytest.mark.parametrize(
    "change, needle",
    [
        ({"size": [0.08, 0.08, 0.10]}, r"catalogue\.mug\.size: an item 0\.08 m across cannot be held"),
        (
            {"size": [0.1, 0.05, 0.01], "shape": "box"},
            r"catalogue\.mug\.size: an item 0\.01 m tall cannot be held",
        ),
        ({"mass": 4.0}, r"catalogue\.mug\.mass: 4 kg is over the Panda's 3 kg payload"),
    ],
)
def test_an_item_the_gripper_cannot_hold_is_refused(tmp_path, change, needle):
    # the issue's own example mug is 8 cm across: wider than the fingers open with the grasp's clearance
    with pytest.raises(ConfigError, match=needle):
        load_scenario(with_catalogue(tmp_path, {"mug": {**MUG, **change}}))


def test_a_surface_may_be_wider_than_the_gripper(tmp_path):
    tray = {"kind": "surface", "shape": "box", "size": [0.3, 0.2, 0.01], "mass": 0.4, "rgb": [0.5, 0.2, 0.6]}
    assert load_scenario(with_catalogue(tmp_path, {"tray": tray})).catalogue["tray"].kind == "surface"


def test_a_phrase_two_new_classes_claim_is_refused(tmp_path):
    tumbler = {**MUG, "words": ["cup"]}
    with pytest.raises(ConfigError, match=r"catalogue\.tumbler\.words\[0\]: 'cup' already names mug"):
        load_scenario(with_catalogue(tmp_path, {"mug": MUG, "tumbler": tumbler}))


def test_a_catalogue_path_outside_the_scenario_folder_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"catalogue: '\.\./x\.yaml' resolves outside"):
        load_scenario(with_catalogue(tmp_path, "../x.yaml"))
    with pytest.raises(ConfigError, match="catalogue.*file not found"):
        load_scenario(with_catalogue(tmp_path, "missing.yaml"))


def test_a_catalogue_file_with_an_unknown_top_key_is_refused(tmp_path):
    (tmp_path / "cat.yaml").write_text(yaml.safe_dump({"classes": {"mug": MUG}, "colours": {}}))
    with pytest.raises(ConfigError, match=r"cat\.yaml: colours: unknown key"):
        load_scenario(with_catalogue(tmp_path, "cat.yaml"))


def test_a_whole_catalogue_file_errors_name_the_file_and_key(tmp_path):
    bad = tmp_path / "cat.yaml"
    bad.write_text(
        "classes:\n  mouse: {kind: item, size: [0.1, 0.05], mass: 1, rgb: [0, 0, 0]}\nhandle: {rgb: [0, 1, 0]}\n"
    )
    with pytest.raises(ConfigError, match=r"cat\.yaml: classes\.mouse\.size"):
        load_catalogue(bad)


def test_a_bad_catalogue_exits_2_in_one_line_from_the_command_line(tmp_path):
    path = with_catalogue(tmp_path, {"mug": {**MUG, "shape": "sphere"}})
    done = subprocess.run(
        [sys.executable, "-m", "vlinbt.plan", "--scenario", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(CHECKOUT)},
    )
    assert done.returncode == 2
    lines = [ln for ln in done.stderr.splitlines() if not ln.startswith("pybullet build")]
    assert len(lines) == 1 and "catalogue.mug.shape" in lines[0] and "Traceback" not in done.stderr


def test_two_objects_of_one_class_that_look_alike_are_refused(tmp_path):
    two = {"mouse_a": {"class": "mouse", "xy": [0.3, -0.3]}, "mouse_b": {"class": "mouse", "xy": [0.2, -0.1]}}
    with pytest.raises(
        ConfigError, match=r"scene\.objects\.mouse_b: looks like mouse_a .*give one of them its own rgb"
    ):
        load_scenario(with_catalogue(tmp_path, None, two))


def test_an_objects_own_colour_too_close_to_another_objects_is_refused(tmp_path):
    two = {
        "mouse_a": {"class": "mouse", "xy": [0.3, -0.3], "rgb": [0.6, 0.1, 0.12]},  # the remote's red
        "mouse_b": {"class": "mouse", "xy": [0.2, -0.1]},
    }
    with pytest.raises(ConfigError, match=r"scene\.objects\.mouse_a\.rgb: .* too close to remote's colour"):
        load_scenario(with_catalogue(tmp_path, None, two))


def test_an_objects_own_colour_gives_it_its_own_look(tmp_path):
    two = {
        "mouse_a": {"class": "mouse", "xy": [0.3, -0.3], "rgb": [0.1, 0.5, 0.5]},
        "mouse_b": {"class": "mouse", "xy": [0.2, -0.1]},
    }
    sc = load_scenario(with_catalogue(tmp_path, None, two))
    looks = {o.name: o.model for o in sc.world.objects}
    assert looks["mouse_a"].rgb == (0.1, 0.5, 0.5) and looks["mouse_a"].size == looks["mouse_b"].size
    assert looks["mouse_b"] is sc.catalogue["mouse"]


@pytest.mark.parametrize(
    "shape, size",
    [("box", (0.12, 0.05, 0.04)), ("cylinder", (0.065, 0.065, 0.09)), ("open_box", (0.2, 0.16, 0.06))],
)
def test_the_simulator_builds_each_shape_to_its_entry(shape, size):
    kind = "container" if shape == "open_box" else "item"
    entry = {**MUG, "kind": kind, "shape": shape, "size": list(size), "mass": 0.3, "friction": 0.7}
    model = builtin_catalogue().extended({"thing": entry}, "test")["thing"]
    client = p.connect(p.DIRECT)
    try:
        body = create_object(client, model, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
        lo, hi = (np.array(v) for v in p.getAABB(body, -1, physicsClientId=client))
        links = range(-1, p.getNumJoints(body, physicsClientId=client))
        boxes = [p.getAABB(body, k, physicsClientId=client) for k in links]
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
        assert np.allclose(hi - lo, size, atol=0.003), (hi - lo, size)  # PyBullet pads AABBs by ~1 mm
        mass = sum(p.getDynamicsInfo(body, k, physicsClientId=client)[0] for k in links)
        assert mass == pytest.approx(0.3)
        assert p.getDynamicsInfo(body, -1, physicsClientId=client)[1] == pytest.approx(0.7)
        rgba = p.getVisualShapeData(body, physicsClientId=client)[0][7]
        assert np.allclose(rgba, (*MUG["rgb"], 1.0))
    finally:
        p.disconnect(client)


def test_the_example_folder_loads_when_copied_outside_the_checkout(tmp_path):
    folder = tmp_path / "mine"
    shutil.copytree(EXAMPLE, folder)
    sc = load_scenario(folder / "scenario.yaml")
    assert sc.catalogue["mug"].source == str((folder / "catalogue.yaml").resolve())
    assert sc.domain_path.name == "office.pddl"


def test_a_package_path_stays_inside_the_package(tmp_path):
    def mutate(raw):
        raw["domain"] = "vlinbt:../../etc/passwd"

    with pytest.raises(ConfigError, match=r"domain: .* resolves outside"):
        load_scenario(copy_scenario(tmp_path, mutate))


def test_a_class_may_not_take_the_furnitures_name(tmp_path):
    with pytest.raises(ConfigError, match=r"catalogue\.drawer: 'drawer' is the furniture's"):
        load_scenario(with_catalogue(tmp_path, {"drawer": MUG}))


def test_a_container_class_of_the_scenario_is_an_always_open_box_in_the_problem(tmp_path):
    from vlinbt.vlin.problem_writer import write_problem

    crate = {
        "kind": "container",
        "shape": "open_box",
        "size": [0.2, 0.16, 0.06],
        "mass": 0.3,
        "rgb": [0.55, 0.2, 0.6],
    }
    objects = {"crate": {"class": "crate", "xy": [0.36, 0.07]}}

    def mutate(raw):
        raw["catalogue"] = {"crate": crate}
        raw["disturbances"] = []
        raw["success"] = {"inside": ["remote", "crate"]}
        raw["instruction"] = "Put the remote in the crate."
        del raw["scene"]["objects"]["box"]
        raw["scene"]["objects"].update(objects)
        for arm in raw["scene"]["arms"].values():
            arm["reach"] = [p if p != "box" else "crate" for p in arm["reach"]]

    sc = load_scenario(copy_scenario(tmp_path, mutate, name="dynamic_pick_place"))
    scene = sc.initial_scene()
    assert scene.get("crate").kind == "box"
    problem = write_problem(scene, ["(in remote crate)"])
    assert "crate - box" in problem and "(open crate)" in problem

"""The rule-based interpreter names objects by the catalogue's words: a scenario's own classes are understood
with the words and home their entry gives, and nothing else in the package lists them."""

from __future__ import annotations

import pytest
from conftest import office_scene

from vlinbt.catalogue import builtin_catalogue
from vlinbt.vlin.interpreter import InstructionError
from vlinbt.vlin.rule_based import Lexicon, ground_goal
from vlinbt.vlin.scene import SceneObject

MUG = {
    "kind": "item",
    "shape": "cylinder",
    "size": [0.065, 0.065, 0.09],
    "mass": 0.3,
    "rgb": [0.9, 0.8, 0.1],
    "words": ["mug", "cup", "coffee mug"],
    "home": "tray",
}
TRAY = {
    "kind": "surface",
    "shape": "box",
    "size": [0.3, 0.22, 0.012],
    "mass": 0.4,
    "rgb": [0.5, 0.2, 0.6],
    "words": ["tray", "serving tray"],
}


@pytest.fixture
def mug_scene():
    catalogue = builtin_catalogue().extended({"mug": MUG, "tray": TRAY}, "user.yaml")
    scene = office_scene(
        SceneObject("mug", "mug", "item", position=(0.3, -0.2, 0.045), on="desk"),
        SceneObject("tray", "tray", "surface", position=(0.3, 0.16, 0.006)),
    )
    scene.catalogue = catalogue
    return scene


@pytest.mark.parametrize(
    "text, goal",
    [
        ("Put the coffee mug on the tray", ["(on mug tray)"]),
        ("put my cup on the serving tray please", ["(on mug tray)"]),
        ("find my mug", ["(on mug tray)"]),  # the entry's home
        ("put the mug in the box", ["(in mug box)"]),
        ("put the mug on the mouse pad", ["(on mug mouse_pad)"]),
    ],
)
def test_a_scenario_class_is_named_by_its_entrys_words(mug_scene, text, goal):
    assert ground_goal(text, mug_scene) == goal


def test_a_word_the_scenario_took_from_a_built_in_class_names_the_new_class(mug_scene):
    # "tray" is a word of the built-in box; with the user's tray class it names the tray
    assert ground_goal("put the mug on the tray", mug_scene) == ["(on mug tray)"]
    plain = office_scene(SceneObject("remote", "remote", "item", position=(0.4, -0.15, 0.01), on="desk"))
    assert ground_goal("put the remote in the tray", plain) == ["(in remote box)"]


def test_without_the_class_its_words_name_nothing_in_the_scene():
    plain = office_scene(SceneObject("remote", "remote", "item", position=(0.4, -0.15, 0.01), on="desk"))
    with pytest.raises(InstructionError, match="'mug' names a cup, but there is none in this scene"):
        ground_goal("put the mug in the box", plain)


def test_the_lexicon_file_names_no_catalogue_class():
    lex = Lexicon.load()
    named = {value for cat, value in lex.phrases.values() if cat == "objects"}
    assert named == {"desk", "drawer"}
    assert not set(builtin_catalogue()) & set(lex.home)
    with_words = lex.with_catalogue(builtin_catalogue())
    assert with_words.phrases[("computer", "mouse")] == ("objects", "mouse")
    assert with_words.home == {"mouse": "mouse_pad"}
    assert lex.with_catalogue(builtin_catalogue()) is with_words  # kept: a run plans many times

"""A scene that cannot be built as written is refused at load, naming the file and the key path with plain
numbers: overlapping objects, an object on an arm's base, in the cabinet or off the desk, and scripted
moves that put an object off the desk, into the cabinet or out of every arm's reach."""

from __future__ import annotations

import pytest
from scenario_copies import copy_scenario

from vlinbt.errors import ConfigError
from vlinbt.scenario import load_scenario


def _dynamic(tmp_path, mutate):
    def fixed_layout(raw):  # no jitter: the positions are the test's
        for o in raw["scene"]["objects"].values():
            o.pop("jitter_xy", None)
            o.pop("jitter_yaw", None)
        mutate(raw)

    return copy_scenario(tmp_path, fixed_layout, name="dynamic_pick_place")


def _objects(raw):
    return raw["scene"]["objects"]


def test_the_shipped_scenarios_pass_on_twenty_seeds():
    for name in ("find_mouse", "dynamic_pick_place"):
        for seed in range(20):
            load_scenario(name, seed=seed)


def test_two_objects_in_one_place_are_refused_with_plain_numbers(tmp_path):
    def same_place(raw):
        objs = _objects(raw)
        objs["box"]["xy"] = list(objs["remote"]["xy"])

    with pytest.raises(
        ConfigError, match=r"scene\.objects\.\w+\.xy: \[[0-9., -]+\] overlaps \w+ at \["
    ) as info:
        load_scenario(_dynamic(tmp_path, same_place))
    assert "np.float64" not in str(info.value)


def test_an_item_may_start_on_a_surface(tmp_path):
    def on_pad(raw):
        objs = _objects(raw)
        objs["pad"] = {"class": "mouse_pad", "xy": list(objs["remote"]["xy"])}

    load_scenario(_dynamic(tmp_path, on_pad))


@pytest.mark.parametrize(
    "xy, needle",
    [
        ("base", r"stands on arm \w+'s base"),
        ([-0.45, 0.6], "is not on the desk"),
    ],
)
def test_an_object_on_an_arm_base_or_off_the_desk_is_refused(tmp_path, xy, needle):
    def move(raw):
        base = next(iter(raw["scene"]["arms"].values()))["base"]
        _objects(raw)["remote"]["xy"] = base[:2] if xy == "base" else xy

    with pytest.raises(ConfigError, match=r"scene\.objects\.remote\.xy: .*" + needle):
        load_scenario(_dynamic(tmp_path, move))


@pytest.mark.parametrize(
    "effect, needle",
    [
        ({"move_to": [0.7, 0.0, 0.0]}, "inside the cabinet"),
        ({"move_to": [1.19, 0.85, 0.0]}, "out of every arm's reach"),
        ({"move_by": [3.0, 0.0, 0.0]}, "off the desk"),
    ],
)
def test_a_scripted_move_into_furniture_off_the_desk_or_out_of_reach_is_refused(tmp_path, effect, needle):
    def disturb(raw):
        raw["disturbances"] = [{"body": "remote", "at_s": 1.0, **effect}]

    with pytest.raises(ConfigError, match=r"disturbances\[0\]\.move_(to|by): moves remote to .*" + needle):
        load_scenario(_dynamic(tmp_path, disturb))

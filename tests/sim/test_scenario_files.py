"""Scenario files load for every seed, and each kind of malformed file gives its own specific error that
names the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from vlinbt.errors import ConfigError
from vlinbt.scenario import SCENARIOS_DIR, load_scenario


def test_find_mouse_hides_the_mouse_in_a_drawer_chosen_by_the_seed():
    drawers = {load_scenario("find_mouse", seed=s).hidden_in for s in range(10)}
    assert drawers == {"drawer_left", "drawer_middle", "drawer_right"}
    sc = load_scenario("find_mouse", seed=0)
    assert sc.instruction == "Find my mouse and put it on the mouse pad."
    assert sc.success == ("placed_on", "mouse", "mouse_pad")
    scene = sc.initial_scene()
    assert scene.get("mouse").visible is False and scene.get("mouse_pad").visible is True
    assert all(scene.get(d).is_open is False for d in ("drawer_left", "drawer_middle", "drawer_right"))


def test_dynamic_scenario_has_jittered_disturbances():
    a = load_scenario("dynamic_pick_place", seed=0).world.disturbances
    b = load_scenario("dynamic_pick_place", seed=1).world.disturbances
    assert [d.body for d in a] == ["remote", "box"]
    assert a[0].move_by != b[0].move_by
    assert a[1].when_held and a[1].trigger_body == "remote"


def _write(tmp_path: Path, mutate) -> Path:
    raw = yaml.safe_load((SCENARIOS_DIR / "find_mouse.yaml").read_text())
    raw["domain"] = str((SCENARIOS_DIR / raw["domain"]).resolve())
    mutate(raw)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _set(keys, value):
    def mutate(raw):
        d = raw
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return mutate


def _delete(keys):
    def mutate(raw):
        d = raw
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]

    return mutate


CASES = {
    "unknown key": (
        _set(["scene", "objects", "mouse", "colour"], "red"),
        r"scene\.objects\.mouse\.colour: unknown key",
    ),
    "wrong type": (_set(["limits", "max_replans"], "many"), r"limits\.max_replans: expected an integer"),
    "missing field": (_delete(["instruction"]), r"instruction: missing required key"),
    "bad vector": (
        _set(["scene", "arms", "left", "base"], [0.0, 0.35]),
        r"scene\.arms\.left\.base: expected a list of 3 numbers",
    ),
    "unknown class": (
        _set(["scene", "objects", "mouse", "class"], "keyboard"),
        r"scene\.objects\.mouse\.class: unknown object class 'keyboard'",
    ),
    "unknown drawer": (
        _set(["scene", "objects", "mouse", "in_drawer"], ["drawer_top"]),
        r"in_drawer\[0\]: unknown drawer .drawer_top. \(drawers: drawer_left, drawer_middle, drawer_right\)",
    ),
    "unreachable pose": (
        _set(["scene", "objects", "mouse_pad", "xy"], [2.0, 0.0]),
        r"scene\.objects\.mouse_pad\.xy: .* unreachable",
    ),
    "unknown reach place": (
        _set(["scene", "arms", "left", "reach"], ["shelf"]),
        r"scene\.arms\.left\.reach\[0\]: unknown place 'shelf'",
    ),
    "unknown success object": (
        _set(["success"], {"placed_on": ["keyboard", "mouse_pad"]}),
        r"success\.placed_on\[0\]: unknown object 'keyboard'",
    ),
    "domain outside project": (_set(["domain"], "/etc/passwd"), r"domain: '/etc/passwd' resolves outside"),
    "disturbance without trigger": (
        _set(["disturbances"], [{"body": "mouse", "move_by": [0.1, 0, 0]}]),
        r"disturbances\[0\]: needs a trigger",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_scenario_gives_specific_error(tmp_path, case):
    mutate, pattern = CASES[case]
    path = _write(tmp_path, mutate)
    with pytest.raises(ConfigError, match=pattern) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_invalid_yaml_names_file_and_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nscene: [1, 2\n")
    with pytest.raises(ConfigError, match=r"broken\.yaml: line \d+ column \d+: not valid YAML"):
        load_scenario(path)


def test_unknown_scenario_name_lists_known_ones():
    with pytest.raises(ConfigError, match=r"unknown scenario 'nope' \(known: .*find_mouse"):
        load_scenario("nope")


def test_yaml_tags_are_not_executed(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("name: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(path)

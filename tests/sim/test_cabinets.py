"""Furniture as data: cabinets and desk regions from a scenario's ``cabinets:`` and ``surfaces:`` keys, built
in PyBullet from the one geometry model, checked at load, perceived and evaluated."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from cabinet_scenes import write_two_cabinets

from vlinbt.bench.perception import open_drawer
from vlinbt.errors import ConfigError
from vlinbt.furniture import Cabinet, office_cabinet
from vlinbt.geometry import yaw_of_quat
from vlinbt.goal_evaluator import evaluate_goal, literals
from vlinbt.perception import Perception, PerceptionConfig
from vlinbt.scenario import PACKAGE_DIR, load_scenario, restrict_reach
from vlinbt.sim.assets.make_cabinet import cabinet_urdf
from vlinbt.sim.world import World


def test_no_cabinet_urdf_ships_and_the_generated_one_has_a_slide_per_drawer_where_the_model_puts_it():
    assert not list((PACKAGE_DIR / "sim" / "assets").glob("*.urdf"))
    office = cabinet_urdf(office_cabinet())
    for name, y in (("drawer_left", "0.2000"), ("drawer_middle", "0.0000"), ("drawer_right", "-0.2000")):
        assert f'<joint name="{name}_slide" type="prismatic">' in office
        assert (
            f'<origin xyz="0 {y} 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>' in office.split(f'"{name}_slide"')[1]
        )
    four = cabinet_urdf(Cabinet("c", (0.6, 0.0), drawers=("a", "b", "c_3", "d")))
    assert four.count('type="prismatic"') == 4 and four.count('name="divider_') == 2 * 3


def test_cabinets_key_names_drawers_after_the_cabinet_or_as_given(tmp_path):
    def given(raw):
        raw["scene"]["cabinets"]["supply"]["drawers"] = ["top_tray", "bottom_tray"]
        raw["scene"]["arms"]["right"]["reach"] = ["top_tray", "desk"]

    sc = load_scenario(write_two_cabinets(tmp_path))
    assert sc.world.furniture.drawers == ["filing_1", "filing_2", "supply_1", "supply_2"]
    assert sc.reach["left"] == ["filing_1", "filing_2", "desk", "left_side"]  # a cabinet: all its drawers
    assert [r.name for r in sc.world.regions] == ["left_side"]
    sc = load_scenario(write_two_cabinets(tmp_path, given))
    assert sc.world.furniture.drawers == ["filing_1", "filing_2", "top_tray", "bottom_tray"]


def test_the_office_cabinet_key_still_gives_the_three_named_drawers():
    sc = load_scenario("stow_remote")
    (cab,) = sc.world.cabinets
    assert (cab.name, cab.xy, cab.drawers) == (
        "cabinet",
        (0.62, 0.0),
        ("drawer_left", "drawer_middle", "drawer_right"),
    )


def _set(path, value):
    def mutate(raw):
        node = raw
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return mutate


BAD = {
    "overlapping cabinets": (
        _set(["scene", "cabinets", "supply", "xy"], [0.62, 0.10]),
        r"scene\.cabinets\.supply\.xy: \[0\.62, 0\.1\]: cabinet supply overlaps cabinet filing",
    ),
    "cabinet on a desk object": (
        _set(["scene", "objects", "remote", "xy"], [0.50, -0.20]),
        r"scene\.objects\.remote\.xy: \[0\.5, -0\.2\] is inside cabinet supply",
    ),
    "cabinet on an arm base": (
        _set(["scene", "cabinets", "supply", "xy"], [0.10, -0.35]),
        r"scene\.cabinets\.supply\.xy: \[0\.1, -0\.35\]: cabinet supply stands on arm left's base|"
        r"scene\.cabinets\.supply\.xy: \[0\.1, -0\.35\]: cabinet supply stands on arm right's base",
    ),
    "cabinet out of reach": (
        _set(["scene", "cabinets", "supply", "xy"], [0.90, -0.60]),
        r"scene\.cabinets\.supply: the handle of supply_1 is 0\.8\d m from the nearest arm base, out of "
        r"every arm's reach \(at most 0\.8 m\)",
    ),
    "duplicate drawer names": (
        _set(["scene", "cabinets", "supply", "drawers"], ["filing_1", "x"]),
        r"scene\.cabinets\.supply\.drawers\[0\]: the name 'filing_1' is already used by scene\.cabinets\.filing\.drawers",
    ),
    "drawer named like an object": (
        _set(["scene", "cabinets", "supply", "drawers"], ["remote"]),
        r"scene\.cabinets\.supply\.drawers\[0\]: the name 'remote' is already used by scene\.objects\.remote",
    ),
    "too many drawers": (
        _set(["scene", "cabinets", "supply", "width"], 0.40)
        and _set(["scene", "cabinets", "supply", "drawers"], 3),
        r"scene\.cabinets\.supply\.drawers: too many drawers for its width: 3 drawers in 0\.400 m",
    ),
    "bad drawers value": (
        _set(["scene", "cabinets", "supply", "drawers"], "two"),
        r"scene\.cabinets\.supply\.drawers: expected a number of drawers \(named supply_1, supply_2, \.\.\.\)",
    ),
    "both cabinet keys": (
        _set(["scene", "cabinet"], {"xy": [0.62, 0.0]}),
        r"scene\.cabinet: give either cabinet \(the office's one\) or cabinets, not both",
    ),
    "region off the desk": (
        _set(["scene", "surfaces", "left_side", "xy"], [1.25, 0.25]),
        r"scene\.surfaces\.left_side: \[1\.25, 0\.25\] \(size \[0\.2, 0\.16\]\) is not on the desk",
    ),
    "region on a cabinet": (
        _set(["scene", "surfaces", "left_side", "xy"], [0.60, 0.25]),
        r"scene\.surfaces\.left_side: \[0\.6, 0\.25\] overlaps cabinet filing",
    ),
    "unknown drawer in reach": (
        _set(["scene", "arms", "left", "reach"], ["drawer_left"]),
        r"scene\.arms\.left\.reach\[0\]: unknown place 'drawer_left'",
    ),
}


def _too_many(raw):
    raw["scene"]["cabinets"]["supply"]["width"] = 0.40
    raw["scene"]["cabinets"]["supply"]["drawers"] = 3


BAD["too many drawers"] = (_too_many, BAD["too many drawers"][1])


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_furniture_is_refused_at_load_naming_file_and_key(tmp_path, case):
    mutate, pattern = BAD[case]
    path = write_two_cabinets(tmp_path, mutate)
    with pytest.raises(ConfigError, match=pattern) as info:
        load_scenario(path)
    assert str(info.value).startswith(str(path)) and "np.float64" not in str(info.value)


def test_a_turned_cabinet_is_built_where_its_model_says_and_opens_along_its_axis():
    cab = Cabinet("turned", (0.55, 0.05), yaw=math.radians(20), drawers=("turned_1", "turned_2"))
    sc = load_scenario("stow_remote")
    world = World(__import__("dataclasses").replace(sc.world, cabinets=[cab]))
    try:
        gt = world.ground_truth()
        for d in cab.drawers:
            np.testing.assert_allclose(world.drawer_frame(d)[:2], cab.drawer_origin(d)[:2], atol=1e-6)
        open_drawer(world, "turned_2", 0.12)
        assert gt.drawer_opening("turned_2") == pytest.approx(0.12, abs=2e-3)
        moved = world.drawer_frame("turned_2") - cab.drawer_origin("turned_2")
        np.testing.assert_allclose(moved[:2], 0.12 * cab.pull_axis[:2], atol=3e-3)
        np.testing.assert_allclose(
            gt.handle_position("turned_2"),
            cab.handle_position("turned_2", gt.drawer_opening("turned_2")),
            atol=1e-9,
        )
    finally:
        world.close()


def test_perception_finds_every_drawer_of_two_cabinets_and_which_one_is_open(tmp_path):
    sc = load_scenario(write_two_cabinets(tmp_path))
    world = World(sc.world)
    try:
        per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
        open_drawer(world, "supply_2", 0.15)
        while world.sim_time < 1.0:
            world.step(8)
            per.update(world.sim_time)
        gt = world.ground_truth()
        for d in sc.world.furniture.drawers:
            est = per.drawer(d)
            assert est is not None and est.visible, d
            assert est.opening == pytest.approx(gt.drawer_opening(d), abs=0.01), d
            np.testing.assert_allclose(est.handle_position, gt.handle_position(d), atol=0.01)
        assert per.drawer("supply_2").is_open and not per.drawer("supply_1").is_open
        assert not per.drawer("filing_1").is_open and not per.drawer("filing_2").is_open
    finally:
        world.close()


def test_on_a_desk_region_holds_inside_its_rectangle_only(tmp_path):
    sc = load_scenario(write_two_cabinets(tmp_path))
    world = World(sc.world)
    try:
        gt, furniture = world.ground_truth(), sc.world.furniture
        goal = literals(["(on remote left_side)"])

        def check():
            return evaluate_goal(gt, goal, set(furniture.drawers), set(), furniture.regions)[0]

        outside = check()
        assert not outside.holds and outside.why == "outside the region" and outside.checked
        body = world.bodies["remote"]
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(body, [0.33, 0.22, pos[2]], quat, physicsClientId=world.client)
        world.step(60)
        inside = check()
        assert inside.holds and inside.measured["offset_from_centre_m"] == pytest.approx(
            (0.03, -0.03), abs=0.005
        )
    finally:
        world.close()


def test_perception_measures_a_turned_cabinets_drawer_in_its_own_axes(tmp_path):
    def turned(raw):
        raw["scene"]["cabinets"]["supply"] = {"xy": [0.60, -0.30], "yaw": 0.35, "drawers": 2}

    sc = load_scenario(write_two_cabinets(tmp_path, turned))
    world = World(sc.world)
    try:
        per = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
        open_drawer(world, "supply_1", 0.14)
        while world.sim_time < 1.0:
            world.step(8)
            per.update(world.sim_time)
        gt = world.ground_truth()
        est = per.drawer("supply_1")
        assert est is not None and est.is_open and est.opening == pytest.approx(0.14, abs=0.01)
        np.testing.assert_allclose(est.handle_position, gt.handle_position("supply_1"), atol=0.01)
        # the grasp closes across the turned tab's stem, and the interior lies over the drawer's floor
        assert yaw_of_quat(est.handle_grasp.quat) == pytest.approx(0.35, abs=1e-6) or yaw_of_quat(
            est.handle_grasp.quat
        ) == pytest.approx(0.35 - math.pi, abs=1e-6)
        cab = sc.world.furniture.cabinet_of("supply_1")
        assert cab.holds_point(est.interior_center[:2], "supply_1", gt.drawer_opening("supply_1"))
        assert per.drawer("supply_2").opening == pytest.approx(0.0, abs=0.01)
    finally:
        world.close()


def test_without_reach_lists_the_reach_model_decides_which_drawers_and_regions_an_arm_reaches(tmp_path):
    def no_lists(raw):
        for arm in raw["scene"]["arms"].values():
            del arm["reach"]

    sc = load_scenario(write_two_cabinets(tmp_path, no_lists))
    reach = restrict_reach(sc.initial_scene(), sc).reach
    # a drawer by its closed handle (0.8 m), a region by its centre and what lies on it (0.6 m), the desk
    # by the items on it: the remote lies 0.72 m from the left base
    assert set(reach["left"]) == {"left_side", "filing_1", "filing_2", "supply_1"}
    assert set(reach["right"]) == {"desk", "filing_2", "supply_1", "supply_2"}


def test_a_cabinet_urdf_is_written_once_per_geometry_and_a_failed_write_names_the_file(tmp_path, monkeypatch):
    from vlinbt.errors import ResourceError
    from vlinbt.furniture import office_cabinet
    from vlinbt.sim.assets.make_cabinet import cabinet_urdf, cabinet_urdf_file

    monkeypatch.setenv("VLINBT_CACHE_DIR", str(tmp_path / "cache"))
    first = cabinet_urdf_file(office_cabinet())
    assert first.parent == tmp_path / "cache" / "urdf" and first.read_text() == cabinet_urdf(office_cabinet())
    stamp = first.stat().st_mtime_ns
    assert cabinet_urdf_file(office_cabinet((0.7, 0.1))) == first  # the pose is not in the URDF
    assert first.stat().st_mtime_ns == stamp  # not written again
    (tmp_path / "blocked").write_text("a file where the cache folder would be")
    monkeypatch.setenv("VLINBT_CACHE_DIR", str(tmp_path / "blocked"))
    with pytest.raises(
        ResourceError, match=r"cannot write cabinet cabinet's URDF to .*blocked/urdf/cabinet-"
    ):
        cabinet_urdf_file(office_cabinet())

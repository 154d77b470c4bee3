"""Objects of one class keep their names when they have looks of their own (a per-object ``rgb``): perception
detects each by its own colour, so two mice that trade places are still told apart. A class of a
scenario's catalogue (a cylinder) is found by the colour window derived from its albedo. Real PyBullet
rendering; ground truth is read only to score."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from vlinbt.bench.perception import bench_world_config
from vlinbt.catalogue import builtin_catalogue
from vlinbt.perception import Perception, PerceptionConfig
from vlinbt.sim.world import ObjectPlacement, World

pytestmark = pytest.mark.slow  # renders and steps the simulated office

TEAL = (0.1, 0.5, 0.5)
A_XY, B_XY = (0.30, -0.22), (0.36, 0.02)


def mice(own_colour: bool) -> tuple[World, Perception]:
    cat = builtin_catalogue()
    look_a = cat["mouse"].looking(TEAL) if own_colour else cat["mouse"]
    objects = [
        ObjectPlacement("mouse_a", "mouse", A_XY, 0.3, model=look_a),
        ObjectPlacement("mouse_b", "mouse", B_XY, -0.4),
    ]
    world = World(bench_world_config(objects), seed=0)
    catalogue = cat.for_objects({"mouse_a": look_a} if own_colour else {})
    config = PerceptionConfig(objects={"mouse_a": "mouse", "mouse_b": "mouse"}, catalogue=catalogue)
    return world, Perception(world.cameras, config)


def run_for(world: World, per: Perception, seconds: float) -> None:
    for _ in range(round(seconds * 30)):
        world.step(8)
        per.update(world.sim_time)


def swap(world: World, a: str, b: str) -> None:
    """Test-only: two bodies trade places at once (a person swapping them while no camera looks)."""
    c = world.client
    pa, qa = p.getBasePositionAndOrientation(world.bodies[a], physicsClientId=c)
    pb, qb = p.getBasePositionAndOrientation(world.bodies[b], physicsClientId=c)
    p.resetBasePositionAndOrientation(world.bodies[a], pb, qb, physicsClientId=c)
    p.resetBasePositionAndOrientation(world.bodies[b], pa, qa, physicsClientId=c)


def errors(world: World, per: Perception) -> dict[str, float]:
    gt = world.ground_truth()
    return {
        n: float(np.linalg.norm(per.estimate(n).position[:2] - gt.pose(n)[0][:2]))
        for n in ("mouse_a", "mouse_b")
    }


def test_a_mouse_with_its_own_colour_keeps_its_name_when_the_two_trade_places():
    world, per = mice(own_colour=True)
    try:
        run_for(world, per, 0.5)
        assert max(errors(world, per).values()) < 0.005
        swap(world, "mouse_a", "mouse_b")
        run_for(world, per, 1.0)
        err = errors(world, per)
        assert max(err.values()) < 0.005, err  # each name follows its own body
    finally:
        world.close()


def test_two_mice_that_look_alike_trade_names_when_they_trade_places():
    """Why the loader refuses look-alikes: by position alone, a swap is not seen."""
    world, per = mice(own_colour=False)
    try:
        run_for(world, per, 0.5)
        swap(world, "mouse_a", "mouse_b")
        run_for(world, per, 1.0)
        err = errors(world, per)
        assert min(err.values()) > 0.15, err  # each name stayed where its body was
    finally:
        world.close()


def test_a_cylinder_of_a_scenarios_catalogue_is_found_by_its_derived_colour():
    mug_entry = {
        "kind": "item",
        "shape": "cylinder",
        "size": [0.065, 0.065, 0.09],
        "mass": 0.25,
        "rgb": [0.9, 0.8, 0.1],
    }
    cat = builtin_catalogue().extended({"mug": mug_entry}, "test")
    world = World(
        bench_world_config([ObjectPlacement("mug", "mug", (0.32, -0.18), 0.0, model=cat["mug"])]), seed=0
    )
    try:
        per = Perception(world.cameras, PerceptionConfig(objects={"mug": "mug"}, catalogue=cat))
        run_for(world, per, 0.5)
        est = per.estimate("mug")
        pos = world.ground_truth().pose("mug")[0]
        assert est is not None and est.visible
        assert np.linalg.norm(est.position - pos) < 0.005, (est.position, pos)
        assert est.grasp.feasible and est.grasp.width == pytest.approx(0.065)
        # a round object's yaw is not observable: every estimate folds to the same one
        assert abs(est.yaw) < np.deg2rad(0.5)
    finally:
        world.close()

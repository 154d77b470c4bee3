"""WorldConfig.wrist_camera_size: the wrist cameras' frames at another size (with their K), the fixed
cameras' as specified; --wrist-size is parsed or refused by name."""

from __future__ import annotations

import numpy as np
import pytest

from vlinbt.bench.run_speed import parse_size
from vlinbt.errors import ConfigError
from vlinbt.scenario import load_scenario
from vlinbt.sim import World
from vlinbt.sim.camera import intrinsics_matrix


def test_wrist_cameras_draw_frames_of_the_size_asked_for():
    sc = load_scenario("dynamic_pick_place", seed=0)
    sc.world.wrist_camera_size = (160, 120)
    world = World(sc.world)
    try:
        world.step(8)
        wrist = world.cameras.render("wrist_left")
        overhead = world.cameras.render("overhead")
        assert wrist.rgb.shape == (120, 160, 3) and wrist.depth.shape == (120, 160)
        np.testing.assert_array_equal(
            wrist.K, intrinsics_matrix(160, 120, world.cameras.spec("wrist_left").fov_deg)
        )
        assert world.cameras.spec("wrist_left").width == 160
        assert overhead.rgb.shape == (240, 320, 3)
        assert (wrist.depth > 0).any()
    finally:
        world.close()


def test_wrist_size_flag_is_parsed_or_refused():
    assert parse_size("160x120") == (160, 120)
    assert parse_size(None) is None
    for bad in ("160", "x120", "160x", "4x4", "axb"):
        with pytest.raises(ConfigError, match="--wrist-size"):
            parse_size(bad)

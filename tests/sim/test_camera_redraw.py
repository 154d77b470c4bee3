"""A camera draws again only what can have changed: a copy of its last frame when nothing in view moved,
the rectangle around what moved otherwise, the whole frame when the camera itself moved. Each way must give
the frame a whole redraw would (pixels at triangle edges aside)."""

from __future__ import annotations

import numpy as np
import pytest

from vlinbt.scenario import load_scenario
from vlinbt.sim import World
from vlinbt.sim.camera import CameraFrame, _merge_rects
from vlinbt.sim.panda import HOME_Q

pytestmark = pytest.mark.slow  # steps and renders the simulated office

EDGE_PIXELS = 10  # pixels at triangle edges the rasteriser may round differently in a redrawn rectangle


@pytest.fixture
def world():
    w = World(load_scenario("find_mouse", seed=1).world, seed=1)
    yield w
    w.close()


def _whole(w: World, name: str) -> CameraFrame:
    """The frame drawn whole now, leaving the camera's memory of its last frame as it was."""
    cam = w._cameras[name]
    saved, counts = cam._last, (cam.renders, cam.patches, cam.reuses)
    cam.forget()
    frame = cam.render(w.sim_time)
    cam._last, (cam.renders, cam.patches, cam.reuses) = saved, counts
    return frame


def _differing_pixels(a: CameraFrame, b: CameraFrame) -> int:
    return int((np.any(a.rgb != b.rgb, axis=2) | (np.abs(a.depth - b.depth) > 1e-4)).sum())


def test_a_still_scene_gives_the_last_frame_again(world):
    cams = world._cameras
    for cam in cams.values():
        cam.render(world.sim_time)
    world.step(24)  # the arms hold still, objects rest
    for name, cam in cams.items():
        frame = cam.render(world.sim_time)
        assert (cam.renders, cam.patches, cam.reuses) == (1, 0, 1), name
        assert _differing_pixels(frame, _whole(world, name)) == 0, name
        assert frame.time_s == world.sim_time


def test_an_arm_moving_in_view_is_redrawn_in_a_rectangle_and_its_wrist_camera_whole(world):
    cams = world._cameras
    for cam in cams.values():
        cam.render(world.sim_time)
    q = HOME_Q.copy()
    q[0] += 0.3
    q[3] += 0.3
    world._command("right", q)
    for _ in range(3):
        world.step(8)
        for cam in cams.values():
            cam.render(world.sim_time)
    over, moving, still = cams["overhead"], cams["wrist_right"], cams["wrist_left"]
    assert over.patches == 3 and over.renders == 1
    assert 0.0 < over.patched_share < 3 * 0.6
    assert moving.renders == 4 and moving.patches == 0 and moving.reuses == 0
    assert still.renders == 1
    for name in cams:
        frame = cams[name].render(world.sim_time)  # nothing moved since the last frame: a copy
        assert _differing_pixels(frame, _whole(world, name)) <= EDGE_PIXELS, name
    # what moved is in the patch: the moved arm's pixels differ from the first frame's
    first = World(load_scenario("find_mouse", seed=1).world, seed=1)
    try:
        assert _differing_pixels(over.render(world.sim_time), _whole(first, "overhead")) > 500
    finally:
        first.close()


def test_a_copied_frame_is_the_callers_own(world):
    cam = world._cameras["overhead"]
    a = cam.render(world.sim_time)
    a.rgb[:] = 0
    a.depth[:] = 0.0
    b = cam.render(world.sim_time)
    assert cam.reuses == 1
    assert b.rgb.any() and b.depth.any()


def test_forget_draws_the_next_frame_whole(world):
    cam = world._cameras["overhead"]
    cam.render(world.sim_time)
    cam.forget()
    cam.render(world.sim_time)
    assert (cam.renders, cam.reuses) == (2, 0)


def test_segmentation_is_drawn_when_asked_even_if_the_last_frame_had_none(world):
    cam = world._cameras["overhead"]
    cam.render(world.sim_time)
    frame = cam.render(world.sim_time, with_segmentation=True)
    assert cam.renders == 2 and frame.segmentation is not None
    assert (frame.segmentation == world.bodies["desk"]).any()


def test_render_counts_name_every_camera(world):
    world.cameras.render("overhead")
    world.cameras.render("overhead")
    counts = world.cameras.render_counts()
    assert set(counts) == {"overhead", "wrist_left", "wrist_right"}
    assert counts["overhead"] == {
        "rendered": 1,
        "patched": 0,
        "patched_share": 0.0,
        "patch_draws": 0,
        "reused": 1,
    }


def test_invalidating_the_world_state_makes_every_camera_draw_whole(world):
    for name in world.cameras.names:
        world.cameras.render(name)
    world.invalidate_state()
    for name in world.cameras.names:
        world.cameras.render(name)
    assert all(c["rendered"] == 2 for c in world.cameras.render_counts().values())


def test_two_arms_moving_apart_are_redrawn_in_a_rectangle_each(world):
    over = world._cameras["overhead"]
    over.render(world.sim_time)
    for arm in ("left", "right"):
        q = HOME_Q.copy()
        q[3] += 0.3
        world._command(arm, q)
    for _ in range(2):
        world.step(8)
        frame = over.render(world.sim_time)
        assert _differing_pixels(frame, _whole(world, "overhead")) <= EDGE_PIXELS
    assert over.patches == 2 and over.patch_draws == 4  # one rectangle per arm, the desk between not drawn
    assert over.patched_share < 2 * 0.6


def test_rectangles_are_merged_only_where_one_draw_costs_less_than_two():
    near = [(0, 0, 10, 10), (12, 0, 22, 10)]  # 40 pixels between them: one draw
    assert _merge_rects(near, draw_pixels=100) == [(0, 0, 22, 10)]
    far = [(0, 0, 10, 10), (200, 0, 210, 10)]  # 1,900 pixels between: two draws
    assert sorted(_merge_rects(far, draw_pixels=100)) == far
    assert _merge_rects([(0, 0, 10, 10), (5, 5, 8, 8)], draw_pixels=0) == [(0, 0, 10, 10)]

"""A fixed camera that draws the desk once (vlinbt.sim.backdrop) hands out the frames it would draw with the
desk in every frame: whole, redrawn around a moving arm, with segmentation, and after the desk moved."""

from __future__ import annotations

import numpy as np
import pybullet as p

from vlinbt.scenario import load_scenario
from vlinbt.sim import World
from vlinbt.sim.camera import Camera
from vlinbt.sim.panda import HAND_LINK, HOME_Q


def _twin(world: World, name: str) -> tuple[Camera, Camera]:
    """The world's camera (with the backdrop) and one like it drawing every body in every frame."""
    cam = world._cameras[name]
    plain = Camera(world.client, cam.spec, cam._mount_body, HAND_LINK, world.renderer, None, None)
    return cam, plain


def _same(a, b) -> None:
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.depth, b.depth)
    if a.segmentation is not None or b.segmentation is not None:
        np.testing.assert_array_equal(a.segmentation, b.segmentation)


def test_overhead_frames_with_the_desk_drawn_once_are_the_frames_drawn_with_it():
    world = World(load_scenario("find_mouse", seed=0).world)
    try:
        cam, plain = _twin(world, "overhead")
        assert cam._backdrop is not None and plain._backdrop is None
        world.step(24)
        for seg in (False, True):
            _same(cam.render(world.sim_time, seg), plain.render(world.sim_time, seg))
        # the left arm swings across the desk: frames redrawn around it
        q = HOME_Q.copy()
        for k in range(8):
            q[0] = HOME_Q[0] - 0.08 * (k + 1)
            world.robots.set_joint_targets("left", q)
            world.step(8)
            a, b = cam.render(world.sim_time), plain.render(world.sim_time)
            _same(a, b)
        assert cam.patches > 0 and plain.patches > 0  # the redraw path was taken by both
        # a static body moved: the camera stops using the backdrop and still draws what is there
        desk = world.bodies["desk"]
        pos, quat = p.getBasePositionAndOrientation(desk, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(
            desk, (pos[0] + 0.05, pos[1], pos[2]), quat, physicsClientId=world.client
        )
        world.invalidate_state()
        plain.forget()
        _same(cam.render(world.sim_time), plain.render(world.sim_time))
        assert cam._backdrop is None
    finally:
        world.close()


def test_wrist_cameras_and_a_switched_off_backdrop_draw_every_body():
    sc = load_scenario("find_mouse", seed=0)
    world = World(sc.world)
    try:
        assert world._cameras["wrist_left"]._backdrop is None  # a moving camera sees the desk move
    finally:
        world.close()
    sc.world.camera_backdrop = False
    world = World(sc.world)
    try:
        assert all(c._backdrop is None for c in world._cameras.values())
    finally:
        world.close()

"""The cameras' renderer: tiny always works; egl (PyBullet's EGL plugin) draws the same scene as the
TinyRenderer does (depth within a millimetre or so, the same segmentation) where the plugin loads here;
auto picks egl exactly when its test frame is right; a world closes its plugin and its client, also when
building it fails."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from vlinbt.errors import ConfigError
from vlinbt.scenario import load_scenario
from vlinbt.sim import ObjectPlacement, World
from vlinbt.sim import renderer as R
from vlinbt.sim.panda import HOME_Q

EGL, WHY = R.egl_works()
needs_egl = pytest.mark.skipif(not EGL, reason=f"no EGL renderer here: {WHY}")


def _connected() -> set[int]:
    return {c for c in range(64) if p.isConnected(c)}


def test_unknown_renderer_is_an_error_naming_it_and_the_choices():
    with pytest.raises(ConfigError, match=r"'opengl'.*auto, egl, tiny"):
        R.resolve("opengl")


def test_tiny_is_the_default_and_the_environment_can_name_another(monkeypatch):
    monkeypatch.delenv(R.RENDERER_ENV, raising=False)
    assert R.resolve(None) == "tiny"
    monkeypatch.setenv(R.RENDERER_ENV, "tiny")
    assert R.resolve(None) == "tiny"
    monkeypatch.setenv(R.RENDERER_ENV, "bogus")
    with pytest.raises(ConfigError, match="bogus"):
        R.resolve(None)


def test_auto_is_egl_exactly_where_the_test_frame_is_right():
    assert R.resolve("auto") == ("egl" if EGL else "tiny")


def test_egl_where_it_does_not_work_says_why():
    if EGL:
        assert R.resolve("egl") == "egl"
    else:
        with pytest.raises(ConfigError, match="egl is not available"):
            R.resolve("egl")


@pytest.mark.slow
@pytest.mark.parametrize("renderer", ["tiny", pytest.param("egl", marks=needs_egl)])
def test_a_world_whose_build_fails_closes_its_client(renderer):
    sc = load_scenario("find_mouse", seed=1)
    sc.world.objects.append(ObjectPlacement("stray", "mouse", (0.0, 0.0), drawer="no_such_drawer"))
    before = _connected()
    with pytest.raises(KeyError, match="no_such_drawer"):
        World(sc.world, seed=1, renderer=renderer)
    assert _connected() == before


@pytest.fixture(scope="module")
def pair():
    """The same office built twice: drawn by the TinyRenderer and by the EGL plugin."""
    if not EGL:
        pytest.skip(f"no EGL renderer here: {WHY}")
    tiny = World(load_scenario("find_mouse", seed=1).world, seed=1, renderer="tiny")
    egl = World(load_scenario("find_mouse", seed=1).world, seed=1, renderer="egl")
    yield tiny, egl
    tiny.close()
    egl.close()


@pytest.mark.slow
@needs_egl
@pytest.mark.parametrize("camera", ["overhead", "wrist_left"])
def test_egl_frames_agree_with_the_tiny_renderers_in_depth_and_segmentation(pair, camera):
    tiny, egl = pair
    assert (tiny.renderer, egl.renderer) == ("tiny", "egl")
    a = tiny.cameras.render(camera, with_segmentation=True)
    b = egl.cameras.render(camera, with_segmentation=True)
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_allclose(a.cam_pos, b.cam_pos)
    both = (a.depth > 0) & (b.depth > 0)
    # the desk fills most of the view; past its edge EGL shows background where the TinyRenderer's is not 0
    assert both.mean() > 0.9 and (both == (b.depth > 0)).mean() > 0.999
    dz = np.abs(a.depth - b.depth)[both]
    assert np.median(dz) < 1e-3 and np.quantile(dz, 0.99) < 5e-3, (np.median(dz), np.quantile(dz, 0.99))
    assert (a.segmentation == b.segmentation).mean() > 0.995
    # every body the TinyRenderer shows, EGL shows in nearly the same pixels
    for body in np.unique(a.segmentation[a.segmentation >= 0] & ((1 << 24) - 1)):
        na = int(((a.segmentation & ((1 << 24) - 1)) == body).sum())
        nb = int(((b.segmentation & ((1 << 24) - 1)) == body).sum())
        assert abs(na - nb) <= max(10, 0.03 * na), (body, na, nb)


@pytest.mark.slow
@needs_egl
def test_egl_shows_an_objects_colour_as_the_tiny_renderer_does(pair):
    """Shading differs (the plugin lights and shadows the scene its own way); an object's hue does not."""
    tiny, egl = pair
    import cv2

    a = tiny.cameras.render("overhead", with_segmentation=True)
    b = egl.cameras.render("overhead", with_segmentation=True)
    pad = tiny.bodies["mouse_pad"]
    mask = ((a.segmentation & ((1 << 24) - 1)) == pad) & ((b.segmentation & ((1 << 24) - 1)) == pad)
    assert mask.sum() > 50
    ha = cv2.cvtColor(a.rgb, cv2.COLOR_RGB2HSV)[mask][:, 0].astype(float)
    hb = cv2.cvtColor(b.rgb, cv2.COLOR_RGB2HSV)[mask][:, 0].astype(float)
    assert abs(np.median(ha) - np.median(hb)) <= 4, (np.median(ha), np.median(hb))


@pytest.mark.slow
@needs_egl
def test_an_egl_camera_reuses_a_still_frame_and_redraws_whole_when_anything_moved():
    w = World(load_scenario("find_mouse", seed=1).world, seed=1, renderer="egl")
    try:
        cam = w._cameras["overhead"]
        assert not cam.draw_patches
        cam.render(w.sim_time)
        w.step(24)  # the arms hold still, objects rest
        cam.render(w.sim_time)
        assert (cam.renders, cam.patches, cam.reuses) == (1, 0, 1)
        q = HOME_Q.copy()
        q[0] += 0.3
        w._command("right", q)
        w.step(24)
        cam.render(w.sim_time)
        assert (cam.renders, cam.patches, cam.reuses) == (2, 0, 1)
    finally:
        w.close()
        w.close()  # again: nothing
    assert not p.isConnected(w.client)


@pytest.mark.slow
@needs_egl
def test_under_egl_both_arms_are_recorded_with_the_render_panda(pair):
    """The plugin's visual shape data is garbage for the second body of a URDF; the recording's robot
    model asks the loader instead."""
    from vlinbt.sim.panda import RENDER_URDF
    from vlinbt.telemetry.robot_model import _default_urdf

    _, egl = pair
    for arm in ("left", "right"):
        assert _default_urdf("panda", egl.client, egl.bodies[arm]) == RENDER_URDF


def test_the_cli_refuses_an_unknown_renderer_with_exit_2():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "vlinbt.run", "--scenario", "find_mouse", "--renderer", "opengl"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "--renderer" in out.stderr and "opengl" in out.stderr

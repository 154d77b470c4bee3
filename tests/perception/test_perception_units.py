"""Perception's pure parts: footprint fitting, grasp geometry, catalogue, detector registry and its port."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vlinbt.errors import ConfigError
from vlinbt.geometry import quat_rotate
from vlinbt.perception import (
    DETECTORS,
    Perception,
    PerceptionConfig,
    load_catalogue,
    make_detector,
    register_detector,
    top_down_grasp,
)
from vlinbt.perception.localisation import fit_footprint, wrap_yaw
from vlinbt.ports import PerceptionView
from vlinbt.scenario import load_scenario

CAT = load_catalogue()


def sampled_rectangle(centre, yaw, length, width, step=0.006, phase=(0.0, 0.0)) -> np.ndarray:
    """World (x, y) of a pixel grid's samples that fall inside a rotated rectangle (an overhead view)."""
    r = np.hypot(length, width)
    gx, gy = np.meshgrid(np.arange(-r, r, step) + phase[0], np.arange(-r, r, step) + phase[1])
    pts = np.column_stack([gx.ravel(), gy.ravel()]) + centre
    d = pts - centre
    c, s = np.cos(yaw), np.sin(yaw)
    a, b = d @ [c, s], d @ [-s, c]
    return pts[(np.abs(a) <= length / 2) & (np.abs(b) <= width / 2)]


@settings(max_examples=60, deadline=None)
@given(
    cls=st.sampled_from(["mouse", "remote", "mouse_pad", "box"]),
    yaw=st.floats(-np.pi, np.pi),
    x=st.floats(0.1, 0.5),
    y=st.floats(-0.4, 0.4),
    phase=st.tuples(st.floats(0, 0.006), st.floats(0, 0.006)),
)
def test_footprint_fit_recovers_a_pixel_sampled_rectangle(cls, yaw, x, y, phase):
    model = CAT[cls]
    pts = sampled_rectangle(np.array([x, y]), yaw, model.size[0], model.size[1], phase=phase)
    centre, est_yaw, ext, quality = fit_footprint(pts, model, sample_step=0.006)
    # grid quantisation only: at most half a 6 mm step on each axis, so 3 mm * sqrt(2) = 4.24 mm in all
    assert np.linalg.norm(centre - [x, y]) < 0.0045
    assert abs(wrap_yaw(est_yaw - yaw, 180.0)) < np.deg2rad(6.0)
    assert quality > 0.9  # a 6 mm grid on a 5.8 cm side loses up to one row of samples


def test_partial_view_keeps_the_prior_orientation_and_stays_consistent_with_it():
    model = CAT["remote"]
    pts = sampled_rectangle(np.array([0.3, 0.0]), 0.3, model.size[0], model.size[1], step=0.002)
    ax = np.array([np.cos(0.3), np.sin(0.3)])
    visible = pts[(pts - [0.3, 0.0]) @ ax > 0.02]  # an arm hides most of one end
    centre, yaw, _, quality = fit_footprint(visible, model, prior_xy=np.array([0.3, 0.0]), prior_yaw=0.3)
    assert quality < 0.7
    assert yaw == pytest.approx(0.3)
    assert np.linalg.norm(centre - [0.3, 0.0]) < 0.002


def test_wrap_yaw_folds_by_the_symmetry():
    assert wrap_yaw(np.pi - 0.1, 180.0) == pytest.approx(-0.1)
    assert wrap_yaw(0.2 + 2 * np.pi, 360.0) == pytest.approx(0.2)


def test_top_down_grasp_stays_above_the_support_and_checks_width():
    remote = top_down_grasp(np.array([0.3, 0.1, 0.011]), 0.4, (0.18, 0.048, 0.022))
    assert remote.feasible and remote.width == pytest.approx(0.048)
    assert 0.005 <= remote.position[2] <= 0.022 - 0.009  # below the top, clear of the desk
    fingers = quat_rotate(remote.quat, [0.0, 1.0, 0.0])
    assert abs(fingers @ [np.cos(0.4), np.sin(0.4), 0.0]) < 1e-9
    pad = top_down_grasp(np.array([0.3, 0.1, 0.002]), 0.0, (0.22, 0.18, 0.004))
    assert pad.position[2] >= 0.005 and not pad.feasible  # too thin and too wide
    box = top_down_grasp(np.array([0.3, 0.1, 0.035]), 0.0, (0.22, 0.18, 0.07))
    assert not box.feasible and box.opening <= 0.08


def test_catalogue_file_errors_name_the_file_and_key(tmp_path):
    bad = tmp_path / "cat.yaml"
    bad.write_text(
        "classes:\n  mouse: {kind: item, size: [0.1, 0.05], rgb: [0, 0, 0], colour: {}}\nhandle: {rgb: [0, 1, 0], colour: {}}\n"
    )
    with pytest.raises(ConfigError, match=r"cat\.yaml: classes\.mouse\.size"):
        load_catalogue(bad)
    with pytest.raises(ConfigError, match="not found"):
        load_catalogue(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="unknown object class 'stapler'"):
        CAT["stapler"]


class _NoCameras:
    names: list[str] = []


def test_perception_is_a_perception_view_naming_its_objects():
    per = Perception(_NoCameras(), PerceptionConfig(objects={"mouse": "mouse", "box": "box"}))
    assert isinstance(per, PerceptionView)
    assert per.names == ["mouse", "box"]
    assert per.estimate("mouse") is None and per.revision == 0


def test_unknown_detector_is_a_config_error_listing_the_registered_ones():
    with pytest.raises(ConfigError, match="colour.*segmentation_oracle"):
        make_detector("grounding_dino", CAT)


def test_a_registered_detector_is_built_by_name():
    @register_detector("test_blind")
    class Blind:
        needs_segmentation = False

        def __init__(self, catalogue):
            self.catalogue = catalogue

        def detect(self, frame, labels):
            return []

    try:
        det = make_detector("test_blind", CAT)
        assert isinstance(det, Blind) and det.catalogue is CAT
    finally:
        del DETECTORS["test_blind"]


def test_config_from_scenario_holds_the_prior_only():
    sc = load_scenario("find_mouse", seed=3)
    cfg = PerceptionConfig.from_scenario(sc)
    assert cfg.objects == {"mouse": "mouse", "mouse_pad": "mouse_pad"}
    (cab,) = cfg.furniture.cabinets
    assert cab.xy == pytest.approx((0.62, 0.0)) and cab.yaw == 0.0
    bays = {d: cab.drawer_origin(d)[1] for d in cab.drawers}
    assert bays == pytest.approx({"drawer_left": 0.2, "drawer_middle": 0.0, "drawer_right": -0.2})
    assert cfg.detector == "colour" and cfg.stale_after_s == 1.0 and cfg.change_threshold_m == 0.01

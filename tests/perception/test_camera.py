"""Pinhole model of the OAK-D preview against hand-computed values (seed report 3.4)."""
import math

import numpy as np
import pytest

from perception.camera import CameraModel


def test_defaults_are_the_seed_values():
    cam = CameraModel()
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (322.03, 429.4, 200.0, 200.0)
    assert (cam.width, cam.height, cam.depth_width, cam.depth_height) == (400, 400, 1280, 720)
    assert cam.mount_z == pytest.approx(0.244)


def test_project_hand_computed():
    cam = CameraModel()
    # a cone foot 2 m ahead, 0.5 m to the left, on the floor 0.244 m below the camera
    u, v = cam.project(2.0, 0.5, -0.244)
    assert u == pytest.approx(200.0 - 322.03 * 0.5 / 2.0)      # 119.4925: left of centre
    assert u == pytest.approx(119.4925)
    assert v == pytest.approx(200.0 + 429.4 * 0.244 / 2.0)     # 252.3868: below centre
    assert v == pytest.approx(252.3868)


def test_backproject_hand_computed_and_signs():
    cam = CameraModel()
    X, Y, Z = cam.backproject(119.4925, 252.3868, 2.0)
    assert (X, Y, Z) == pytest.approx((2.0, 0.5, -0.244), abs=1e-6)
    # right of and above the centre: y negative (right), z positive (up)
    X, Y, Z = cam.backproject(300.0, 100.0, 4.0)
    assert X == 4.0
    assert Y == pytest.approx(-100.0 * 4.0 / 322.03)
    assert Z == pytest.approx(100.0 * 4.0 / 429.4)


def test_round_trip_on_arrays():
    cam = CameraModel(fx=300.0, fy=410.0, cx=190.0, cy=205.0)
    rng = np.random.default_rng(1)
    u = rng.uniform(0, 400, 50)
    v = rng.uniform(0, 400, 50)
    d = rng.uniform(0.75, 8.0, 50)
    X, Y, Z = cam.backproject(u, v, d)
    u2, v2 = cam.project(X, Y, Z)
    np.testing.assert_allclose(u2, u)
    np.testing.assert_allclose(v2, v)


def test_rgb_to_depth_px_scales_each_axis():
    cam = CameraModel()
    assert cam.rgb_to_depth_px(100.0, 200.0) == pytest.approx((320.0, 360.0))
    assert cam.rgb_to_depth_px(400.0, 400.0) == pytest.approx((1280.0, 720.0))


def test_scaled_to_and_camera_info():
    cam = CameraModel().scaled_to(800, 200)
    assert (cam.fx, cam.cx, cam.fy, cam.cy) == pytest.approx((644.06, 400.0, 214.7, 100.0))
    k = [500.0, 0, 320.0, 0, 510.0, 240.0, 0, 0, 1]
    info = CameraModel.from_camera_info(k, 640, 480)
    assert (info.fx, info.fy, info.cx, info.cy, info.width, info.height) == (500.0, 510.0, 320.0, 240.0, 640, 480)
    with pytest.raises(ValueError):
        CameraModel.from_camera_info([1, 2, 3], 640, 480)
    assert math.isclose(CameraModel().metres_per_px(3.2203), 0.01)

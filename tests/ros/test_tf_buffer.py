"""The small TF buffer used where tf2_ros is missing (mission/ros/tf_buffer.py; no ROS needed)."""
from __future__ import annotations

import math

import pytest

from mission.ros.tf_buffer import SimpleTfBuffer, quaternion_of_yaw, yaw_of_quaternion


def test_chain_and_inverse():
    b = SimpleTfBuffer()
    b.set_transform("map", "odom", 1.0, (1.0, 0.0, 0.0), quaternion_of_yaw(math.pi / 2))
    b.set_transform("odom", "base_link", 1.0, (1.0, 0.0, 0.0), quaternion_of_yaw(0.0))
    b.set_transform("base_link", "camera", 0.0, (0.1, 0.0, 0.24), quaternion_of_yaw(0.0), static=True)
    t = b.lookup("map", "camera", 1.0)
    assert t.translation == pytest.approx((1.0, 1.1, 0.24))
    assert t.yaw == pytest.approx(math.pi / 2)
    inv = b.lookup("camera", "map", 1.0)
    assert inv.translation == pytest.approx((-1.1, 1.0, -0.24))
    assert inv.yaw == pytest.approx(-math.pi / 2)


def test_interpolation_and_extrapolation_limits():
    b = SimpleTfBuffer(tolerance_s=0.1)
    b.set_transform("map", "base_link", 0.0, (0.0, 0.0, 0.0), quaternion_of_yaw(0.0))
    b.set_transform("map", "base_link", 2.0, (2.0, 0.0, 0.0), quaternion_of_yaw(math.pi / 2))
    mid = b.lookup("map", "base_link", 1.0)
    assert mid.translation[0] == pytest.approx(1.0)
    assert mid.yaw == pytest.approx(math.pi / 4)
    assert b.lookup("map", "base_link", 2.05) is not None   # within the tolerance
    assert b.lookup("map", "base_link", 3.0) is None         # no extrapolation
    assert b.lookup("map", "base_link").stamp == pytest.approx(2.0)  # latest


def test_unconnected_frames_and_bad_input():
    b = SimpleTfBuffer()
    b.set_transform("map", "a", 0.0, (0, 0, 0), (0, 0, 0, 1))
    b.set_transform("other", "b", 0.0, (0, 0, 0), (0, 0, 0, 1))
    assert b.lookup("a", "b") is None
    with pytest.raises(ValueError):
        b.set_transform("map", "c", 0.0, (float("nan"), 0, 0), (0, 0, 0, 1))
    with pytest.raises(ValueError):
        b.set_transform("map", "c", 0.0, (0, 0, 0), (0, 0, 0, 0))


def test_cache_drops_old_transforms():
    b = SimpleTfBuffer(cache_s=1.0, tolerance_s=0.0)
    for i in range(5):
        b.set_transform("map", "base_link", float(i), (float(i), 0, 0), (0, 0, 0, 1))
    assert b.lookup("map", "base_link", 1.0) is None
    assert b.lookup("map", "base_link", 3.5).translation[0] == pytest.approx(3.5)


def test_yaw_round_trip():
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.0):
        assert yaw_of_quaternion(quaternion_of_yaw(yaw)) == pytest.approx(yaw)

"""The one scan type and valid-beam rule (localization/scan.py), shared by the simulator's
lidar, localization and the ROS health."""
from __future__ import annotations

import math

import numpy as np
import pytest

from localization.scan import Scan, beam_endpoints_base, valid_beams
from planning.geometry import Pose2D


def test_valid_beam_is_finite_and_in_range_min_inclusive_range_max_exclusive():
    r = np.array([0.1, 0.15, 1.0, 11.99, 12.0, 12.5, np.inf, -np.inf, np.nan])
    assert valid_beams(r, 0.15, 12.0).tolist() == [False, True, True, True, False, False,
                                                   False, False, False]


def test_scan_points_and_clearance_use_the_rule_and_the_sensor_pose():
    scan = Scan(np.array([1.0, 12.0, 0.1, 2.0]), angle_min=0.0, angle_increment=math.pi / 2,
                sensor_pose=Pose2D(0.5, 0.0, 0.0))
    assert scan.valid().tolist() == [True, False, False, True]
    pts = scan.points_base()
    assert np.allclose(pts, [[1.5, 0.0], [0.5, -2.0]])
    assert np.array_equal(pts, beam_endpoints_base(scan)[0])
    assert scan.clearance() == 1.0
    empty = Scan(np.full(3, np.inf), angle_min=0.0, angle_increment=0.1)
    assert empty.clearance() == math.inf and empty.points_base().shape == (0, 2)


def test_free_distances_per_heading_of_a_robot_wide_strip():
    from localization.scan import free_distances

    # a wall 2 m ahead (x = 2), a post 1 m to the left but 0.5 m aside of the +y strip's axis
    wall = np.column_stack([np.full(41, 2.0), np.linspace(-2.0, 2.0, 41)])
    post = np.array([[0.5, 1.0]])
    free = free_distances(np.vstack([wall, post]), half_width=0.3, range_max=12.0, n_headings=4)
    assert free[0] == pytest.approx(2.0)          # ahead: the wall
    assert free[1] == pytest.approx(12.0)         # left: the post is 0.5 m aside, outside the strip
    assert free[2] == pytest.approx(12.0)         # behind: nothing, free to range_max
    assert free[3] == pytest.approx(12.0)
    free = free_distances(np.vstack([wall, post]), half_width=0.6, range_max=12.0, n_headings=4)
    assert free[1] == pytest.approx(1.0)          # a wider strip meets the post
    assert free_distances(np.empty((0, 2)), 0.3, 8.0, n_headings=3) == (8.0, 8.0, 8.0)


def test_scan_summary_works_out_free_distances_only_when_asked_and_once():
    from behaviours.robot import ScanSummary

    calls = []

    def hits():
        calls.append(1)
        return np.array([[2.0, 0.0]])

    summary = ScanSummary(1.0, 0.0, hits=hits, range_max=8.0, strip_half_width_m=0.3)
    assert calls == []
    free = summary.free_distances()
    assert len(free) == 16 and free[0] == pytest.approx(2.0) and free[8] == pytest.approx(8.0)
    assert summary.free_distances() == free and calls == [1]
    assert ScanSummary(1.0).free_distances() == ()
    assert ScanSummary(1.0, free_m=(1.0, 2.0)).free_distances() == (1.0, 2.0)

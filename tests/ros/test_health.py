"""Localization health on the robot (mission/ros/health.py): the localization package's
scan-against-map health at the estimate, fed from /scan and /map views (no ROS needed)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mission.ros.constraints import GridView
from mission.ros.health import ScanView, covariance_only, scan_map_available
from planning.geometry import Pose2D

needs_localization = pytest.mark.skipif(not scan_map_available(),
                                        reason="localization/health.py not on this branch yet")


def box_room() -> GridView:
    """A 6 x 6 m room, 0.05 m cells, walls 1 cell thick, origin (0, 0)."""
    n = 120
    data = np.zeros((n, n), dtype=np.int16)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return GridView.from_data(data.reshape(-1).tolist(), n, n, 0.05, (0.0, 0.0))


def scan_at(pose: Pose2D, room_size: float = 6.0, n: int = 180, stamp: float = 0.0) -> ScanView:
    """Exact ranges from ``pose`` to the walls of the box room (lidar at the robot centre)."""
    a = -math.pi + 2 * math.pi * np.arange(n) / n
    ang = a + pose.yaw
    c, s = np.cos(ang), np.sin(ang)
    lo, hi = 0.05, room_size - 0.05
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 0, (hi - pose.x) / c, np.where(c < 0, (lo - pose.x) / c, np.inf))
        ty = np.where(s > 0, (hi - pose.y) / s, np.where(s < 0, (lo - pose.y) / s, np.inf))
    return ScanView(np.minimum(tx, ty), -math.pi, 2 * math.pi / n, 0.15, 12.0, Pose2D(0, 0, 0), stamp)


def test_covariance_only():
    assert covariance_only(None) == (1.0, True)
    cov = np.zeros((6, 6))
    cov[0, 0] = cov[1, 1] = 0.4 ** 2
    h, ok = covariance_only(cov)
    assert h == pytest.approx(0.2) and not ok


@needs_localization
def test_scan_matching_the_map_is_healthy_and_a_kidnap_is_not():
    from mission.ros.health import ScanMapHealth

    grid = box_room()
    true = Pose2D(2.0, 2.5, 0.3)
    health = ScanMapHealth()
    for k in range(10):
        h, ok = health(true, None, scan_at(true, stamp=0.1 * k), grid)
    assert ok and h > 0.8
    # silent kidnap: the robot is elsewhere, the estimate still says `true`
    moved = Pose2D(4.3, 1.2, 2.0)
    for k in range(10, 40):
        h, ok = health(true, None, scan_at(moved, stamp=0.1 * k), grid)
    assert not ok and h < 0.5


@needs_localization
def test_without_map_or_scan_falls_back_to_the_covariance():
    from mission.ros.health import ScanMapHealth

    health = ScanMapHealth()
    assert health(Pose2D(1, 1, 0), None, None, box_room()) == (1.0, True)
    assert health(Pose2D(1, 1, 0), None, scan_at(Pose2D(1, 1, 0)), None) == (1.0, True)


@needs_localization
def test_health_uses_the_estimate_at_the_scan_stamp():
    from mission.ros.health import ScanMapHealth

    grid = box_room()
    then = Pose2D(2.0, 2.5, 0.3)
    now = Pose2D(2.0, 2.5, 1.3)       # turned since the scan was taken
    health = ScanMapHealth()
    for k in range(10):
        scan = dataclasses.replace(scan_at(then, stamp=0.1 * k), pose=then)
        h, ok = health(now, None, scan, grid)
    assert ok and h > 0.8

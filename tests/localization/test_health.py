"""Localization health: scan/map agreement at the estimate, spread, smoothing, silent kidnap."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import Drive, asymmetric_room, lidar_pose
from localization.field import DistanceField
from localization.health import (HEALTH_THRESHOLD, HealthMonitor, HealthParams, health_of_estimate, health_value,
                                 scan_match_fraction, spread_from_cov, spread_quality)
from localization.mcl import MonteCarloLocalization
from localization.raycast import simulate_scan
from localization.scan import Scan
from planning.geometry import Pose2D


@pytest.fixture(scope="module")
def room():
    grid = asymmetric_room()
    return grid, DistanceField(grid)


def test_match_fraction_high_at_truth_low_elsewhere(room):
    _, field = room
    rng = np.random.default_rng(1)
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, lidar_pose(), noise_std=0.03, rng=rng)
    frac, n = scan_match_fraction(field, truth, scan)
    assert frac > 0.95 and n > 100
    for wrong in (Pose2D(5.5, 1.2, -2.5), Pose2D(1.0, 2.0, 1.3), Pose2D(2.0, 2.6, 0.3)):
        assert scan_match_fraction(field, wrong, scan)[0] < 0.5


def test_beams_ending_short_of_the_map_do_not_count_against_it(room):
    # people round the robot block a third of the scan: at the true pose the beams that end
    # on them are consistent with the map (something unmapped in front of a wall), at a wrong
    # pose the beams that run through mapped walls still pull the match down
    grid, field = room
    from tests.localization.loc_helpers import StubGrid, _box
    occ = grid.occupied.copy()
    for x0, y0 in ((1.6, 2.0), (0.9, 2.9), (0.3, 1.4), (1.3, 1.1)):   # four people, 0.4 m wide
        _box(occ, grid.resolution, grid.origin, x0, y0, x0 + 0.4, y0 + 0.4)
    crowded = DistanceField(StubGrid(occ, grid.resolution, grid.origin, unknown=grid.unknown))
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(crowded, truth, lidar_pose(), noise_std=0.03, rng=np.random.default_rng(2))
    old, n_all = scan_match_fraction(field, truth, scan, short_beams_neutral=False)
    frac, n = scan_match_fraction(field, truth, scan)
    assert old < 0.75 and n < 0.8 * n_all          # the people hide a good share of the walls
    assert frac > 0.95
    assert health_value(field, truth, scan) > 0.9
    # fewer informative beams narrow the margin (documented in localization/health.py)
    for wrong in (Pose2D(5.5, 1.2, -2.5), Pose2D(1.0, 2.0, 1.3), Pose2D(2.0, 2.6, 0.3)):
        assert scan_match_fraction(field, wrong, scan)[0] < 0.6
    # a long stretch of short beams is not a person: a wall where the map has none counts
    wall = grid.occupied.copy()
    _box(wall, grid.resolution, grid.origin, 2.9, -0.6, 3.0, 3.2)     # a 3.8 m partition
    walled = DistanceField(StubGrid(wall, grid.resolution, grid.origin, unknown=grid.unknown))
    scan = simulate_scan(walled, truth, lidar_pose(), noise_std=0.03, rng=np.random.default_rng(2))
    assert scan_match_fraction(field, truth, scan, max_occluder_m=1e9)[0] == 1.0
    frac, n = scan_match_fraction(field, truth, scan)
    assert frac < 0.9 and frac <= scan_match_fraction(field, truth, scan, short_beams_neutral=False)[0] + 0.05


def test_match_fraction_ignores_max_range_and_invalid_beams(room):
    _, field = room
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, lidar_pose())
    ranges = scan.ranges.copy()
    ranges[::3] = scan.range_max        # max-range readings
    ranges[1::7] = np.nan
    blurred = Scan(ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
                   scan.sensor_pose)
    frac, n = scan_match_fraction(field, truth, blurred)
    assert frac > 0.95 and n < 180
    empty = Scan(np.full(360, np.inf), scan.angle_min, scan.angle_increment)
    frac, n = scan_match_fraction(field, truth, empty)
    assert n == 0 and math.isnan(frac)
    assert health_value(field, truth, empty) is None


def test_spread_lowers_health(room):
    _, field = room
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, lidar_pose())
    tight = health_value(field, truth, scan, cov=np.diag([0.01 ** 2, 0.01 ** 2, 0.01 ** 2]))
    wide = health_value(field, truth, scan, cov=np.diag([1.5 ** 2, 1.5 ** 2, 0.8 ** 2]))
    assert tight > 0.95
    assert wide < HEALTH_THRESHOLD
    assert spread_from_cov(np.array([[0.04, 0, 0], [0, 0.01, 0], [0, 0, 0.09]])) == pytest.approx((0.2, 0.3))
    assert spread_quality(0.0, 0.0) == 1.0
    assert spread_quality(0.3, 0.0) < spread_quality(0.1, 0.0)


def test_monitor_window_threshold_and_hysteresis():
    mon = HealthMonitor(HealthParams(window_s=1.0, threshold=0.5, hysteresis=0.1))
    t = 0.0
    for _ in range(10):
        assert mon.update(t, 0.9)
        t += 0.2
    # a single bad scan does not flip the verdict
    assert mon.update(t, 0.0)
    t += 0.2
    for _ in range(3):
        mon.update(t, 0.9)
        t += 0.2
    assert mon.localized
    for _ in range(5):
        mon.update(t, 0.2)
        t += 0.2
    assert not mon.localized and mon.changed_at is not None
    # 0.55 is above the threshold but below threshold + hysteresis: still lost
    for _ in range(10):
        mon.update(t, 0.55)
        t += 0.2
    assert not mon.localized
    for _ in range(10):
        mon.update(t, 0.65)
        t += 0.2
    assert mon.localized
    # no information keeps the verdict
    for _ in range(20):
        assert mon.update(t, None)
        t += 0.2


def test_silent_kidnap_is_detected_within_two_seconds(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=3, distance_field=field)
    drive = Drive(field, Pose2D(0.5, 0.5, 0.0), np.random.default_rng(4))
    mcl.init_pose(drive.truth, 0.1, 0.05)
    mon = HealthMonitor()
    lost_at = None
    kidnap_t = 8.0
    while drive.t < 14.0:
        scan = drive.scan()
        mcl.update(drive.odom, scan)
        est = mcl.pose_at(drive.odom)
        e = mcl.estimate
        h = health_of_estimate(field, e, est, scan)
        ok = mon.update(drive.t, h)
        if drive.t < kidnap_t - 1e-9:
            assert ok, f"reported lost at {drive.t:.1f} s while tracking"
        elif lost_at is None and not ok:
            lost_at = drive.t
        if abs(drive.t - kidnap_t) < 1e-9:
            drive.truth = Pose2D(5.5, 1.2, 2.0)  # silent: no flag, the filter is not told
        drive.step()
    assert lost_at is not None
    assert lost_at - kidnap_t <= 2.0


def test_health_does_not_need_the_filter(room):
    """The robot path: a pose + covariance from AMCL, the scan and the map only."""
    _, field = room
    truth = Pose2D(3.0, 0.5, 2.0)
    scan = simulate_scan(field, truth, lidar_pose(), noise_std=0.03, rng=np.random.default_rng(5))
    amcl_cov = np.diag([0.05 ** 2, 0.05 ** 2, 0.03 ** 2])   # confidently small
    assert health_value(field, truth, scan, cov=amcl_cov) > 0.9
    kidnapped_estimate = Pose2D(1.0, 2.0, 0.3)
    assert health_value(field, kidnapped_estimate, scan, cov=amcl_cov) < HEALTH_THRESHOLD

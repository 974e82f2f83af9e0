"""Global scan matcher and ray caster."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import StubGrid, asymmetric_room, lidar_pose, load_diem_or_skip, pose_error
from localization.errors import LocalizationError
from localization.field import DistanceField
from localization.raycast import cast_rays, simulate_scan
from localization.scan import Scan
from localization.scanmatch import GlobalMatcher, MatcherParams, _pool_max
from planning.geometry import Pose2D


def test_ray_caster_hits_a_wall_at_the_right_range():
    occ = np.zeros((40, 100), dtype=bool)
    occ[:, 80] = True  # wall face at x = 4.00 m
    field = DistanceField(StubGrid(occ, 0.05, (0.0, 0.0)))
    origin = Pose2D(1.0, 1.0, 0.0)
    r = cast_rays(field, origin, np.array([0.0, math.radians(15.0), math.pi]), range_max=12.0)
    assert r[0] == pytest.approx(3.0, abs=0.002)
    assert r[1] == pytest.approx(3.0 / math.cos(math.radians(15.0)), abs=0.01)
    assert math.isinf(r[2])  # leaves the map: no return
    short = cast_rays(field, origin, np.array([0.0]), range_max=2.0)
    assert math.isinf(short[0])


def test_a_reach_per_ray_gives_the_same_hits_and_no_hit_beyond_it():
    field = DistanceField(asymmetric_room())
    origin = Pose2D(1.5, 1.2, 0.3)
    angles = np.linspace(-math.pi, math.pi, 90, endpoint=False)
    full = cast_rays(field, origin, angles, range_max=12.0)
    reach = np.where(np.arange(90) % 2 == 0, full + 0.2, np.maximum(full - 0.2, 0.1))
    reach[~np.isfinite(reach)] = 12.0
    short = cast_rays(field, origin, angles, range_max=reach)
    within = np.isfinite(full) & (full <= reach)
    assert within.sum() >= 40 and (short[within] == full[within]).all()  # bit for bit
    assert np.isinf(short[~within]).all()


def test_simulated_scan_uses_the_lidar_mount():
    occ = np.zeros((40, 100), dtype=bool)
    occ[:, 80] = True
    field = DistanceField(StubGrid(occ, 0.05, (0.0, 0.0)))
    scan = simulate_scan(field, Pose2D(1.0, 1.0, 0.0), Pose2D(0.0, 0.0, math.pi / 2), n_beams=360)
    # the lidar is yawed +90 deg: the wall straight ahead of the robot is at lidar angle -90 deg
    i = int(np.argmin(np.abs(scan.angles + math.pi / 2)))
    assert scan.ranges[i] == pytest.approx(3.0, abs=0.002)
    with pytest.raises(ValueError):
        simulate_scan(field, Pose2D(1.0, 1.0, 0.0), noise_std=0.01)  # noise needs an rng


def test_pool_max_bounds_every_cell_of_the_block():
    rng = np.random.default_rng(0)
    a = rng.random((16, 16))
    p1 = _pool_max(a, 1)
    p2 = _pool_max(p1, 2)
    assert p2[3, 5] == pytest.approx(a[3:7, 5:9].max())
    assert p1[15, 15] == a[15, 15]


@pytest.mark.parametrize("truth", [Pose2D(1.0, 2.0, 0.3), Pose2D(5.5, 1.2, -2.5), Pose2D(0.2, -0.2, 2.9),
                                   Pose2D(3.3, 0.3, -1.0)])
def test_matcher_finds_the_true_pose_first(truth):
    field = DistanceField(asymmetric_room())
    matcher = GlobalMatcher(field)
    scan = simulate_scan(field, truth, lidar_pose(), noise_std=0.03, rng=np.random.default_rng(1))
    hyps = matcher.match(scan)
    assert hyps, "no hypothesis"
    d, a = pose_error(hyps[0].pose, truth)
    assert d < 0.12 and a < math.radians(3)
    assert all(hyps[i].score >= hyps[i + 1].score for i in range(len(hyps) - 1))


def test_matcher_returns_nothing_for_an_empty_scan():
    field = DistanceField(asymmetric_room())
    scan = Scan(np.full(360, np.inf), -math.pi, 2 * math.pi / 360)
    assert GlobalMatcher(field).match(scan) == []
    with pytest.raises(LocalizationError):
        GlobalMatcher(field, MatcherParams(top_level=9))


def test_score_at_a_pose_is_the_matchers_own_score_there():
    field = DistanceField(asymmetric_room())
    matcher = GlobalMatcher(field)
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, lidar_pose(), noise_std=0.03, rng=np.random.default_rng(1))
    hyps = matcher.match(scan)
    for h in hyps[:3]:
        assert matcher.score_at(scan, h.pose) == pytest.approx(h.score, abs=1e-6)
    wrong = Pose2D(truth.x + 1.5, truth.y - 0.5, truth.yaw + 1.0)
    assert matcher.score_at(scan, wrong) < 0.6 * hyps[0].score
    assert matcher.score_at(scan, Pose2D(-50.0, 0.0, 0.0)) is None  # off the map
    empty = Scan(np.full(360, np.inf), -math.pi, 2 * math.pi / 360)
    assert matcher.score_at(empty, truth) is None


def test_matcher_on_the_diem_map():
    grid = load_diem_or_skip()
    field = DistanceField(grid)
    matcher = GlobalMatcher(field)
    rng = np.random.default_rng(2)
    # the seed's start pose and two poses in corridors
    for truth in (Pose2D(-19.5, 0.0, math.pi / 2), Pose2D(11.8, -9.81, math.pi / 2), Pose2D(-5.0, -1.2, 0.0)):
        if not field.is_free(np.array([truth.x]), np.array([truth.y]))[0]:
            pytest.fail(f"test pose {truth} is not free on the map")
        scan = simulate_scan(field, truth, lidar_pose(), noise_std=0.03, rng=rng)
        hyps = matcher.match(scan)
        ok = [pose_error(h.pose, truth) for h in hyps[:3]]
        assert any(d < 0.2 and a < math.radians(5) for d, a in ok), (truth, hyps[:3])

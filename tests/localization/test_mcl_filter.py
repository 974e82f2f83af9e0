"""The particle filter end to end on small synthetic maps: global convergence, tracking,
update thresholds, recovery particles, determinism and bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import Drive, asymmetric_room, lidar_pose, pose_error
from localization.errors import LocalizationError
from localization.field import DistanceField
from localization.mcl import MclParams, MonteCarloLocalization
from localization.raycast import simulate_scan
from localization.scan import Scan
from localization.se2 import compose
from planning.geometry import Pose2D


@pytest.fixture(scope="module")
def room():
    grid = asymmetric_room()
    return grid, DistanceField(grid)


def _run(mcl, drive, steps):
    errs = []
    for _ in range(steps):
        mcl.update(drive.odom, drive.scan())
        est = mcl.pose_at(drive.odom)
        errs.append(pose_error(est, drive.truth))
        drive.step()
    return errs


@pytest.mark.parametrize("start", [Pose2D(1.0, 2.0, 0.3), Pose2D(5.5, 1.2, -2.5), Pose2D(0.0, 0.0, 1.6)])
def test_converges_from_global_initialization(room, start):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=11, distance_field=field)
    drive = Drive(field, start, np.random.default_rng(12))
    mcl.init_global()
    assert mcl.in_global_phase
    errs = _run(mcl, drive, 60)  # 12 s, about 3 m of driving
    assert not mcl.in_global_phase  # one mode holds the weight: back to the seed's model
    final = errs[-10:]
    assert max(d for d, _ in final) < 0.15
    assert max(a for _, a in final) < math.radians(5)
    assert mcl.estimate.cluster_weight > 0.8


def test_uniform_global_initialization_converges_with_many_particles(room):
    grid, field = room
    params = MclParams(global_method="uniform", global_particles=30000)
    mcl = MonteCarloLocalization(grid, params, rng=13, distance_field=field)
    drive = Drive(field, Pose2D(1.0, 2.0, 0.3), np.random.default_rng(14))
    mcl.init_global()
    assert mcl.n_particles == 30000
    errs = _run(mcl, drive, 120)
    assert mcl.n_particles <= params.max_particles
    d, a = errs[-1]
    assert d < 0.2 and a < math.radians(8)


def test_tracks_from_initial_pose_with_small_error(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=15, distance_field=field)
    start = Pose2D(0.5, 0.5, 0.0)
    drive = Drive(field, start, np.random.default_rng(16))
    mcl.init_pose(Pose2D(0.7, 0.4, 0.1), std_xy=0.3, std_yaw=0.15)
    errs = _run(mcl, drive, 100)
    tail = np.array(errs[30:])
    assert np.sqrt(np.mean(tail[:, 0] ** 2)) < 0.08
    assert np.sqrt(np.mean(tail[:, 1] ** 2)) < math.radians(3)


def test_init_pose_samples_the_given_gaussian(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=17, distance_field=field)
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.01]])
    mcl.init_pose(Pose2D(2.0, 1.0, 0.5), cov=cov)
    assert mcl.n_particles == mcl.params.max_particles
    assert mcl.x.mean() == pytest.approx(2.0, abs=0.02)
    assert mcl.y.mean() == pytest.approx(1.0, abs=0.02)
    assert np.cov(np.stack([mcl.x, mcl.y, mcl.yaw])) == pytest.approx(cov, abs=0.01)
    with pytest.raises(LocalizationError):
        mcl.init_pose(Pose2D(2.0, 1.0, 0.5), cov=-np.eye(3))
    with pytest.raises(LocalizationError):
        mcl.init_pose(Pose2D(float("nan"), 1.0, 0.5))


def test_filter_updates_only_past_the_motion_thresholds(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=18, distance_field=field)
    truth = Pose2D(1.0, 1.0, 0.0)
    scan = simulate_scan(field, truth, lidar_pose())
    mcl.init_pose(truth, 0.1, 0.05)
    assert mcl.update(Pose2D(0, 0, 0), scan)              # forced by the initialization
    assert not mcl.update(Pose2D(0.1, 0.0, 0.0), scan)    # 0.1 m < update_min_d
    assert not mcl.update(Pose2D(0.2, 0.1, 0.1), scan)    # 0.22 m, 0.1 rad
    assert mcl.update(Pose2D(0.26, 0.0, 0.0), scan)       # 0.26 m >= 0.25
    assert mcl.update(Pose2D(0.26, 0.0, 0.21), scan)      # 0.21 rad >= 0.2
    assert mcl.n_updates == 3


def test_pose_between_updates_follows_odometry(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=19, distance_field=field)
    truth = Pose2D(1.0, 1.0, 0.5)
    mcl.init_pose(truth, 0.05, 0.02)
    odom0 = Pose2D(3.0, -2.0, 1.0)
    mcl.update(odom0, simulate_scan(field, truth, lidar_pose()))
    est0 = mcl.pose_at(odom0)
    move = Pose2D(0.1, 0.0, 0.05)
    est1 = mcl.pose_at(compose(odom0, move))
    expected = compose(est0, move)
    assert (est1.x, est1.y, est1.yaw) == pytest.approx((expected.x, expected.y, expected.yaw), abs=1e-9)


def test_same_seed_same_particles(room):
    grid, field = room
    runs = []
    for _ in range(2):
        mcl = MonteCarloLocalization(grid, rng=np.random.default_rng(20), distance_field=field)
        drive = Drive(field, Pose2D(1.0, 2.0, 0.3), np.random.default_rng(21))
        mcl.init_global()
        _run(mcl, drive, 25)
        runs.append(mcl.particles())
    assert np.array_equal(runs[0], runs[1])


def test_recovery_particles_after_a_silent_kidnap(room):
    """AMCL's augmented MCL: a drop of the short-term mean likelihood injects uniform particles.

    Whether those few random particles then win is luck (AMCL's recovery is weak; the tree's
    relocalize branch uses a scan-matched global initialization instead), so this pins the
    mechanism: injection happens, only after the kidnap, and lands on free cells."""
    grid, field = room
    params = MclParams(recovery_alpha_slow=0.001, recovery_alpha_fast=0.1)
    mcl = MonteCarloLocalization(grid, params, rng=22, distance_field=field)
    drive = Drive(field, Pose2D(0.5, 0.5, 0.0), np.random.default_rng(23))
    mcl.init_pose(drive.truth, 0.1, 0.05)
    _run(mcl, drive, 30)
    # AMCL resets w_slow = w_fast = 0 after each injection and re-seeds both from the next
    # update's mean likelihood: a kidnap right after a reset goes unnoticed. Kidnap after an
    # update that kept its averages.
    while not (mcl.update(drive.odom, drive.scan()) and mcl.w_slow > 0.0):
        drive.step()
    drive.step()
    w_before = mcl.w_slow
    drive.truth = Pose2D(5.5, 1.2, 2.0)  # moved without telling the filter
    injected = 0
    for _ in range(10):
        if mcl.update(drive.odom, drive.scan()) and mcl.last_injected:
            injected += mcl.last_injected
            break
        drive.step()
    assert injected > 0
    assert injected < params.max_particles // 2
    assert field.is_free(mcl.x, mcl.y).mean() > 0.95
    assert w_before > 0.0 and mcl.w_slow == 0.0  # averages reset after the injection, as AMCL


def test_no_recovery_with_the_seed_alphas(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=24, distance_field=field)
    drive = Drive(field, Pose2D(0.5, 0.5, 0.0), np.random.default_rng(25))
    mcl.init_pose(drive.truth, 0.1, 0.05)
    _run(mcl, drive, 20)
    drive.truth = Pose2D(5.5, 1.2, 2.0)
    total = 0
    for _ in range(20):
        mcl.update(drive.odom, drive.scan())
        total += mcl.last_injected
        drive.step()
    assert total == 0


def test_bad_input_is_counted_not_raised(room):
    grid, field = room
    mcl = MonteCarloLocalization(grid, rng=26, distance_field=field)
    truth = Pose2D(1.0, 1.0, 0.0)
    scan = simulate_scan(field, truth, lidar_pose())
    assert not mcl.update(Pose2D(0, 0, 0), scan)  # not initialised yet: nothing to do
    mcl.init_pose(truth, 0.1, 0.05)
    assert not mcl.update(Pose2D(float("nan"), 0, 0), scan)

    class BrokenScan:
        ranges = np.zeros(1)
        angle_min, angle_increment, range_min, range_max = 0.0, 0.1, 0.1, 10.0

    assert not mcl.update(Pose2D(0, 0, 0), BrokenScan())
    assert mcl.rejected_inputs == 2
    assert mcl.update(Pose2D(0, 0, 0), scan)


def test_scan_rejects_inconsistent_fields():
    with pytest.raises(LocalizationError) as err:
        Scan(np.ones(10), angle_min=0.0, angle_increment=0.1, range_min=5.0, range_max=1.0)
    assert "range_max" in err.value.one_line()
    with pytest.raises(LocalizationError):
        Scan(np.ones(10), angle_min=float("nan"), angle_increment=0.1)
    with pytest.raises(LocalizationError):
        Scan(np.ones((2, 5)), angle_min=0.0, angle_increment=0.1)

"""MCL building blocks: motion model moments, likelihood field, resampling, KLD bounds."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import StubGrid, asymmetric_room
from localization.errors import LocalizationError
from localization.field import DistanceField
from localization.mcl import (LikelihoodTable, MclParams, MonteCarloLocalization, angle_diff,
                              kld_limit, kld_sample_count, sample_motion_model_odometry,
                              systematic_resample)
from localization.scan import Scan
from planning.geometry import Pose2D


def _implied_deltas(x0, y0, t0, x, y, t):
    """Recover (rot1, trans, rot2) of each sampled particle move (forward motion)."""
    dx, dy = x - x0, y - y0
    trans = np.hypot(dx, dy)
    rot1 = angle_diff(np.arctan2(dy, dx), t0)
    rot2 = angle_diff(angle_diff(t, t0), rot1)
    return rot1, trans, rot2


# small alphas keep trans_hat > 0, so (rot1, trans, rot2) can be read back from the poses
@pytest.mark.parametrize("alphas", [(0.02, 0.02, 0.02, 0.02), (0.01, 0.04, 0.02, 0.03)])
def test_motion_model_moments_match_amcl_formulas(alphas):
    a1, a2, a3, a4 = alphas
    n = 200_000
    rng = np.random.default_rng(1)
    yaw0 = 0.7
    old, new = Pose2D(1.0, 2.0, 0.3), Pose2D(1.3, 2.2, 0.6)
    x0, y0, t0 = np.zeros(n), np.zeros(n), np.full(n, yaw0)
    x, y, t = sample_motion_model_odometry(x0, y0, t0, old, new, alphas, rng)
    trans = math.hypot(0.3, 0.2)
    rot1 = math.atan2(0.2, 0.3) - 0.3
    rot2 = 0.3 - rot1
    r1, tr, r2 = _implied_deltas(0.0, 0.0, yaw0, x, y, t)
    var_r1 = a1 * rot1 ** 2 + a2 * trans ** 2
    var_tr = a3 * trans ** 2 + a4 * rot1 ** 2 + a4 * rot2 ** 2
    var_r2 = a1 * rot2 ** 2 + a2 * trans ** 2
    for got, mean, var in ((r1, rot1, var_r1), (tr, trans, var_tr), (r2, rot2, var_r2)):
        assert abs(got.mean() - mean) < 4 * math.sqrt(var / n) + 1e-4
        assert got.var() == pytest.approx(var, rel=0.03)


def test_motion_model_backward_motion_uses_small_rotation_noise():
    # driving straight backwards: rot1 = pi, but the noise must treat it as 0 rotation (AMCL)
    n = 100_000
    rng = np.random.default_rng(2)
    x, y, t = sample_motion_model_odometry(np.zeros(n), np.zeros(n), np.zeros(n),
                                           Pose2D(0, 0, 0), Pose2D(-0.3, 0.0, 0.0), (0.2, 0.2, 0.2, 0.2), rng)
    assert abs(x.mean() + 0.3) < 0.005
    # heading noise: rot1 and rot2 each with variance a2 * trans^2 only
    assert np.var(angle_diff(t, 0.0)) == pytest.approx(2 * 0.2 * 0.09, rel=0.05)


def test_motion_model_back_and_forth_with_a_turn_keeps_the_heading_noise_of_the_turn():
    # forward then back a little while turning 0.24 rad: net 2.4 cm sideways, which AMCL's
    # decomposition reads as rot1 ~ +81 deg, rot2 ~ -96 deg (an evasion in the person bench)
    n = 100_000
    old, new = Pose2D(6.37, 12.86, -0.14), Pose2D(6.3736, 12.8837, -0.38)
    alphas = (0.2, 0.2, 0.2, 0.2)
    zeros = np.zeros(n)
    _, _, t_amcl = sample_motion_model_odometry(zeros, zeros, zeros, old, new, alphas,
                                                np.random.default_rng(4))
    x, y, t = sample_motion_model_odometry(zeros, zeros, zeros, old, new, alphas,
                                           np.random.default_rng(4), rot_noise_cap=0.2)
    dyaw = -0.24
    assert np.std(angle_diff(t_amcl, dyaw)) > math.radians(40)  # AMCL: the cloud's heading explodes
    spread = np.std(angle_diff(t, dyaw))
    assert spread < math.radians(10)  # capped at the 0.24 rad turn: sqrt(2 * 0.2) * 0.24 rad
    assert spread == pytest.approx(math.sqrt(2 * 0.2 * 0.24 ** 2 + 2 * 0.2 * 0.024 ** 2), rel=0.05)
    assert abs(np.mean(angle_diff(t, dyaw))) < 0.01  # the mean motion is AMCL's
    # a plain forward move is untouched by the cap
    fwd_old, fwd_new = Pose2D(0, 0, 0), Pose2D(0.25, 0.02, 0.1)
    a = sample_motion_model_odometry(zeros, zeros, zeros, fwd_old, fwd_new, alphas, np.random.default_rng(5))
    b = sample_motion_model_odometry(zeros, zeros, zeros, fwd_old, fwd_new, alphas, np.random.default_rng(5),
                                     rot_noise_cap=0.2)
    assert all(np.array_equal(u, v) for u, v in zip(a, b))


def test_motion_model_no_motion_no_spread():
    rng = np.random.default_rng(3)
    x, y, t = sample_motion_model_odometry(np.ones(10), np.ones(10), np.zeros(10),
                                           Pose2D(0, 0, 0), Pose2D(0, 0, 0), (0.2, 0.2, 0.2, 0.2), rng)
    assert np.allclose(x, 1) and np.allclose(y, 1) and np.allclose(t, 0)


def _wall_grid():
    occ = np.zeros((40, 60), dtype=bool)
    occ[:, 50] = True  # a vertical wall at ix = 50 -> x in [2.50, 2.55)
    return StubGrid(occ, 0.05, (0.0, 0.0))


def test_distance_field_values_and_cap():
    f = DistanceField(_wall_grid(), max_dist=2.0)
    # cell centre at ix = 40 is 10 cells from the wall cell centre
    x = 0.05 * 40 + 0.025
    assert f.distance(np.array([x]), np.array([1.0]))[0] == pytest.approx(0.5, abs=1e-6)
    assert f.distance(np.array([0.025]), np.array([1.0]))[0] == pytest.approx(2.0)  # 50 cells, capped
    assert f.distance(np.array([-5.0]), np.array([1.0]))[0] == pytest.approx(2.0)   # outside the map


def test_likelihood_field_values_follow_amcl_formula():
    p = MclParams()
    f = DistanceField(_wall_grid(), p.laser_likelihood_max_dist)
    tab = LikelihoodTable(f, p.z_hit, p.z_rand, p.sigma_hit, range_max=12.0)

    def pz3(d):
        return (p.z_hit * math.exp(-d * d / (2 * p.sigma_hit ** 2)) + p.z_rand / 12.0) ** 3

    # particle at cell centre ix=20, beams ending at ix = 50 (on the wall), 45 and off the map
    px, py = 20 * 0.05 + 0.025, 1.0 + 0.025
    pts = np.array([[30 * 0.05, 0.0], [25 * 0.05, 0.0], [-3.0, 0.0]])
    lik = tab.beam_likelihood(np.array([px]), np.array([py]), np.array([0.0]), pts)[0]
    expected = 1.0 + pz3(0.0) + pz3(0.25) + pz3(2.0)
    assert lik == pytest.approx(expected, rel=1e-5)
    # rotating the particle by 180 degrees sends the first two beams away from the wall
    lik_back = tab.beam_likelihood(np.array([px]), np.array([py]), np.array([math.pi]), pts)[0]
    assert lik_back < lik


def test_scan_points_skip_invalid_and_max_range_beams():
    m = MonteCarloLocalization(asymmetric_room(), rng=0)
    ranges = np.array([1.0, np.nan, 12.0, 0.1, np.inf, 2.0, 11.99, -1.0])
    scan = Scan(ranges, angle_min=0.0, angle_increment=0.1, range_min=0.15, range_max=12.0)
    pts = m.scan_points(scan)
    got = np.hypot(pts[:, 0], pts[:, 1])
    assert np.allclose(got, [1.0, 2.0, 11.99])


def test_systematic_resample_matches_filterpy(monkeypatch):
    filterpy_resampling = pytest.importorskip("filterpy.monte_carlo.resampling")
    rng = np.random.default_rng(4)
    w = rng.random(300) ** 3
    w /= w.sum()
    u = 0.37
    monkeypatch.setattr(filterpy_resampling, "random", lambda *a: u)

    class FixedRng:
        def random(self):
            return u

    ours = systematic_resample(w, w.size, FixedRng())
    theirs = filterpy_resampling.systematic_resample(w)
    assert np.array_equal(ours, theirs)


def test_systematic_resample_counts_follow_weights():
    rng = np.random.default_rng(5)
    w = np.array([0.5, 0.25, 0.25, 0.0])
    idx = systematic_resample(w, 2000, rng)
    counts = np.bincount(idx, minlength=4)
    assert counts.tolist() == [1000, 500, 500, 0]
    with pytest.raises(LocalizationError):
        systematic_resample(np.zeros(3), 3, rng)


def test_resampling_keeps_weights_normalised_and_particles_from_the_set():
    grid = asymmetric_room()
    m = MonteCarloLocalization(grid, rng=6)
    m.init_pose(Pose2D(1.0, 1.0, 0.0), 0.3, 0.3)
    from localization.raycast import simulate_scan
    scan = simulate_scan(m.field, Pose2D(1.0, 1.0, 0.0))
    m._sensor_update(scan)
    assert m.w.sum() == pytest.approx(1.0)
    assert m.w.std() > 0.0
    before = set(zip(m.x.round(9), m.y.round(9)))
    m._resample()
    assert m.w.sum() == pytest.approx(1.0)
    assert np.allclose(m.w, 1.0 / m.n_particles)
    assert set(zip(m.x.round(9), m.y.round(9))) <= before


def test_kld_limit_formula_and_bounds():
    p = MclParams()
    assert kld_limit(1, p.pf_err, p.pf_z, 500, 2000) == 2000          # AMCL: one bin -> max
    assert kld_limit(2, p.pf_err, p.pf_z, 500, 2000) == 500           # 20 -> clamped to min
    # k = 100: (k-1)/(2 err) * (1 - 2/(9(k-1)) + sqrt(2/(9(k-1))) z)^3
    b = 2 / (9 * 99)
    assert kld_limit(100, p.pf_err, p.pf_z, 1, 10**6) == math.ceil(99 / 0.1 * (1 - b + math.sqrt(b) * 0.99) ** 3)
    ks = np.arange(1, 400)
    lim = kld_limit(ks, p.pf_err, p.pf_z, 500, 2000)
    assert lim.min() >= 500 and lim.max() <= 2000
    assert np.all(np.diff(lim[1:]) >= 0)


def test_kld_sample_count_tight_vs_spread_cloud():
    p = MclParams()
    rng = np.random.default_rng(7)
    n = 5000
    # tight cloud spread over a few bins
    tight = kld_sample_count(rng.normal(0.3, 0.1, n), rng.normal(0.3, 0.1, n), rng.normal(0.1, 0.05, n), p)
    assert tight == p.min_particles
    # a cloud over 20 m x 20 m and all headings
    wide = kld_sample_count(rng.uniform(0, 20, n), rng.uniform(0, 20, n), rng.uniform(-3.1, 3.1, n), p)
    assert wide == p.max_particles


def test_filter_particle_count_stays_within_kld_bounds():
    grid = asymmetric_room()
    m = MonteCarloLocalization(grid, rng=8)
    from localization.raycast import simulate_scan
    truth = Pose2D(1.0, 1.5, 0.0)
    m.init_pose(truth, 0.1, 0.05)
    m.update(Pose2D(0, 0, 0), simulate_scan(m.field, truth))
    assert m.params.min_particles <= m.n_particles <= 1000
    # uniform global init: far more particles for the first update, then KLD caps at max
    m.params.global_method = "uniform"
    m.params.global_phase_model = "amcl"   # AMCL's flat model leaves the cloud spread out
    m.init_global()
    assert m.n_particles == m.params.global_particles
    m.update(Pose2D(0, 0, 0), simulate_scan(m.field, truth))
    assert m.n_particles == m.params.max_particles
    # with the sharp global-phase model one scan of this room already concentrates it
    m.params.global_phase_model = "prob"
    m.init_global()
    m.update(Pose2D(0, 0, 0), simulate_scan(m.field, truth))
    assert m.params.min_particles <= m.n_particles < m.params.max_particles


def test_params_are_validated():
    with pytest.raises(LocalizationError) as err:
        MonteCarloLocalization(asymmetric_room(), MclParams(min_particles=3000))
    assert "min_particles" in err.value.one_line()
    with pytest.raises(LocalizationError):
        MonteCarloLocalization(asymmetric_room(), MclParams(sigma_hit=0.0))
    with pytest.raises(LocalizationError):
        MonteCarloLocalization(asymmetric_room(), MclParams(global_method="magic"))
    with pytest.raises(LocalizationError):
        MonteCarloLocalization(asymmetric_room(), MclParams(global_phase_model="beam"))
    with pytest.raises(LocalizationError):
        MonteCarloLocalization(asymmetric_room(), MclParams(global_phase_temperature=0.0))
    empty = StubGrid(np.ones((10, 10), dtype=bool))
    with pytest.raises(LocalizationError) as err:
        MonteCarloLocalization(empty)
    assert "free" in err.value.one_line()


def test_distance_field_lookups_match_the_cells_on_and_off_the_map():
    """The padded one-gather lookups (distance, is_free, occupied_at, lookup) read exactly
    the cell of to_cell, and the "outside" values for points off the map in every direction."""
    grid = asymmetric_room()
    f = DistanceField(grid, max_dist=2.0)
    rng = np.random.default_rng(5)
    x = rng.uniform(f.origin[0] - 3.0, f.origin[0] + f.width * f.resolution + 3.0, 4000)
    y = rng.uniform(f.origin[1] - 3.0, f.origin[1] + f.height * f.resolution + 3.0, 4000)
    x[:4], y[:4] = [-1e9, 1e9, 0.0, 0.0], [0.0, 0.0, -1e9, 1e9]
    ix, iy = f.to_cell(x, y)
    ok = f.inside(ix, iy)
    assert 0 < ok.sum() < ok.size
    want_d = np.full(x.shape, np.float32(2.0))
    want_d[ok] = f.dist[iy[ok], ix[ok]]
    want_occ = np.zeros(x.shape, dtype=bool)
    want_occ[ok] = f.occupied[iy[ok], ix[ok]]
    want_free = np.zeros(x.shape, dtype=bool)
    want_free[ok] = f.free[iy[ok], ix[ok]]
    d = f.distance(x, y)
    assert d.dtype == np.float32 and np.array_equal(d, want_d)
    assert np.array_equal(f.occupied_at(x, y), want_occ) and want_occ.any()
    assert np.array_equal(f.is_free(x, y), want_free) and want_free.any()
    ld, locc, lin = f.lookup(x, y)
    assert np.array_equal(ld, want_d) and np.array_equal(locc, want_occ) and np.array_equal(lin, ok)

"""Monte Carlo localization (MCL) with the model and parameters of nav2_amcl.

Owns the particle filter that estimates the pose of ``base_link`` in the ``map`` frame
(REP-105; metres, radians) from odometry (``odom`` frame poses of base_link) and 2D laser
scans, both stamped on the caller's clock. Deterministic: all randomness comes from one
explicitly seeded ``numpy.random.Generator``.

Models (as nav2_amcl, SPEC section 5; every value configurable in :class:`MclParams`; the
motion and sensor models, resampling and KLD sampling live in :mod:`localization.mcl_models`,
the filter and its parameters here):
  * motion: the differential ``sample_motion_model_odometry`` (rot1, trans, rot2 with noise
    alpha1..alpha4; backward motion handled as AMCL does); one deviation, ``rot_noise_cap``:
    the rotations that scale the noise are capped at the heading change (or 0.2 rad), where
    AMCL reads a short back-and-forth as two 90-degree turns;
  * sensor: the likelihood field (z_hit 0.5, z_rand 0.5, sigma_hit 0.2,
    laser_likelihood_max_dist 2.0, max_beams 60) with AMCL's combination
    ``p = 1 + sum(pz^3)``; the distance field is computed once (cv2.distanceTransform) and
    the per-cell ``pz^3`` is tabulated, so one update is a gather plus a sum;
  * filter updates only after ``update_min_d`` 0.25 m or ``update_min_a`` 0.2 rad of odometry
    (Euclidean distance; AMCL compares |dx| and |dy| separately) or when forced by an
    (re)initialization; resampling every ``resample_interval`` updates;
  * KLD-adaptive particle count (Fox 2003) between ``min_particles`` 500 and ``max_particles``
    2000 with ``pf_err`` 0.05, ``pf_z`` 0.99 (used as AMCL uses it) on a 0.5 m x 0.5 m x 10 deg
    histogram: the candidates of a systematic resampling are taken in random order until
    their count exceeds AMCL's ``pf_resample_limit(k)`` for the k bins they occupy;
  * recovery particles: ``w_slow``/``w_fast`` averages of the mean likelihood with
    ``recovery_alpha_slow``/``_fast`` (seed 0.0/0.0 = off; Nav2's usual 0.001/0.1); a
    fraction ``max(0, 1 - w_fast/w_slow)`` of the new set is drawn uniformly over free space,
    and the averages are reset after an injection (as Nav2's AMCL). The mean likelihood is
    taken over the normalised prior weights, so it does not depend on the particle count;
  * the estimate is AMCL's "best cluster": the mode around the heaviest histogram bin
    (particles within ``cluster_radius`` / ``cluster_yaw``), with its mean, covariance and
    share of the weight (what the health value uses); the whole cloud's spread is reported
    beside it.

Resampling: low-variance systematic resampling, the algorithm of
``filterpy.monte_carlo.systematic_resample``, implemented here with ``searchsorted`` because
filterpy's draws its offset from numpy's *global* RNG (the house forbids it: runs must be
reproducible from the explicit Generator), returns only as many indices as weights (KLD needs
up to ``max_particles`` from fewer) and walks a Python loop (0.5 ms at 2000 particles). The
tests check that both give identical indices for the same offset.

Global phase (``init_global``), the choice: a **global scan-matching search seeds the filter**
(:mod:`localization.scanmatch`, coarse-to-fine correlative search with branch-and-bound
precomputation grids). The first scan after ``init_global`` is matched over the whole map
(about 0.25 s on the 121 m x 39 m DIEM map); the filter is seeded with ``max_particles``
particles spread around the best distinct hypotheses (``seed_std_xy`` 0.2 m /
``seed_std_yaw`` 3 deg) plus ``seed_uniform_fraction`` (5 %) uniformly over free space. Until
one cluster holds ``global_phase_exit_weight`` (95 %) of the weight, the sensor update uses
the product form of the same likelihood field (AMCL's ``likelihood_field_prob``, tempered:
weights ~ prod(pz)^(1/T), T = 8), which separates competing hypotheses in a few updates where
the cubic sum needs tens of seconds; then the seed's model takes over. When the scan has too
few usable beams, or ``global_method="uniform"``, AMCL's uniform initialization over the free
cells is used with ``global_particles`` (many more than ``max_particles``) for the first
update; KLD then shrinks the set.

Estimate refinement (``refine_estimate``, on by default; :mod:`localization.refine`): the
flat AMCL model lets the cloud drift tens of centimetres along corridors, so the best mode
is refined by a Gauss-Newton scan-to-map match with up to 180 beams at every filter update
(the best mode's particles are moved by the correction, an improved proposal in the sense
of Grisetti et al. 2007) and, between filter updates, at every scan (map->odom is corrected).
Implausible refinements (few inliers, large residual or correction) are ignored, so it does
not hide a kidnap. With it the DIEM drive of ``benchmarks/bench_mcl.py --tracking`` tracks
to about 1 cm; without it (``refine_estimate=False``, pure AMCL) to about 0.3 m RMSE.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from localization.errors import LocalizationError
from localization.field import DistanceField
from localization.mcl_models import (LikelihoodTable, angle_diff, histogram_keys, kld_limit,  # noqa: F401
                                      kld_sample_count, sample_motion_model_odometry,
                                      systematic_resample)
from localization.scan import beam_endpoints_base, validate_scan
from localization.refine import PoseRefiner, RefineParams, RefineResult
from localization.scanmatch import GlobalMatcher, Hypothesis, MatcherParams
from localization.se2 import compose, inverse
from planning.geometry import Pose2D

log = logging.getLogger(__name__)

_TWO_PI = 2.0 * math.pi


@dataclass
class MclParams:
    """Filter settings; defaults are the seed's AMCL values (SPEC section 5)."""

    alpha1: float = 0.2   # rotation noise from rotation
    alpha2: float = 0.2   # rotation noise from translation
    alpha3: float = 0.2   # translation noise from translation
    alpha4: float = 0.2   # translation noise from rotation
    min_particles: int = 500
    max_particles: int = 2000
    pf_err: float = 0.05
    pf_z: float = 0.99
    bin_xy: float = 0.5                    # KLD / cluster histogram (m)
    bin_yaw: float = math.radians(10.0)    # (rad)
    z_hit: float = 0.5
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    laser_likelihood_max_dist: float = 2.0
    laser_max_range: float = -1.0          # <= 0: the scan's range_max (AMCL's default)
    max_beams: int = 60
    update_min_d: float = 0.25
    update_min_a: float = 0.2
    # motion noise: rot1/rot2 capped at max(|heading change|, this) (rad; 0 = AMCL, uncapped):
    # a short back-and-forth with a turn otherwise spreads the heading by tens of degrees
    rot_noise_cap: float = 0.2
    resample_interval: int = 1
    recovery_alpha_slow: float = 0.0
    recovery_alpha_fast: float = 0.0
    init_std_xy: float = 0.5               # AMCL initial_cov defaults (m, rad)
    init_std_yaw: float = math.pi / 12.0
    global_method: str = "scan_match"      # "scan_match" | "uniform"
    global_phase_model: str = "prob"       # sensor model until one mode holds the weight: "prob" | "amcl"
    global_phase_temperature: float = 8.0  # prob model: weights ~ prod(pz)^(1/T)
    global_phase_exit_weight: float = 0.95 # the global phase ends when the best cluster holds this
    global_particles: int = 20000          # uniform global init (first update only)
    seed_std_xy: float = 0.20              # spread around each scan-match hypothesis
    seed_std_yaw: float = math.radians(3.0)
    seed_uniform_fraction: float = 0.05
    cluster_radius: float = 1.0            # estimate: particles this close to the mode (m)
    cluster_yaw: float = math.radians(30.0)
    refine_estimate: bool = True           # refine the best mode with all beams (refine.py)
    refine_shift_particles: bool = True    # ... and move the cloud with the correction
    refine_every_scan: bool = True         # also correct map->odom at scans between filter updates
    matcher: MatcherParams = field(default_factory=MatcherParams)
    refine: RefineParams = field(default_factory=RefineParams)

    def validate(self) -> None:
        def bad(name: str, why: str) -> LocalizationError:
            return LocalizationError(f"{why}, got {getattr(self, name)!r}", file="mcl", field=name)

        for name in ("alpha1", "alpha2", "alpha3", "alpha4", "z_hit", "z_rand", "update_min_d",
                     "update_min_a", "rot_noise_cap", "recovery_alpha_slow", "recovery_alpha_fast",
                     "seed_uniform_fraction", "init_std_xy", "init_std_yaw"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise bad(name, "must be finite and >= 0")
        for name in ("sigma_hit", "laser_likelihood_max_dist", "pf_err", "pf_z", "bin_xy", "bin_yaw",
                     "seed_std_xy", "seed_std_yaw", "cluster_radius", "cluster_yaw"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise bad(name, "must be finite and > 0")
        if not 1 <= self.min_particles <= self.max_particles:
            raise bad("min_particles", "need 1 <= min_particles <= max_particles")
        if self.max_beams < 2:
            raise bad("max_beams", "must be >= 2")
        if self.resample_interval < 1:
            raise bad("resample_interval", "must be >= 1")
        if self.seed_uniform_fraction > 1.0:
            raise bad("seed_uniform_fraction", "must be <= 1")
        if self.global_method not in ("scan_match", "uniform"):
            raise bad("global_method", "must be 'scan_match' or 'uniform'")
        if self.global_phase_model not in ("prob", "amcl"):
            raise bad("global_phase_model", "must be 'prob' or 'amcl'")
        if not (math.isfinite(self.global_phase_temperature) and self.global_phase_temperature > 0.0):
            raise bad("global_phase_temperature", "must be finite and > 0")
        if self.z_hit + self.z_rand <= 0.0:
            raise bad("z_hit", "z_hit + z_rand must be > 0")


@dataclass(frozen=True)
class Estimate:
    """The filter's answer after an update (map frame).

    pose:           best-cluster mean of base_link (m, rad)
    cov:            (3, 3) covariance of that cluster over (x, y, yaw)
    cluster_weight: share of the total weight in the best cluster (1 = unimodal)
    spread_xy:      whole cloud: sqrt of the largest eigenvalue of the (x, y) covariance (m)
    spread_yaw:     whole cloud: circular standard deviation of yaw (rad)
    n_particles:    particle count after the update's resampling
    stamp:          stamp of the scan of the update (caller's clock, s)
    """

    pose: Pose2D
    cov: np.ndarray
    cluster_weight: float
    spread_xy: float
    spread_yaw: float
    n_particles: int
    stamp: float


# ---------------------------------------------------------------------------------------
# building blocks (pure functions; the tests and the benchmark use them directly)
# ---------------------------------------------------------------------------------------
class MonteCarloLocalization:
    """The particle filter. Feed it ``update(odom_pose, scan)`` for every scan.

    ``grid``: OccupancyGrid-like map (see localization.field). ``rng``: a seeded
    ``numpy.random.Generator`` or an int seed. ``distance_field`` / ``matcher`` may be shared
    with other users of the same map (health, a second filter).
    """

    def __init__(self, grid, params: Optional[MclParams] = None,
                 rng: Union[np.random.Generator, int, None] = 0,
                 distance_field: Optional[DistanceField] = None,
                 matcher: Optional[GlobalMatcher] = None):
        self.params = params or MclParams()
        self.params.validate()
        if isinstance(rng, np.random.Generator):
            self.rng = rng
        elif rng is None or isinstance(rng, (int, np.integer)):
            self.rng = np.random.default_rng(0 if rng is None else int(rng))
        else:
            raise LocalizationError(f"expected a numpy Generator or an int, got {type(rng).__name__}", file="mcl", field="rng")
        self.field = distance_field or DistanceField(grid, self.params.laser_likelihood_max_dist)
        self._free_ix, self._free_iy = self.field.free_cells()
        if self._free_ix.size == 0:
            raise LocalizationError("map has no free cell", file=self.field.source or "map", field="free")
        self._matcher = matcher
        self._tables: dict[float, LikelihoodTable] = {}
        self.x = np.zeros(0)
        self.y = np.zeros(0)
        self.yaw = np.zeros(0)
        self.w = np.zeros(0)
        self._odom_ref: Optional[Pose2D] = None
        self._force = False
        self._pending_global = False
        self.in_global_phase = False
        self._resample_count = 0
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.estimate: Optional[Estimate] = None
        self.map_to_odom: Optional[Pose2D] = None
        self.n_updates = 0
        self.rejected_inputs = 0
        self.last_hypotheses: list[Hypothesis] = []
        self.last_injected = 0
        self.last_refine: Optional[RefineResult] = None
        self._refiner: Optional[PoseRefiner] = None

    # -- initialization ------------------------------------------------------------
    @property
    def initialized(self) -> bool:
        return self.x.size > 0 or self._pending_global

    @property
    def n_particles(self) -> int:
        return int(self.x.size)

    def init_pose(self, pose: Pose2D, std_xy: Optional[float] = None, std_yaw: Optional[float] = None,
                  cov: Optional[np.ndarray] = None) -> None:
        """AMCL's ``/initialpose``: ``max_particles`` drawn from a Gaussian around ``pose``
        (map frame), with a 3x3 ``cov`` over (x, y, yaw) or diagonal standard deviations
        (defaults ``init_std_xy`` / ``init_std_yaw``). Forces the next update."""
        p = self.params
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise LocalizationError(f"pose must be finite, got {pose}", file="mcl", field="initial_pose")
        if cov is None:
            sx = p.init_std_xy if std_xy is None else std_xy
            sa = p.init_std_yaw if std_yaw is None else std_yaw
            cov = np.diag([sx * sx, sx * sx, sa * sa])
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise LocalizationError("must be a finite 3x3 matrix", file="mcl", field="initial_cov")
        cov = 0.5 * (cov + cov.T)
        evals, evecs = np.linalg.eigh(cov)
        if evals.min() < -1e-12:
            raise LocalizationError("must be positive semi-definite", file="mcl", field="initial_cov")
        z = self.rng.standard_normal((p.max_particles, 3)) * np.sqrt(np.maximum(evals, 0.0))
        d = z @ evecs.T
        self._set_particles(pose.x + d[:, 0], pose.y + d[:, 1], angle_diff(pose.yaw + d[:, 2], 0.0))
        self._pending_global = False
        self.in_global_phase = False
        self._reset_after_init()

    def init_global(self, scan=None) -> None:
        """AMCL's ``reinitialize_global_localization``. With ``global_method="scan_match"`` the
        filter is seeded from a global scan match of ``scan`` (or of the next scan given to
        :meth:`update`); with ``"uniform"`` (or a scan without usable beams) particles are
        spread uniformly over the free cells. Forces the next update."""
        self._reset_after_init()
        self.in_global_phase = True
        if self.params.global_method == "uniform":
            self._seed_uniform()
            self._pending_global = False
        elif scan is not None:
            self._seed_from_scan(scan)
        else:
            self._pending_global = True

    def _reset_after_init(self) -> None:
        self._force = True
        self._odom_ref = None
        self._resample_count = 0
        self.w_slow = self.w_fast = 0.0

    def _set_particles(self, x, y, yaw) -> None:
        self.x, self.y, self.yaw = np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float)
        self.w = np.full(self.x.size, 1.0 / self.x.size)

    def uniform_poses(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n`` poses uniform over the free cells (uniform within the cell) and heading."""
        j = self.rng.integers(0, self._free_ix.size, n)
        cx, cy = self.field.cell_centre(self._free_ix[j], self._free_iy[j])
        r = self.field.resolution
        u = self.rng.random((3, n))
        return cx + (u[0] - 0.5) * r, cy + (u[1] - 0.5) * r, (u[2] * _TWO_PI) - math.pi

    def _seed_uniform(self) -> None:
        n = max(self.params.global_particles, self.params.max_particles)
        self._set_particles(*self.uniform_poses(n))

    def _seed_from_scan(self, scan) -> None:
        p = self.params
        if self._matcher is None:
            self._matcher = GlobalMatcher(self.field, p.matcher)
        hyps = self._matcher.match(scan)
        self.last_hypotheses = hyps
        self._pending_global = False
        if not hyps:
            log.info("global localization: no scan-match hypothesis, uniform initialization")
            self._seed_uniform()
            return
        n = p.max_particles
        n_uni = int(round(p.seed_uniform_fraction * n))
        n_hyp = n - n_uni
        which = np.arange(n_hyp) % len(hyps)
        hx = np.array([h.pose.x for h in hyps])[which]
        hy = np.array([h.pose.y for h in hyps])[which]
        ht = np.array([h.pose.yaw for h in hyps])[which]
        z = self.rng.standard_normal((3, n_hyp))
        ux, uy, ut = self.uniform_poses(n_uni)
        self._set_particles(np.concatenate([hx + z[0] * p.seed_std_xy, ux]),
                            np.concatenate([hy + z[1] * p.seed_std_xy, uy]),
                            np.concatenate([angle_diff(ht + z[2] * p.seed_std_yaw, 0.0), ut]))

    # -- the filter ----------------------------------------------------------------
    def update(self, odom: Pose2D, scan) -> bool:
        """Process one scan with the odom-frame pose of base_link at the scan's stamp.

        Returns True when the filter updated (moved past the thresholds, or forced). Bad
        input is counted in ``rejected_inputs`` and logged, never raised."""
        if not self.initialized:
            return False
        try:
            if not all(math.isfinite(v) for v in (odom.x, odom.y, odom.yaw)):
                raise LocalizationError(f"non-finite odometry pose {odom}", file="mcl", field="odom")
            validate_scan(scan)
        except LocalizationError as err:
            self.rejected_inputs += 1
            log.warning("mcl: input rejected: %s", err.one_line())
            return False
        p = self.params
        if self._pending_global:
            self._seed_from_scan(scan)
        if self._odom_ref is None:
            self._odom_ref = odom
            self._force = True
        d_trans = math.hypot(odom.x - self._odom_ref.x, odom.y - self._odom_ref.y)
        d_rot = abs(float(angle_diff(odom.yaw, self._odom_ref.yaw)))
        if not (self._force or d_trans >= p.update_min_d or d_rot >= p.update_min_a):
            if p.refine_estimate and p.refine_every_scan and self.map_to_odom is not None:
                self._refine_between_updates(odom, scan)
            return False
        if d_trans > 0.0 or d_rot > 0.0:
            self.x, self.y, self.yaw = sample_motion_model_odometry(
                self.x, self.y, self.yaw, self._odom_ref, odom,
                (p.alpha1, p.alpha2, p.alpha3, p.alpha4), self.rng, rot_noise_cap=p.rot_noise_cap)
        self._sensor_update(scan)
        self.estimate = self._compute_estimate(getattr(scan, "stamp", 0.0))
        if self.in_global_phase and self.estimate.cluster_weight >= p.global_phase_exit_weight:
            self.in_global_phase = False
        if p.refine_estimate:
            self._refine(scan)
        self._resample_count += 1
        if self._resample_count % p.resample_interval == 0:
            self._resample()
            self.estimate = _replace_count(self.estimate, self.x.size)
        self.map_to_odom = compose(self.estimate.pose, inverse(odom))
        self._odom_ref = odom
        self._force = False
        self.n_updates += 1
        return True

    def pose_at(self, odom: Pose2D) -> Optional[Pose2D]:
        """The estimate carried forward by odometry: ``map_to_odom ⊕ odom`` (what AMCL's TF
        gives between filter updates). None before the first update."""
        if self.map_to_odom is None:
            return None
        return compose(self.map_to_odom, odom)

    def table_for(self, range_max: float) -> LikelihoodTable:
        p = self.params
        rmax = p.laser_max_range if p.laser_max_range > 0.0 else float(range_max)
        tab = self._tables.get(rmax)
        if tab is None:
            tab = LikelihoodTable(self.field, p.z_hit, p.z_rand, p.sigma_hit, rmax)
            self._tables[rmax] = tab
        return tab

    def scan_points(self, scan) -> np.ndarray:
        """The beams the sensor model uses (base_link endpoints, m): AMCL's subsampling."""
        p = self.params
        rmax = p.laser_max_range if p.laser_max_range > 0.0 else None
        pts, _ = beam_endpoints_base(scan, max_beams=p.max_beams, max_range=rmax)
        return pts

    def _sensor_update(self, scan) -> None:
        p = self.params
        pts = self.scan_points(scan)
        tab = self.table_for(scan.range_max)
        if self.in_global_phase and p.global_phase_model == "prob":
            # sharp product model while several hypotheses compete; recovery averages untouched
            with np.errstate(divide="ignore"):
                logw = np.log(self.w) + tab.beam_log_likelihood(self.x, self.y, self.yaw, pts) / p.global_phase_temperature
            w = np.exp(logw - logw.max())
            self.w = w / w.sum()
            return
        lik = tab.beam_likelihood(self.x, self.y, self.yaw, pts)
        w = self.w * lik
        total = w.sum()
        if not (total > 0.0 and math.isfinite(total)):
            self.w = np.full(self.x.size, 1.0 / self.x.size)
            return
        w_avg = float(total)  # = sum(prior_w * lik): the mean likelihood, independent of N
        self.w = w / total
        if self.w_slow == 0.0:
            self.w_slow = w_avg
        else:
            self.w_slow += p.recovery_alpha_slow * (w_avg - self.w_slow)
        if self.w_fast == 0.0:
            self.w_fast = w_avg
        else:
            self.w_fast += p.recovery_alpha_fast * (w_avg - self.w_fast)

    def _refine(self, scan) -> None:
        """Refine the best mode with every usable beam; on success move the estimate (and,
        with ``refine_shift_particles``, the whole cloud rigidly) by the correction."""
        p = self.params
        if self._refiner is None:
            self._refiner = PoseRefiner(self.field, p.refine)
        rmax = p.laser_max_range if p.laser_max_range > 0.0 else None
        pts, _ = beam_endpoints_base(scan, max_range=rmax)
        est = self.estimate
        res = self._refiner.refine(est.pose, pts)
        self.last_refine = res
        if not res.accepted:
            return
        self._apply_correction(compose(res.pose, inverse(est.pose)))

    def _refine_between_updates(self, odom: Pose2D, scan) -> None:
        """Refine ``pose_at(odom)`` with the scan; on success correct map->odom (and the cloud)."""
        p = self.params
        if self._refiner is None:
            self._refiner = PoseRefiner(self.field, p.refine)
        rmax = p.laser_max_range if p.laser_max_range > 0.0 else None
        pts, _ = beam_endpoints_base(scan, max_range=rmax)
        now = self.pose_at(odom)
        res = self._refiner.refine(now, pts)
        self.last_refine = res
        if res.accepted:
            self._apply_correction(compose(res.pose, inverse(now)))

    def _apply_correction(self, c: Pose2D) -> None:
        """Apply a rigid map-frame correction ``c ⊕ ·`` to the estimate, map->odom and (with
        ``refine_shift_particles``) the particles of the best mode."""
        est = self.estimate
        if self.params.refine_shift_particles and self.x.size and est is not None:
            # only the best mode moves: other hypotheses keep their place
            p = self.params
            sel = (np.hypot(self.x - est.pose.x, self.y - est.pose.y) <= p.cluster_radius) & \
                  (np.abs(angle_diff(self.yaw, est.pose.yaw)) <= p.cluster_yaw)
            cc, ss = math.cos(c.yaw), math.sin(c.yaw)
            x, y = self.x[sel], self.y[sel]
            self.x[sel] = c.x + cc * x - ss * y
            self.y[sel] = c.y + ss * x + cc * y
            self.yaw[sel] = angle_diff(self.yaw[sel] + c.yaw, 0.0)
        if est is not None:
            self.estimate = Estimate(compose(c, est.pose), est.cov, est.cluster_weight, est.spread_xy,
                                     est.spread_yaw, est.n_particles, est.stamp)
        if self.map_to_odom is not None:
            self.map_to_odom = compose(c, self.map_to_odom)

    def _resample(self) -> None:
        p = self.params
        n_max = p.max_particles
        w_diff = max(0.0, 1.0 - self.w_fast / self.w_slow) if self.w_slow > 0.0 else 0.0
        idx = systematic_resample(self.w, n_max, self.rng)
        idx = idx[self.rng.permutation(n_max)]
        x, y, yaw = self.x[idx], self.y[idx], self.yaw[idx]
        injected = 0
        if w_diff > 0.0:
            rand = self.rng.random(n_max) < w_diff
            injected = int(rand.sum())
            if injected:
                rx, ry, rt = self.uniform_poses(injected)
                x[rand], y[rand], yaw[rand] = rx, ry, rt
            self.w_slow = self.w_fast = 0.0
        n = kld_sample_count(x, y, yaw, p)
        self.last_injected = int(injected)
        self._set_particles(x[:n], y[:n], yaw[:n])

    def _compute_estimate(self, stamp: float) -> Estimate:
        p = self.params
        x, y, yaw, w = self.x, self.y, self.yaw, self.w
        cs, sn = np.cos(yaw), np.sin(yaw)
        keys = histogram_keys(x, y, yaw, p.bin_xy, p.bin_yaw)
        uniq, inv = np.unique(keys, return_inverse=True)
        inv = inv.reshape(-1)
        best = int(np.argmax(np.bincount(inv, weights=w, minlength=uniq.size)))
        wsel = np.where(inv == best, w, 0.0)
        r2, cos_lim = p.cluster_radius ** 2, math.cos(p.cluster_yaw)
        for _ in range(3):
            sw = wsel.sum()
            mx, my = float(np.dot(wsel, x) / sw), float(np.dot(wsel, y) / sw)
            mc, ms = float(np.dot(wsel, cs)), float(np.dot(wsel, sn))
            mt = math.atan2(ms, mc)
            dx, dy = x - mx, y - my
            sel = (dx * dx + dy * dy <= r2) & (cs * math.cos(mt) + sn * math.sin(mt) >= cos_lim)
            wsel = np.where(sel, w, 0.0)
        cw = float(wsel.sum())
        mx, my = float(np.dot(wsel, x) / cw), float(np.dot(wsel, y) / cw)
        mt = math.atan2(float(np.dot(wsel, sn)), float(np.dot(wsel, cs)))
        d = np.stack([x - mx, y - my, angle_diff(yaw, mt)])
        cov = (d * (wsel / cw)) @ d.T
        # whole cloud
        ax, ay = float(np.dot(w, x)), float(np.dot(w, y))
        dx, dy = x - ax, y - ay
        sxx, syy, sxy = float(np.dot(w, dx * dx)), float(np.dot(w, dy * dy)), float(np.dot(w, dx * dy))
        lam = 0.5 * (sxx + syy) + math.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
        spread_xy = math.sqrt(max(lam, 0.0))
        r = min(math.hypot(float(np.dot(w, cs)), float(np.dot(w, sn))), 1.0)
        spread_yaw = math.sqrt(-2.0 * math.log(r)) if r > 1e-12 else math.pi
        return Estimate(Pose2D(mx, my, mt), cov, cw, spread_xy, spread_yaw, int(x.size), float(stamp))

    # -- introspection -------------------------------------------------------------
    def particles(self) -> np.ndarray:
        """(N, 4) copy of the particles: x, y, yaw (map frame), normalised weight."""
        return np.stack([self.x, self.y, self.yaw, self.w], axis=1)


def _replace_count(est: Estimate, n: int) -> Estimate:
    return Estimate(est.pose, est.cov, est.cluster_weight, est.spread_xy, est.spread_yaw, n, est.stamp)

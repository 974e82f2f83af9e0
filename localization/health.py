"""Localization health: one number in [0, 1] that says whether the pose estimate is right.

Owns the definition used by the simulator (at the MCL estimate) and by the robot (at the
AMCL estimate, from /scan + /map): it needs only a pose (base_link in the map frame, m and
rad), a scan (see localization.scan; the lidar pose in base_link inside it), the map's
:class:`~localization.field.DistanceField` and, optionally, the estimate's covariance.
AMCL's own covariance stays confidently small after a silent kidnap, so the core of the
value is the scan: after a kidnap the scan no longer lines up with the map at the estimate.

    match   = fraction of the informative beams whose endpoint at the estimated pose lies
              within ``hit_tolerance`` (0.2 m) of an occupied map cell. Of the usable beams
              (finite, inside (range_min, range_max), up to ``max_beams`` of them), a beam
              that misses is traced on the map (localization.raycast): one that ends more
              than ``hit_tolerance`` short of the first mapped wall along it is consistent
              with the map -- a person or a box the map does not have: its run of short beams
              at most ``max_occluder_m`` (1.0 m) across -- and is left out;
              informative are the hits and the beams that reach through a mapped wall. So a
              scan partly blocked by people keeps its health at the true pose, while at a
              wrong pose the beams that run through walls still pull it down
    spread  = exp(-((sigma_xy / spread_xy_scale)^2 + (sigma_yaw / spread_yaw_scale)^2) / 2)
              from the covariance (1 when none is given); sigma_xy is the square root of the
              largest eigenvalue of its (x, y) block. The scales (1.0 m, 0.6 rad) are wide on
              purpose: with the seed's alphas (0.2) a localized AMCL cloud is itself about
              0.25 m / 0.25 rad wide (spread ~0.9); the term is there to flag a cluster metres
              wide (spread < 0.1), not to judge a good one
    health  = match * spread * weight                           (instantaneous, per scan)

where ``weight`` is the share of the particle weight in the estimate's cluster (1 when not
known, e.g. on the robot); the MCL's whole-cloud spread is not used, since a few per cent
of weight on a far hypothesis would make it metres wide.

:class:`HealthMonitor` smooths it with the mean over the last ``window_s`` (1.5 s) of scans
and keeps a verdict with hysteresis: **localized while the smoothed health is >=
HEALTH_THRESHOLD (0.5)**; once below, it counts as localized again only at >= threshold +
``hysteresis`` (0.6). A scan with fewer than ``min_beams`` usable beams (open space, lidar
blocked) gives no value and leaves the verdict as it was.

Why 0.5: with the seed's lidar (sigma 0.03 m) and a tracking error of a few cm, the match
fraction at the true pose is >= 0.9 wherever the mapped walls are in view (unmapped
obstacles only remove beams from it; with fewer informative beams the margin narrows: with a
third of the scan hidden by people, wrong poses in the test room score up to about 0.5); at a wrong pose it falls to 0.1-0.4
except where the scan is truly ambiguous (a straight corridor shifted along its axis).
``benchmarks/bench_mcl.py --health`` prints both distributions for a map.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from localization.field import DistanceField
from localization.raycast import cast_rays
from localization.scan import beam_endpoints_base
from planning.geometry import Pose2D

HEALTH_THRESHOLD = 0.5
OCCLUDER_GAP_M = 0.3   # short beams' endpoints closer than this belong to one occluder


@dataclass
class HealthParams:
    """Health settings (m, rad, s)."""

    hit_tolerance: float = 0.2
    max_beams: int = 180
    short_beams_neutral: bool = True   # beams ending short of the map (occluders) are not misses
    max_occluder_m: float = 1.0        # ... when they make up an object at most this wide
    min_beams: int = 10
    spread_xy_scale: float = 1.0
    spread_yaw_scale: float = 0.6
    window_s: float = 1.5
    threshold: float = HEALTH_THRESHOLD
    hysteresis: float = 0.1


def scan_match_fraction(field: DistanceField, pose: Pose2D, scan, hit_tolerance: float = 0.2,
                        max_beams: Optional[int] = 180, short_beams_neutral: bool = True,
                        max_occluder_m: float = 1.0) -> tuple[float, int]:
    """Fraction of the informative beams whose endpoint at ``pose`` is within ``hit_tolerance``
    of an occupied cell, and the number of informative beams. ``(nan, 0)`` without any.

    With ``short_beams_neutral`` (default) a beam that misses is traced on the map from the
    lidar at ``pose``: one that ends more than ``hit_tolerance`` short of the first mapped wall
    along it (a person, a box: something the map does not have) is consistent with the map
    and left out -- when it belongs to a compact run of such beams (endpoints in angle order at
    most ``OCCLUDER_GAP_M`` apart, the run at most ``max_occluder_m`` across): a person or a
    box, not a stretch of wall where the map has none (at a wrong pose whole walls end short).
    Informative are the hits and the other misses. Without ``short_beams_neutral`` every
    usable beam counts (the hit fraction)."""
    pts, ranges = beam_endpoints_base(scan, max_beams=max_beams)
    if pts.shape[0] == 0:
        return float("nan"), 0
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    ex = pose.x + c * pts[:, 0] - s * pts[:, 1]
    ey = pose.y + s * pts[:, 0] + c * pts[:, 1]
    hit = field.distance(ex, ey) <= hit_tolerance
    n = int(pts.shape[0])
    if short_beams_neutral and not hit.all():
        miss = np.flatnonzero(~hit)
        sp = scan.sensor_pose
        lidar = Pose2D(pose.x + c * sp.x - s * sp.y, pose.y + s * sp.x + c * sp.y, pose.yaw + sp.yaw)
        # beam headings in the lidar frame, from the base-frame endpoints
        bx, by = pts[miss, 0] - sp.x, pts[miss, 1] - sp.y
        angles = np.arctan2(by, bx) - sp.yaw
        # only whether the map has a wall within the beam's range + tolerance matters: no ray
        # marches farther (the same verdicts as tracing to range_max, at a fraction of the cost)
        reach = np.minimum(ranges[miss] + hit_tolerance, float(scan.range_max))
        expected = cast_rays(field, lidar, angles, reach)
        short = (ranges[miss] < expected - hit_tolerance) & field.is_free(ex[miss], ey[miss])
        short[short] = _compact(pts[miss[short]], max_occluder_m)
        n -= int(np.count_nonzero(short))
        if n == 0:
            return float("nan"), 0
    return float(np.count_nonzero(hit)) / n, n


def _compact(points: np.ndarray, max_extent: float) -> np.ndarray:
    """For short beams' endpoints (base frame, in angle order): whether each one belongs to a
    run (neighbours at most ``OCCLUDER_GAP_M`` apart) no more than ``max_extent`` m across."""
    out = np.zeros(len(points), dtype=bool)
    start = 0
    for k in range(1, len(points) + 1):
        if k == len(points) or math.hypot(*(points[k] - points[k - 1])) > OCCLUDER_GAP_M:
            run = points[start:k]
            extent = float(np.max(np.hypot(*(run[:, None, :] - run[None, :, :]).transpose(2, 0, 1))))
            out[start:k] = extent <= max_extent
            start = k
    return out


def spread_from_cov(cov: np.ndarray) -> tuple[float, float]:
    """(sigma_xy, sigma_yaw) of a 3x3 (x, y, yaw) covariance: sqrt of the largest (x, y)
    eigenvalue (m) and sqrt of the yaw variance (rad)."""
    cov = np.asarray(cov, dtype=float)
    sxx, syy, sxy = cov[0, 0], cov[1, 1], cov[0, 1]
    lam = 0.5 * (sxx + syy) + math.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    return math.sqrt(max(lam, 0.0)), math.sqrt(max(float(cov[2, 2]), 0.0))


def spread_quality(sigma_xy: float, sigma_yaw: float, params: Optional[HealthParams] = None) -> float:
    """1 for a tight estimate, towards 0 as the spread grows (see the module docstring)."""
    p = params or HealthParams()
    q = (sigma_xy / p.spread_xy_scale) ** 2 + (sigma_yaw / p.spread_yaw_scale) ** 2
    return float(math.exp(-0.5 * q))


def health_value(field: DistanceField, pose: Pose2D, scan, cov: Optional[np.ndarray] = None,
                 params: Optional[HealthParams] = None,
                 spread: Optional[tuple[float, float]] = None, weight: float = 1.0) -> Optional[float]:
    """Instantaneous health in [0, 1] at ``pose``; None when the scan has too few usable beams.

    ``cov``: 3x3 covariance of the estimate (AMCL's /amcl_pose covariance, or the MCL's
    best-cluster covariance); ``spread``: (sigma_xy, sigma_yaw) instead of ``cov``;
    ``weight``: the share of the particle weight in the estimate's cluster (the MCL's
    ``Estimate.cluster_weight``; 1 for AMCL, which does not publish it).
    """
    p = params or HealthParams()
    frac, n = scan_match_fraction(field, pose, scan, p.hit_tolerance, p.max_beams, p.short_beams_neutral,
                                  p.max_occluder_m)
    if n < p.min_beams:
        return None
    if spread is None and cov is not None:
        spread = spread_from_cov(cov)
    q = spread_quality(*spread, params=p) if spread is not None else 1.0
    return float(frac * q * min(max(weight, 0.0), 1.0))


def health_of_estimate(field: DistanceField, estimate, pose: Pose2D, scan,
                       params: Optional[HealthParams] = None) -> Optional[float]:
    """:func:`health_value` for an MCL :class:`~localization.mcl.Estimate`: its best-cluster
    covariance and cluster weight, at ``pose`` (the estimate carried to the scan's time)."""
    return health_value(field, pose, scan, cov=estimate.cov, params=params, weight=estimate.cluster_weight)


class HealthMonitor:
    """Smooths per-scan health over a time window and keeps the localized verdict.

    ``update(t, value)`` with the scan's stamp (caller's clock, s) and the value of
    :func:`health_value` (None = no information). ``smoothed`` is the mean over the values
    of the last ``window_s``; ``localized`` follows the threshold with hysteresis.
    """

    def __init__(self, params: Optional[HealthParams] = None, localized: bool = True):
        self.params = params or HealthParams()
        self._values: deque[tuple[float, float]] = deque()
        self.localized = localized
        self.smoothed: Optional[float] = None
        self.last_value: Optional[float] = None
        self.changed_at: Optional[float] = None

    def reset(self, localized: bool) -> None:
        """Forget the window (after a (re)initialization) and set the verdict."""
        self._values.clear()
        self.smoothed = None
        self.localized = localized

    def update(self, t: float, value: Optional[float]) -> bool:
        """Add one value; returns the verdict (True = localized)."""
        p = self.params
        self.last_value = value
        if value is not None and math.isfinite(value):
            self._values.append((float(t), float(value)))
        while self._values and self._values[0][0] <= t - p.window_s:
            self._values.popleft()
        if not self._values:
            return self.localized
        self.smoothed = float(np.mean([v for _, v in self._values]))
        before = self.localized
        if self.localized and self.smoothed < p.threshold:
            self.localized = False
        elif not self.localized and self.smoothed >= p.threshold + p.hysteresis:
            self.localized = True
        if self.localized != before:
            self.changed_at = float(t)
        return self.localized

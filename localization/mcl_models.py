"""The models of Monte Carlo localization (:mod:`localization.mcl`), as nav2_amcl defines them.

Pure functions and tables over particle arrays (x, y metres; yaw radians; map frame):
  * :func:`sample_motion_model_odometry`: AMCL's differential odometry model (alpha1..4);
  * :class:`LikelihoodTable`: the likelihood-field sensor model, ``pz^3`` tabulated per cell;
  * :func:`systematic_resample`: low-variance resampling from an explicit Generator;
  * :func:`kld_limit`, :func:`histogram_keys`, :func:`kld_sample_count`: KLD-adaptive
    particle counts (Fox 2003, AMCL's ``pf_resample_limit``).
The filter that combines them, and :class:`~localization.mcl.MclParams`, are in mcl.py.
"""
from __future__ import annotations

import math

import numpy as np

from localization.errors import LocalizationError
from localization.field import DistanceField
from planning.geometry import Pose2D

_TWO_PI = 2.0 * math.pi


def angle_diff(a, b):
    """``a - b`` wrapped to [-pi, pi) (works on arrays)."""
    return (np.asarray(a) - b + math.pi) % _TWO_PI - math.pi


def _undirected(angle: float) -> float:
    """|angle| with backward motion treated like forward motion (AMCL): in [0, pi/2] (rad)."""
    return min(abs(float(angle_diff(angle, 0.0))), abs(float(angle_diff(angle, math.pi))))


def sample_motion_model_odometry(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, old: Pose2D,
                                 new: Pose2D, alphas: tuple[float, float, float, float],
                                 rng: np.random.Generator,
                                 rot_noise_cap: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """AMCL's differential odometry motion model applied to every particle.

    ``old``/``new`` are consecutive odom-frame poses of base_link. Returns new arrays.

    ``rot_noise_cap`` (rad, > 0 to use): the rotations that scale the noise, rot1 and rot2, are
    capped at max(|new.yaw - old.yaw|, rot_noise_cap) (both undirected). AMCL (0, the default)
    takes them as they come: a robot that drives forward, then back a little while turning (an
    evasion, a back-up) moves a few cm sideways in net, which decomposes into rot1 ~ +90 deg
    and rot2 ~ -90 deg, and AMCL's model then spreads the cloud's heading by tens of degrees
    for a turn of 0.2 rad. A differential base driving one way turns its bearing by no more
    than its heading changes (within ``update_min_a``), so the cap changes only those moves.
    The mean motion is AMCL's in either case.
    """
    a1, a2, a3, a4 = alphas
    dx, dy = new.x - old.x, new.y - old.y
    trans = math.hypot(dx, dy)
    dyaw = float(angle_diff(new.yaw, old.yaw))
    rot1 = 0.0 if trans < 0.01 else float(angle_diff(math.atan2(dy, dx), old.yaw))
    rot2 = float(angle_diff(dyaw, rot1))
    rot1_n, rot2_n = _undirected(rot1), _undirected(rot2)
    if rot_noise_cap > 0.0:
        cap = max(abs(dyaw), rot_noise_cap)
        rot1_n, rot2_n = min(rot1_n, cap), min(rot2_n, cap)
    n = x.size
    z = rng.standard_normal((3, n))
    rot1_hat = rot1 - z[0] * math.sqrt(a1 * rot1_n ** 2 + a2 * trans ** 2)
    trans_hat = trans - z[1] * math.sqrt(a3 * trans ** 2 + a4 * rot1_n ** 2 + a4 * rot2_n ** 2)
    rot2_hat = rot2 - z[2] * math.sqrt(a1 * rot2_n ** 2 + a2 * trans ** 2)
    heading = yaw + rot1_hat
    return (x + trans_hat * np.cos(heading), y + trans_hat * np.sin(heading),
            angle_diff(heading + rot2_hat, 0.0))


class LikelihoodTable:
    """AMCL's per-cell beam likelihood cubed, ``(z_hit exp(-d^2/2 sigma^2) + z_rand/range_max)^3``,
    padded by one cell of the out-of-map value (d = max_dist) for cheap clipped lookups."""

    def __init__(self, field: DistanceField, z_hit: float, z_rand: float, sigma_hit: float,
                 range_max: float):
        d = field.dist.astype(np.float64)
        pz = z_hit * np.exp(-(d * d) / (2.0 * sigma_hit ** 2)) + z_rand / range_max
        outside = z_hit * math.exp(-(field.max_dist ** 2) / (2.0 * sigma_hit ** 2)) + z_rand / range_max
        self.table = field.padded_table((pz ** 3).astype(np.float32), 1, np.float32(outside ** 3))
        self.flat = self.table.ravel()
        self.logflat = field.padded_table(np.log(pz).astype(np.float32), 1,
                                          np.float32(math.log(outside))).ravel()
        self.width = self.table.shape[1]
        self.height = self.table.shape[0]
        self.inv_res = 1.0 / field.resolution
        # grid coordinates (cells, padded) of a map point: (p - origin) / res + 1
        self.gx0 = 1.0 - field.origin[0] * self.inv_res
        self.gy0 = 1.0 - field.origin[1] * self.inv_res

    def beam_likelihood(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray,
                        pts_base: np.ndarray) -> np.ndarray:
        """AMCL likelihood-field weight factor ``1 + sum_beams pz^3`` for each particle (N,).

        ``pts_base`` (B, 2): beam endpoints in base_link (m)."""
        if pts_base.shape[0] == 0:
            return np.ones(x.size)
        idx = self._indices(x, y, yaw, pts_base)
        return 1.0 + np.take(self.flat, idx).sum(axis=1).astype(np.float64)

    def beam_log_likelihood(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray,
                            pts_base: np.ndarray) -> np.ndarray:
        """``sum_beams log pz`` for each particle (N,): the product model (AMCL's
        ``likelihood_field_prob`` without beam skipping), used in the global phase."""
        if pts_base.shape[0] == 0:
            return np.zeros(x.size)
        idx = self._indices(x, y, yaw, pts_base)
        return np.take(self.logflat, idx).sum(axis=1).astype(np.float64)

    def _indices(self, x, y, yaw, pts_base) -> np.ndarray:
        """Flat indices (N, B) into the padded tables of every beam endpoint of every particle."""
        n = x.size
        # endpoint grid coordinates as one small matrix product:
        # [gx  cos -sin] [1 ]      [gy  sin  cos] [1 ]
        #                [bx]  and                [bx]   (bx, by in cells)
        #                [by]                     [by]
        b = np.empty((3, pts_base.shape[0]), dtype=np.float32)
        b[0] = 1.0
        b[1:] = (pts_base.T * self.inv_res).astype(np.float32)
        a = np.empty((2 * n, 3), dtype=np.float32)
        c, sn = np.cos(yaw), np.sin(yaw)
        a[:n, 0] = x * self.inv_res + self.gx0
        a[:n, 1] = c
        a[:n, 2] = -sn
        a[n:, 0] = y * self.inv_res + self.gy0
        a[n:, 1] = sn
        a[n:, 2] = c
        e = a @ b  # (2n, B): rows 0..n-1 = x cells, n..2n-1 = y cells
        # truncation == floor for every value >= 0; negatives land in the padding (index 0)
        ie = e.astype(np.int32)
        ix, iy = ie[:n], ie[n:]
        np.clip(ix, 0, self.width - 1, out=ix)
        np.clip(iy, 0, self.height - 1, out=iy)
        iy *= self.width
        iy += ix
        return iy


def systematic_resample(weights: np.ndarray, n_out: int, rng: np.random.Generator) -> np.ndarray:
    """Systematic (low-variance) resampling: ``n_out`` indices into ``weights``, sorted.

    The algorithm of ``filterpy.monte_carlo.systematic_resample`` (positions ``(u + i) / n``
    with one uniform offset u, index = first j with ``cumsum[j] > position``), with the
    offset from ``rng`` and any output count."""
    cum = np.cumsum(weights, dtype=np.float64)
    if not cum[-1] > 0.0:
        raise LocalizationError("weights sum to zero", file="mcl", field="weights")
    cum /= cum[-1]
    positions = (rng.random() + np.arange(n_out)) / n_out
    idx = np.searchsorted(cum, positions, side="right")
    return np.minimum(idx, weights.size - 1)


def kld_limit(k: np.ndarray | int, pf_err: float, pf_z: float, min_n: int, max_n: int):
    """AMCL's ``pf_resample_limit``: particles needed for ``k`` occupied histogram bins."""
    k = np.asarray(k, dtype=np.float64)
    km1 = np.maximum(k - 1.0, 1.0)
    b = 2.0 / (9.0 * km1)
    x = 1.0 - b + np.sqrt(b) * pf_z
    n = np.ceil(km1 / (2.0 * pf_err) * x ** 3)
    n = np.where(k <= 1.0, max_n, n)
    return np.clip(n, min_n, max_n).astype(np.int64)


def histogram_keys(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, bin_xy: float, bin_yaw: float) -> np.ndarray:
    """One int64 key per particle for its (x, y, yaw) histogram bin."""
    kx = np.floor(x / bin_xy).astype(np.int64) + (1 << 20)
    ky = np.floor(y / bin_xy).astype(np.int64) + (1 << 20)
    kt = np.floor(angle_diff(yaw, 0.0) / bin_yaw).astype(np.int64) + 64
    return (kx << 42) | (ky << 21) | kt


def kld_sample_count(x, y, yaw, params) -> int:
    """How many of these candidates (in draw order) KLD sampling keeps (AMCL's loop);
    ``params``: a :class:`localization.mcl.MclParams` (bin sizes, pf_err, pf_z, particle bounds)."""
    keys = histogram_keys(x, y, yaw, params.bin_xy, params.bin_yaw)
    _, first = np.unique(keys, return_index=True)
    is_first = np.zeros(keys.size, dtype=np.int64)
    is_first[first] = 1
    k = np.cumsum(is_first)
    limit = kld_limit(k, params.pf_err, params.pf_z, params.min_particles, params.max_particles)
    count = np.arange(1, keys.size + 1)
    hit = np.nonzero(count >= limit)[0]
    n = int(hit[0]) + 1 if hit.size else keys.size
    return int(min(max(n, params.min_particles), params.max_particles, keys.size))


# ---------------------------------------------------------------------------------------

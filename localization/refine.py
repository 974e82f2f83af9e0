"""Local scan-to-map refinement of a pose (Gauss-Newton on the distance field).

The MCL's likelihood-field model with the seed's values (z_rand 0.5, cubic beam sum, 60 beams)
is deliberately flat: it is robust, but along a corridor the particle cloud drifts by tens
of centimetres. Like the scan-matching step of the better particle filters (the "improved
proposal" of Grisetti et al. 2007; Cartographer's pure localization), the filter's best mode
is refined with the usable beams of the scan (up to 180, evenly spread): minimise

    sum_i rho( d(T(pose) p_i) - res/2 )^2

where d is the bilinearly interpolated distance to the nearest occupied cell centre (so
``- res/2`` aims at the cell's face, where a lidar beam stops), p_i the beam endpoints in
base_link and rho a Huber weight; beams ending farther than ``max_dist`` from any wall
(unmapped obstacles, people) are left out. Levenberg-Marquardt damping keeps directions
the scan does not constrain (a straight corridor's axis) where they were.

The result is accepted only when it is plausible: enough inliers, a small residual and a
small correction; otherwise the caller keeps its estimate. Map frame, metres, radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from localization.field import DistanceField
from planning.geometry import Pose2D, wrap_angle


@dataclass
class RefineParams:
    """Refinement settings (m, rad)."""

    iterations: int = 10
    max_beams: int = 180           # beams used, evenly subsampled from the usable ones
    max_dist: float = 0.3          # beams whose endpoint is farther from any wall are outliers
    huber: float = 0.05
    damping: float = 1e-3          # LM: relative to the diagonal of J^T W J
    min_inliers: float = 0.5       # accepted share of beams within max_dist at the end
    max_rms: float = 0.08          # accepted RMS residual of the inliers (m)
    max_shift: float = 0.3         # accepted correction (m)
    max_turn: float = 0.15         # accepted correction (rad)
    min_beams: int = 20


@dataclass(frozen=True)
class RefineResult:
    pose: Pose2D
    accepted: bool
    inlier_fraction: float
    rms: float
    iterations: int
    reason: str = ""


def huber_weights(a: np.ndarray, inliers: np.ndarray, huber: float) -> np.ndarray:
    """IRLS weights of residuals with magnitude ``a`` (m): 1 within ``huber``, huber / a
    beyond, 0 for the outliers. (For huber >= 1e-12 as huber / max(a, huber), which is
    exactly 1.0 within huber: the same values with fewer numpy calls.)"""
    if huber >= 1e-12:
        return np.where(inliers, huber / np.maximum(a, huber), 0.0)
    return np.where(inliers, np.where(a <= huber, 1.0, huber / np.maximum(a, 1e-12)), 0.0)


class _Bilinear:
    """Bilinear interpolation of the distance field and its gradient at map-frame points."""

    def __init__(self, field: DistanceField):
        self.field = field
        # pad by one cell of max_dist so every neighbour lookup is inside
        d = field.padded_table(field.dist.astype(np.float64), 1, float(field.max_dist))
        self.h, self.w = d.shape
        self.flat = d.ravel()
        self.inv = 1.0 / field.resolution
        # continuous padded-grid coordinates with cell centres on integers: u = x * inv + u0
        self.u0 = -field.origin[0] * self.inv + 0.5
        self.v0 = -field.origin[1] * self.inv + 0.5
        # the same scalars as 0-d float64 arrays (the same values, less overhead a numpy call)
        self._inv, self._u0, self._v0 = np.array(self.inv), np.array(self.u0), np.array(self.v0)
        self._zero = np.array(0.0)
        self._umax, self._vmax = np.array(self.w - 1.000001), np.array(self.h - 1.000001)

    def __call__(self, x: np.ndarray, y: np.ndarray):
        # np.minimum(np.maximum()): np.clip's values at a fraction of its call overhead
        u = np.minimum(np.maximum(x * self._inv + self._u0, self._zero), self._umax)
        v = np.minimum(np.maximum(y * self._inv + self._v0, self._zero), self._vmax)
        i0 = u.astype(np.int64)
        j0 = v.astype(np.int64)
        fu = u - i0
        fv = v - j0
        idx = j0 * self.w + i0
        d00 = self.flat[idx]
        d10 = self.flat[idx + 1]
        d01 = self.flat[idx + self.w]
        d11 = self.flat[idx + self.w + 1]
        a = d10 - d00
        b = d01 - d00
        c = d11 - d10 - d01 + d00
        val = d00 + a * fu + b * fv + c * fu * fv
        du = (a + c * fv) * self._inv
        dv = (b + c * fu) * self._inv
        return val, du, dv


class PoseRefiner:
    """Refines poses against one map; build once per map."""

    def __init__(self, field: DistanceField, params: RefineParams | None = None):
        self.field = field
        self.params = params or RefineParams()
        self._interp = _Bilinear(field)

    def refine(self, pose: Pose2D, pts_base: np.ndarray) -> RefineResult:
        """Refine ``pose`` (base_link in the map) for beam endpoints ``pts_base`` (B, 2) in base_link."""
        p = self.params
        if pts_base.shape[0] < p.min_beams:
            return RefineResult(pose, False, 0.0, float("inf"), 0, "too few beams")
        if pts_base.shape[0] > p.max_beams:
            pts_base = pts_base[np.linspace(0, pts_base.shape[0] - 1, p.max_beams).astype(np.int64)]
        px, py = pts_base[:, 0], pts_base[:, 1]
        x, y, t = pose.x, pose.y, pose.yaw
        half = 0.5 * self.field.resolution
        it = 0
        for it in range(1, p.iterations + 1):
            c, s = math.cos(t), math.sin(t)
            ex = x + c * px - s * py
            ey = y + s * px + c * py
            d, gx, gy = self._interp(ex, ey)
            r = d - half
            inl = d < p.max_dist
            if np.count_nonzero(inl) < p.min_beams:
                return RefineResult(pose, False, float(inl.mean()), float("inf"), it, "too few inliers")
            w = huber_weights(np.abs(r), inl, p.huber)
            jt = gx * (-s * px - c * py) + gy * (c * px - s * py)
            wx, wy, wt = w * gx, w * gy, w * jt
            hxx, hxy, hxt = float(wx @ gx), float(wx @ gy), float(wx @ jt)
            hyy, hyt, htt = float(wy @ gy), float(wy @ jt), float(wt @ jt)
            # LM damping on the diagonal: h + (damping * h + 1e-9), as float64 scalars
            hxx, hyy, htt = (h + (p.damping * h + 1e-9) for h in (hxx, hyy, htt))
            H = np.array([[hxx, hxy, hxt], [hxy, hyy, hyt], [hxt, hyt, htt]])
            g = np.array([wx @ r, wy @ r, wt @ r])
            try:
                delta = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                return RefineResult(pose, False, float(inl.mean()), float("inf"), it, "singular")
            x, y, t = x + float(delta[0]), y + float(delta[1]), t + float(delta[2])
            if abs(delta[0]) + abs(delta[1]) < 1e-4 and abs(delta[2]) < 1e-4:
                break
        c, s = math.cos(t), math.sin(t)
        d, _, _ = self._interp(x + c * px - s * py, y + s * px + c * py)
        inl = d < p.max_dist
        frac = float(inl.mean())
        rms = float(np.sqrt(np.mean((d[inl] - half) ** 2))) if inl.any() else float("inf")
        out = Pose2D(x, y, wrap_angle(t))
        shift = math.hypot(x - pose.x, y - pose.y)
        turn = abs(wrap_angle(t - pose.yaw))
        if frac < p.min_inliers:
            return RefineResult(pose, False, frac, rms, it, "too few inliers")
        if rms > p.max_rms:
            return RefineResult(pose, False, frac, rms, it, "residual too large")
        if shift > p.max_shift or turn > p.max_turn:
            return RefineResult(pose, False, frac, rms, it, "correction too large")
        return RefineResult(out, True, frac, rms, it)

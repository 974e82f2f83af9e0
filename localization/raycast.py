"""A small vectorised 2D ray caster on an occupancy map (a documented utility).

Used by the tests, the benchmarks and anyone who needs a synthetic lidar scan. Rays stop
at the first *occupied* cell (unknown cells are transparent, as free) and return no hit
(``inf``) when they leave the map or exceed ``range_max``. Tracing is sphere tracing on
the :class:`localization.field.DistanceField`: each step advances by the distance to the
nearest occupied cell centre minus 1.5 cells (a safe bound to the cell squares), never less
than a quarter cell, and the last step is bisected, so ranges are exact to about a
millimetre with respect to the cell squares. Poses and ranges in metres/radians, map frame (REP-103).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from localization.field import DistanceField
from localization.scan import Scan
from localization.se2 import compose
from planning.geometry import Pose2D


def _occupied_at(field: DistanceField, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ix, iy = field.to_cell(x, y)
    inside = field.inside(ix, iy)
    occ = np.zeros(x.shape, dtype=bool)
    occ[inside] = field.occupied[iy[inside], ix[inside]]
    return occ, inside


def cast_rays(field: DistanceField, origin: Pose2D, angles: np.ndarray, range_max) -> np.ndarray:
    """Ranges (m) from ``origin`` (map frame) along ``origin.yaw + angles``; ``inf`` = no hit
    within ``range_max`` (m: one for all rays, or one per ray -- a ray stops marching there,
    and what it hits before is the same as with a longer reach)."""
    angles = np.asarray(angles, dtype=float)
    dx, dy = np.cos(origin.yaw + angles), np.sin(origin.yaw + angles)
    n = angles.size
    reach = np.broadcast_to(np.asarray(range_max, dtype=float), (n,))
    out = np.full(n, np.inf)
    t = np.zeros(n)
    last = np.zeros(n)  # length of each ray's previous step: the bisection bracket
    active = np.arange(n)
    res = field.resolution
    min_step, margin = 0.25 * res, 1.5 * res
    occ0, _ = _occupied_at(field, np.array([origin.x]), np.array([origin.y]))
    if occ0[0]:
        out[:] = 0.0
        return out
    for _ in range(int(4 * float(reach.max(initial=0.0)) / res) + 8):
        if active.size == 0:
            break
        xa = origin.x + t[active] * dx[active]
        ya = origin.y + t[active] * dy[active]
        occ, inside = _occupied_at(field, xa, ya)
        # hits: bisect the last step back to the cell boundary
        hit = occ
        if hit.any():
            ids = active[hit]
            lo = np.maximum(t[ids] - last[ids], 0.0)
            hi = t[ids].copy()
            for _b in range(10):
                mid = 0.5 * (lo + hi)
                m_occ, _ = _occupied_at(field, origin.x + mid * dx[ids], origin.y + mid * dy[ids])
                hi = np.where(m_occ, mid, hi)
                lo = np.where(m_occ, lo, mid)
            out[ids] = hi
        gone = hit | ~inside | (t[active] > reach[active])
        keep = ~gone
        active = active[keep]
        if active.size == 0:
            break
        d = field.distance(xa[keep], ya[keep]).astype(float)
        step = np.maximum(d - margin, min_step)
        last[active] = step
        t[active] += step
    out[out > reach] = np.inf
    return out


def simulate_scan(field: DistanceField, base_pose: Pose2D, sensor_pose: Optional[Pose2D] = None,
                  n_beams: int = 360, angle_min: float = -math.pi, range_min: float = 0.15,
                  range_max: float = 12.0, noise_std: float = 0.0,
                  rng: Optional[np.random.Generator] = None, stamp: float = 0.0) -> Scan:
    """A synthetic :class:`Scan` taken at ``base_pose`` (map frame) by a lidar at ``sensor_pose``
    (base_link); Gaussian range noise ``noise_std`` (m) needs ``rng``. No-hit beams read inf."""
    sensor_pose = sensor_pose or Pose2D(0.0, 0.0, 0.0)
    inc = 2.0 * math.pi / n_beams
    angles = angle_min + inc * np.arange(n_beams)
    ranges = cast_rays(field, compose(base_pose, sensor_pose), angles, range_max)
    if noise_std > 0.0:
        if rng is None:
            raise ValueError("simulate_scan: noise_std > 0 needs an explicit rng")
        finite = np.isfinite(ranges)
        ranges[finite] += rng.normal(0.0, noise_std, int(finite.sum()))
    ranges[np.isfinite(ranges) & (ranges < range_min)] = np.inf
    return Scan(ranges=ranges, angle_min=angle_min, angle_increment=inc, range_min=range_min,
                range_max=range_max, sensor_pose=sensor_pose, stamp=stamp)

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

try:  # the march compiled (localization/_cast.c); optional, built where a C compiler is
    from localization import _cast as _cast_c
except ImportError:  # pragma: no cover - depends on the install
    _cast_c = None


def cast_rays(field: DistanceField, origin: Pose2D, angles: np.ndarray, range_max, *,
              compiled: Optional[bool] = None) -> np.ndarray:
    """Ranges (m) from ``origin`` (map frame) along ``origin.yaw + angles``; ``inf`` = no hit
    within ``range_max`` (m: one for all rays, or one per ray -- a ray stops marching there,
    and what it hits before is the same as with a longer reach).

    ``compiled``: the same march in C (``localization._cast``; the same ranges, several times
    faster); None (default) uses it where it was built, True requires it (RuntimeError
    without), False runs the numpy version below."""
    if compiled and _cast_c is None:
        raise RuntimeError("localization._cast was not built (a C compiler and Python's headers at install)")
    use_c = _cast_c is not None if compiled is None else compiled
    angles = np.asarray(angles, dtype=float)
    dx, dy = np.cos(origin.yaw + angles), np.sin(origin.yaw + angles)
    n = angles.size
    reach = np.broadcast_to(np.asarray(range_max, dtype=float), (n,))
    out = np.full(n, np.inf)
    res = field.resolution
    min_step, margin = 0.25 * res, 1.5 * res
    if n == 0:
        return out
    if field.occupied_at(np.array([origin.x]), np.array([origin.y]))[0]:
        out[:] = 0.0
        return out
    steps = int(4 * float(reach.max(initial=0.0)) / res) + 8
    if use_c:
        _cast_c.cast(field._dist_p, field._occ_p.view(np.uint8), field._inside_p.view(np.uint8), field._dist_p.size,
                     field._wp, field.width, field.height, field.origin[0], field.origin[1], res, float(origin.x),
                     float(origin.y), np.ascontiguousarray(dx), np.ascontiguousarray(dy),
                     np.ascontiguousarray(reach, dtype=float), n, steps, min_step, margin, out)
        return out
    # the running rays only, compacted as they stop: index, t, last step (the bisection
    # bracket), direction and reach -- each ray's arithmetic is the same as one by one
    active, t, last = np.arange(n), np.zeros(n), np.zeros(n)
    rdx, rdy, rreach = dx, dy, np.array(reach)
    for _ in range(steps):
        xa = origin.x + t * rdx
        ya = origin.y + t * rdy
        dist, hit, inside = field.lookup(xa, ya)
        if np.count_nonzero(hit):  # bisect the last step back to the cell boundary
            lo = np.maximum(t[hit] - last[hit], 0.0)
            hi = t[hit]
            hdx, hdy = rdx[hit], rdy[hit]
            for _b in range(10):
                mid = 0.5 * (lo + hi)
                m_occ = field.occupied_at(origin.x + mid * hdx, origin.y + mid * hdy)
                hi = np.where(m_occ, mid, hi)
                lo = np.where(m_occ, lo, mid)
            out[active[hit]] = hi
        keep = ~hit & inside & ~(t > rreach)
        if np.count_nonzero(keep) < keep.size:
            active, t, rdx, rdy, rreach, dist = (active[keep], t[keep], rdx[keep], rdy[keep],
                                                 rreach[keep], dist[keep])
            if active.size == 0:
                break
        last = np.maximum(dist.astype(float) - margin, min_step)
        t = t + last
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

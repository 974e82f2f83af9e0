"""The scenario generator's placing helpers: which route samples and cone positions are still free.

Route samples come from :class:`planning.freespace.Route` (map frame, metres; ``n`` the left
normals); the random generator is the scenario's, so the order of draws is the caller's.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from planning.freespace import Route

MIN_CONE_SPACING_M = 2.7  # cones of different features never pair into a gate (max 2.5 m)


class Placer:
    """Keeps track of the arc-length intervals and cones already used on a route."""

    def __init__(self, route: Route, reserved: Sequence[np.ndarray] = ()):
        self.route = route
        self.intervals: list[tuple[float, float]] = []
        self.cones: list[np.ndarray] = [np.asarray(c, dtype=float) for c in reserved]

    def free_interval(self, s0: float, s1: float, end_margin: float = 2.5) -> bool:
        if s0 < end_margin or s1 > self.route.length - end_margin:
            return False
        return all(s1 <= a or s0 >= b for a, b in self.intervals)

    def cone_ok(self, xy: np.ndarray) -> bool:
        return all(np.hypot(*(xy - c)) >= MIN_CONE_SPACING_M for c in self.cones)


def sample_index(rng: np.random.Generator, mask: np.ndarray) -> Optional[int]:
    idx = np.nonzero(mask)[0]
    return int(rng.choice(idx)) if len(idx) else None


def gate_at(route: Route, i: int, rng: np.random.Generator) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """Cone positions (left, right w.r.t. the route direction) of a gate across sample i."""
    w = route.width[i]
    half = w / 2.0
    g_lo, g_hi = max(0.9, w - 0.9), min(2.5, w - 0.2)
    if g_lo > g_hi:
        return None
    g = float(rng.uniform(g_lo, g_hi))
    o_max = half - 0.1 - g / 2.0
    if o_max < 0.0:
        return None
    o = float(rng.uniform(-o_max, o_max))
    c = route.centre(i)
    return c + route.n[i] * (o + g / 2.0), c + route.n[i] * (o - g / 2.0)


def section_ends(route: Route, i: int) -> tuple[np.ndarray, np.ndarray]:
    return route.p[i] + route.n[i] * route.wl[i], route.p[i] - route.n[i] * route.wr[i]


def away_from(route: Route, points: Sequence[np.ndarray]) -> np.ndarray:
    """Route samples at least MIN_CONE_SPACING_M from every point (all samples when none)."""
    if not len(points):
        return np.ones(len(route.s), dtype=bool)
    return np.min(np.stack([np.hypot(*(route.p - c).T) for c in points]), axis=0) >= MIN_CONE_SPACING_M

"""Shared helpers of the sim-io tests: gate cross-sections and a legal route on a map."""
from __future__ import annotations

import numpy as np

from planning.freespace import FreeSpace, block_disc, make_route
from mission.bench.legality import legal_mask
from mission.judge import pair_gates


def gate_sections(fs: FreeSpace, scenario):
    """Per gate: (left, right, wall_a, wall_b, direction, free_beyond_left, free_beyond_right):
    the gate's line extended from each cone outwards to the nearest non-free cell."""
    out = []
    for _, _, g in pair_gates(scenario.cones):
        left, right = np.array([g.left.x, g.left.y]), np.array([g.right.x, g.right.y])
        u = (left - right) / g.width
        (dl,), _ = fs.cross_section(left[None], u[None])
        (dr,), _ = fs.cross_section(right[None], -u[None])
        out.append((left, right, left + u * dl, right - u * dr, g.direction, dl, dr))
    return out


def legal_route(fs: FreeSpace, scenario, secs, n_reversed: int = 0, start=None, cone_clear: float = 0.35):
    """Shortest way through the gates' gaps (flanks closed, the first ``n_reversed`` sections
    closed, every cone kept ``cone_clear`` m clear of, so that the smoothed route stays off them);
    fails the test when there is none."""
    mask = legal_mask(fs, [s[:5] for s in secs], n_reversed)
    for c in scenario.cones:
        block_disc(fs, mask, c.x, c.y, cone_clear)
    sx, sy = start if start is not None else (scenario.start.x, scenario.start.y)
    dist, prev = fs.dijkstra(fs.to_coarse(sx, sy), mask)
    gx, gy = fs.to_coarse(scenario.goal.x, scenario.goal.y)
    assert np.isfinite(dist[gy, gx]), "no legal way to the goal"
    return make_route(fs, fs.path_to(prev, (gx, gy)))


def as_trajectory(route) -> np.ndarray:
    return np.c_[np.arange(len(route.p)) * 0.4, route.p, np.zeros(len(route.p))]

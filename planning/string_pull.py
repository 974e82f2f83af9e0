"""String pulling of a cell path against a :class:`planning.costmap.Costmap`: :func:`prune_path`.

Greedy: from each kept point, the farthest later point whose straight segment is as safe as the
stretch of path it replaces (an exact test of the cells the segment passes through). The same
search runs compiled (``planning/_prune.c``, built at install where a C compiler is; many times
faster) or in numpy (the reference, always there); both keep the same points (tested). Frames:
map frame, metres; cell coordinates inside.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from planning.costmap import LETHAL, Costmap

try:  # the search compiled (planning/_prune.c); optional, built where a C compiler is
    from planning import _prune as _prune_c
except ImportError:  # pragma: no cover - depends on the install
    _prune_c = None


_PROBES = 8


def _clear_batch(cost: np.ndarray, p0: np.ndarray, ends: np.ndarray, limits: np.ndarray,
                 skip_start: bool = False) -> np.ndarray:
    """For segments p0 -> ends[k] (cell coordinates, floats), whether every cell the segment
    passes through is in the grid with cost <= limits[k] (``skip_start``: p0's own cell, which
    every segment shares with the path it replaces, is not checked).

    Exact traversal without sorting: a segment's cells are its end cells plus, for each
    crossing of a grid line, the two cells on either side of the crossing point (at a
    corner crossing this adds a diagonal neighbour: conservative).
    """
    h, w = cost.shape
    m = len(ends)
    x0, y0 = float(p0[0]), float(p0[1])
    ex, ey = ends[:, 0], ends[:, 1]
    dx, dy = ex - x0, ey - y0
    fx0, fy0 = math.floor(x0), math.floor(y0)
    nx = np.abs(np.floor(ex).astype(np.int64) - fx0)
    ny = np.abs(np.floor(ey).astype(np.int64) - fy0)
    cnt = 1 + 2 * nx + 2 * ny
    off = np.cumsum(cnt) - cnt
    cx = np.empty(int(cnt.sum()), dtype=np.int64)
    cy = np.empty_like(cx)
    cx[off] = np.floor(ex).astype(np.int64)
    cy[off] = np.floor(ey).astype(np.int64)
    if nx.any():
        seg = np.repeat(np.arange(m), nx)
        j = np.arange(seg.size) - np.repeat(np.cumsum(nx) - nx, nx)
        k = np.where(dx[seg] > 0, fx0 + 1 + j, fx0 - j)
        yc = np.floor(y0 + dy[seg] * ((k - x0) / dx[seg])).astype(np.int64)
        pos = off[seg] + 1 + 2 * j
        cx[pos], cy[pos] = k - 1, yc
        cx[pos + 1], cy[pos + 1] = k, yc
    if ny.any():
        seg = np.repeat(np.arange(m), ny)
        j = np.arange(seg.size) - np.repeat(np.cumsum(ny) - ny, ny)
        k = np.where(dy[seg] > 0, fy0 + 1 + j, fy0 - j)
        xc = np.floor(x0 + dx[seg] * ((k - y0) / dy[seg])).astype(np.int64)
        pos = off[seg] + 1 + 2 * nx[seg] + 2 * j
        cx[pos], cy[pos] = xc, k - 1
        cx[pos + 1], cy[pos + 1] = xc, k
    inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    c = np.full(cx.size, LETHAL + 1, dtype=np.int64)
    c[inside] = cost[cy[inside], cx[inside]]
    if skip_start and 0 <= fx0 < w and 0 <= fy0 < h:
        c[(cx == fx0) & (cy == fy0)] = 0
    worst = np.maximum.reduceat(c, off)
    if not (0 <= fx0 < w and 0 <= fy0 < h):
        worst[:] = LETHAL + 1
    elif not skip_start:
        worst = np.maximum(worst, int(cost[fy0, fx0]))
    return worst <= limits


def prune_compiled_available() -> bool:
    """Whether the compiled string pulling (``planning._prune``, built at install) is there."""
    return _prune_c is not None


def prune_path(costmap: Costmap, points: np.ndarray, max_cost: Optional[int] = None, *,
               compiled: Optional[bool] = None) -> np.ndarray:
    """Drop intermediate points where a straight segment is as safe as the path it replaces.

    Greedy string pulling: from each kept point, jump to the farthest later point whose
    straight segment crosses no cell costlier than ``max_cost`` (default: the highest cost
    on the replaced stretch of the path after the kept point, so the pruned path never gets
    closer to obstacles than the original; the kept point's own cell is shared and not
    counted, else a costly start -- a robot just past a one-way passage that closed behind
    it -- would license a shortcut as costly anywhere along it, e.g. grazing a corner).
    Endpoints are kept. Returns an (M, 2) array, map frame.

    ``compiled``: the same search in C (``planning._prune``; the same points, much faster);
    None (default) uses it where it was built, True requires it (RuntimeError without), False
    runs the numpy version below. Points that are not finite, or more than 1e12 cells off the
    grid, are a ValueError.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) <= 2:
        return pts.copy()
    res = costmap.resolution
    ox, oy = costmap.origin
    cpts = np.stack([(pts[:, 0] - ox) / res, (pts[:, 1] - oy) / res], axis=1)
    cost = costmap.cost
    if not np.all(np.abs(cpts) < 1e12):
        raise ValueError("prune_path: points must be finite and on or near the grid")
    own = costmap.costs_at_world(pts[:, 0], pts[:, 1]).astype(np.int64)
    if compiled and _prune_c is None:
        raise RuntimeError("planning._prune was not built (a C compiler and Python's headers at install)")
    use_c = _prune_c is not None if compiled is None else compiled
    return pts[(_compiled_keep if use_c else _numpy_keep)(cost, cpts, own, max_cost)]


def _numpy_keep(cost: np.ndarray, cpts: np.ndarray, own: np.ndarray, max_cost: Optional[int]) -> list:
    """Indices prune_path keeps, by the numpy version (the reference; cell coordinates ``cpts``)."""
    last = len(cpts) - 1
    skip = max_cost is None
    keep = [0]
    i = 0
    while i < last:
        if max_cost is None:
            # lim[j - i]: highest cost on i+1..j (lim[0] unused: the next point is accepted)
            lim = np.concatenate([own[i:i + 1], np.maximum.accumulate(own[i + 1:])])
        else:
            lim = np.full(last - i + 1, int(max_cost), dtype=np.int64)
        # gallop: i+1, i+2, i+4, ... and the last point, in one batch
        js = i + (1 << np.arange(int(math.log2(last - i)) + 1))
        js = js[js < last]
        if js.size == 0:
            keep.append(last)
            break
        ok = _clear_batch(cost, cpts[i], cpts[js], lim[js - i], skip)
        ok[0] = True  # the next point of the path itself is always accepted
        bad = np.flatnonzero(~ok)
        if bad.size == 0:
            if _clear_batch(cost, cpts[i], cpts[last:last + 1], lim[last - i:], skip)[0]:
                keep.append(last)
                break
            lo, hi = int(js[-1]), last
        else:
            lo, hi = int(js[bad[0] - 1]), int(js[bad[0]])
        while hi - lo > 1:  # refine with up to 16 probes per batch
            if hi - lo <= _PROBES + 1:
                probe = np.arange(lo + 1, hi)
            else:
                step = (hi - lo) / (_PROBES + 1)           # as np.linspace, without its overhead
                probe = np.array(sorted({int(k * step + lo) for k in range(1, _PROBES + 1)}), dtype=np.int64)
            okp = _clear_batch(cost, cpts[i], cpts[probe], lim[probe - i], skip)
            badp = np.flatnonzero(~okp)
            if badp.size == 0:
                lo = int(probe[-1])
            else:
                hi = int(probe[badp[0]])
                if badp[0] > 0:
                    lo = int(probe[badp[0] - 1])
        keep.append(lo)
        i = lo
    return keep


def _compiled_keep(cost: np.ndarray, cpts: np.ndarray, own: np.ndarray, max_cost: Optional[int]) -> list:
    """Indices prune_path keeps, from ``planning._prune`` (cell coordinates ``cpts``, |x| < 1e12)."""
    c = np.ascontiguousarray(cost, dtype=np.uint8)
    h, w = c.shape
    limit = 0 if max_cost is None else min(max(int(max_cost), -1), LETHAL + 1)  # the same outcome
    return _prune_c.prune_indices(c, h, w, np.ascontiguousarray(cpts, dtype=np.float64),
                                  np.ascontiguousarray(own, dtype=np.int64), len(cpts), limit, max_cost is not None)

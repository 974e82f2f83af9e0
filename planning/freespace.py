"""The map's free space for the scenario generator and the judge's legal route: clearance, a
coarse passable grid (about 0.1 m cells where the robot fits), Dijkstra shortest paths on it,
corridor cross-sections, the smoothed route with its widths, and masks that close lines, discs
and boxes on the coarse grid.
Map frame, metres, radians."""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from planning.distance import distance_transform

ROBOT_CLEARANCE_M = 0.22  # coarse cells where the robot centre may be
COARSE_RES_M = 0.1
STEP_M = 0.1  # route sample spacing


try:  # the Dijkstra search compiled (planning/_dijkstra.c); optional, built where a C compiler is
    from planning import _dijkstra as _dijkstra_c
except ImportError:  # pragma: no cover - depends on the install
    _dijkstra_c = None


def _dijkstra_python(padded: np.ndarray, s: int, c: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`FreeSpace.dijkstra` in Python (the reference): ``padded`` the passable grid with a
    ring of impassable cells, ``s`` the source's flat index, ``c`` and ``d`` the straight and
    diagonal step costs (m)."""
    H, W = padded.shape
    ok = padded.ravel().tolist()
    n = len(ok)
    dist = [math.inf] * n
    prev = [-1] * n
    nbrs = ((1, c), (-1, c), (W, c), (-W, c), (W + 1, d), (W - 1, d), (-W + 1, d), (-W - 1, d))
    dist[s] = 0.0
    heap = [(0.0, s)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        du, u = pop(heap)
        if du > dist[u]:
            continue
        for off, cost in nbrs:
            v = u + off
            if ok[v]:
                nd = du + cost
                if nd < dist[v]:
                    dist[v] = nd
                    prev[v] = u
                    push(heap, (nd, v))
    return np.asarray(dist).reshape(H, W)[1:-1, 1:-1], np.asarray(prev).reshape(H, W)


class FreeSpace:
    """The map's free space for the generator: clearance, a coarse passable grid, Dijkstra,
    corridor cross-sections. Built once per grid (OccupancyGrid of planning.maps)."""

    def __init__(self, grid: Any, clearance: float = ROBOT_CLEARANCE_M):
        self.grid = grid
        self.res = float(grid.resolution)
        self.ox, self.oy = float(grid.origin[0]), float(grid.origin[1])
        self.free = np.asarray(grid.free, dtype=bool) & ~np.asarray(grid.occupied, dtype=bool)
        self.h, self.w = self.free.shape
        edt = distance_transform(np.where(self.free, 255, 0).astype(np.uint8))
        self.clear = np.maximum(edt * self.res - self.res / 2.0, 0.0)  # m to the nearest non-free cell
        k = max(1, int(round(COARSE_RES_M / self.res)))
        self.k = k
        self.cres = k * self.res
        ch, cw = self.h // k, self.w // k
        blocks = self.clear[:ch * k, :cw * k].reshape(ch, k, cw, k)
        self.passable = blocks.min(axis=(1, 3)) >= clearance
        self.ch, self.cw = ch, cw

    # coordinates
    def to_coarse(self, x: float, y: float) -> tuple[int, int]:
        return (int(math.floor((x - self.ox) / self.cres)), int(math.floor((y - self.oy) / self.cres)))

    def coarse_centre(self, ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (self.ox + (np.asarray(ix) + 0.5) * self.cres, self.oy + (np.asarray(iy) + 0.5) * self.cres)

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        ix = np.floor((xy[:, 0] - self.ox) / self.res).astype(int)
        iy = np.floor((xy[:, 1] - self.oy) / self.res).astype(int)
        ok = (ix >= 0) & (ix < self.w) & (iy >= 0) & (iy < self.h)
        out = np.zeros(len(xy))
        out[ok] = self.clear[iy[ok], ix[ok]]
        return out

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        return self.clearance_at(xy) > 0.0

    # shortest paths
    def dijkstra(self, src: tuple[int, int], passable: Optional[np.ndarray] = None, *,
                 compiled: Optional[bool] = None) -> tuple[np.ndarray, np.ndarray]:
        """Distances (m, inf where unreachable) and predecessors (flat index into the grid
        padded by one cell, -1) from the coarse cell ``src`` (ix, iy), 8-connected.

        ``compiled``: the same search in C (``planning._dijkstra``; the same distances and
        predecessors, see _dijkstra.c); None (default) uses it where it was built, True
        requires it (RuntimeError without), False runs the Python version."""
        pas = self.passable if passable is None else passable
        h, w = pas.shape
        W = w + 2
        padded = np.zeros((h + 2, W), dtype=bool)
        padded[1:-1, 1:-1] = pas
        s = (src[1] + 1) * W + (src[0] + 1)
        if not (0 <= src[0] < w and 0 <= src[1] < h) or not padded[src[1] + 1, src[0] + 1]:
            raise ValueError(f"source cell {src} is not passable")
        c, d = self.cres, self.cres * math.sqrt(2.0)
        if compiled and _dijkstra_c is None:
            raise RuntimeError("planning._dijkstra was not built (a C compiler and Python's headers at install)")
        if _dijkstra_c is not None if compiled is None else compiled:
            n = padded.size
            dist = np.empty(n, dtype=np.float64)
            prev = np.empty(n, dtype=np.int64)
            _dijkstra_c.search(padded.view(np.uint8).ravel(), n, W, s, c, d, dist, prev)
            return dist.reshape(h + 2, W)[1:-1, 1:-1], prev.reshape(h + 2, W)
        return _dijkstra_python(padded, s, c, d)

    def path_to(self, prev: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
        """World points (cell centres) of the Dijkstra path ending at the coarse cell ``goal``."""
        W = self.cw + 2
        flat = prev.ravel()
        u = (goal[1] + 1) * W + (goal[0] + 1)
        cells = []
        while u >= 0:
            cells.append(u)
            u = int(flat[u])
        cells.reverse()
        cells_a = np.asarray(cells)
        ix, iy = cells_a % W - 1, cells_a // W - 1
        x, y = self.coarse_centre(ix, iy)
        return np.stack([x, y], axis=1)

    def cross_section(self, p: np.ndarray, n: np.ndarray, max_m: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
        """Free distance (m) from points ``p`` (M, 2) along +n and -n (unit normals (M, 2))."""
        step = self.res / 2.0
        s = np.arange(0.0, max_m + step, step)
        out = []
        for sign in (1.0, -1.0):
            q = p[:, None, :] + sign * n[:, None, :] * s[None, :, None]
            free = self.is_free(q.reshape(-1, 2)).reshape(len(p), len(s))
            first = np.where(free.all(axis=1), len(s) - 1, np.argmin(free, axis=1))
            out.append(s[first])
        return out[0], out[1]


def smooth_route(points: np.ndarray, step: float = STEP_M, window_m: float = 0.7) -> np.ndarray:
    """Resample a polyline every ``step`` m and smooth it (moving average, ends kept)."""
    if len(points) < 2:
        return points.astype(float)
    seg = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(round(s[-1] / step)) + 1)
    t = np.linspace(0.0, s[-1], n)
    pts = np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)
    half = max(1, int(round(window_m / step / 2)))
    if len(pts) > 2 * half + 1:
        ker = np.ones(2 * half + 1) / (2 * half + 1)
        padded = np.vstack([np.repeat(pts[:1], half, 0), pts, np.repeat(pts[-1:], half, 0)])
        sm = np.stack([np.convolve(padded[:, 0], ker, "valid"), np.convolve(padded[:, 1], ker, "valid")], axis=1)
        sm[0], sm[-1] = pts[0], pts[-1]
        pts = sm
    return pts


@dataclass
class Route:
    """Route samples every ~0.1 m with tangents, left normals, corridor widths and centres."""

    p: np.ndarray  # (M, 2)
    s: np.ndarray  # arc length (M,)
    t: np.ndarray  # unit tangents (M, 2)
    n: np.ndarray  # unit left normals (M, 2)
    wl: np.ndarray  # free distance to the left (M,)
    wr: np.ndarray  # free distance to the right (M,)
    straight: np.ndarray  # (M,) bool: direction steady over +-1 m
    stable: np.ndarray  # (M,) bool: width steady over +-0.6 m

    @property
    def length(self) -> float:
        return float(self.s[-1]) if len(self.s) else 0.0

    @property
    def width(self) -> np.ndarray:
        return self.wl + self.wr

    def centre(self, i: int) -> np.ndarray:
        """The corridor centre on the cross-section at sample ``i``."""
        return self.p[i] + self.n[i] * (self.wl[i] - self.wr[i]) / 2.0


def make_route(fs: FreeSpace, raw: np.ndarray) -> Route:
    p = smooth_route(raw)
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    m = len(p)
    lag = max(1, int(round(0.5 / STEP_M)))
    a, b = np.clip(np.arange(m) - lag, 0, m - 1), np.clip(np.arange(m) + lag, 0, m - 1)
    t = p[b] - p[a]
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-9)[:, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    wl, wr = fs.cross_section(p, n)
    k = max(1, int(round(1.0 / STEP_M)))
    ia, ib = np.clip(np.arange(m) - k, 0, m - 1), np.clip(np.arange(m) + k, 0, m - 1)
    straight = np.einsum("ij,ij->i", t[ia], t[ib]) > math.cos(math.radians(12.0))
    w = wl + wr
    j = max(1, int(round(0.6 / STEP_M)))
    stable = np.ones(m, dtype=bool)
    for off in range(-j, j + 1):
        idx = np.clip(np.arange(m) + off, 0, m - 1)
        stable &= np.abs(w[idx] - w) < 0.25
    return Route(p, s, t, n, wl, wr, straight, stable)



def block_line(fs: FreeSpace, mask: np.ndarray, a: np.ndarray, b: np.ndarray, extend: float = 0.3,
                extend_b: bool = True) -> None:
    """Close the line a-b on a coarse mask, in place, extended by ``extend`` beyond a (and b
    when ``extend_b``) so that it reaches into the walls."""
    import cv2
    d = (b - a) / max(float(np.hypot(*(b - a))), 1e-9)
    a2, b2 = a - d * extend, b + d * (extend if extend_b else 0.0)
    pa = fs.to_coarse(*a2)
    pb = fs.to_coarse(*b2)
    img = mask.astype(np.uint8)
    cv2.line(img, pa, pb, 0, 2)
    mask[:] = img.astype(bool)


def block_disc(fs: FreeSpace, mask: np.ndarray, x: float, y: float, r: float) -> None:
    ys, xs = np.mgrid[0:fs.ch, 0:fs.cw]
    cx, cy = fs.coarse_centre(xs, ys)
    mask &= ~((cx - x) ** 2 + (cy - y) ** 2 <= r * r)


def block_box(fs: FreeSpace, mask: np.ndarray, box: tuple, pad: float) -> None:
    ys, xs = np.mgrid[0:fs.ch, 0:fs.cw]
    cx, cy = fs.coarse_centre(xs, ys)
    x0, y0, x1, y1 = box
    dx = np.maximum(np.maximum(x0 - cx, cx - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - cy, cy - y1), 0.0)
    mask &= ~(dx * dx + dy * dy <= pad * pad)


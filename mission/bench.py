"""Batch runs (`cone-mission bench`): random scenarios on a map, run in parallel, one table.

The generator (:func:`generate_scenario`) works on the map's free space only:

- a coarse grid (about 0.1 m) of cells where the robot fits (clearance >= 0.22 m to any
  non-free cell); shortest paths on it by Dijkstra (8-connected, sqrt(2) diagonals),
  smoothed; the route is the shortest path from start to goal;
- start and goal far apart (goal among the cells farthest from the start along the way);
- corridor cross-sections along the route (free distance to both sides, perpendicular to a
  straight stretch of the route, stable over +-0.6 m): gates span them (0.9-2.5 m wide, cones
  near the walls), legal direction along the route; single cones and slaloms keep room on
  their required side; a reversed gate (a one-way door against the route) goes only where
  closing that cross-section leaves a detour, and the route is then the detour;
- static obstacles against a wall and moving obstacles crossing the route, never closing the
  only way; kidnaps to random free poses from which the goal stays legally reachable (checked
  on the graph of free regions cut by the gates, each gate a one-way edge).

:func:`run_bench` runs the scenarios in worker processes (``mission.sim.run.run_scenario``
or an injected runner) and :func:`format_table` prints success rate, rule violations,
collisions, kidnaps recovered, mean time and time against the shortest possible (shortest
route length / 0.26 m/s), and failures by reason. Map frame, metres, radians, sim seconds.
"""
from __future__ import annotations

import heapq
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from mission.scenario import Kidnap, Obstacle, Scenario
from planning.geometry import Pose2D, wrap_angle
from planning.rules import Cone

MAX_SPEED = 0.26  # m/s, the seed's velocity smoother: "shortest possible" time = length / this
ROBOT_CLEARANCE_M = 0.22  # coarse cells where the robot centre may be
COARSE_RES_M = 0.1
STEP_M = 0.1  # route sample spacing
MIN_CONE_SPACING_M = 2.7  # cones of different features never pair into a gate (max 2.5 m)
LEFT_COLOURS = ("red", "orange")
RIGHT_COLOURS = ("yellow", "blue")

Runner = Callable[..., dict]


# ------------------------------------------------------------------------------ free space
class FreeSpace:
    """The map's free space for the generator: clearance, a coarse passable grid, Dijkstra,
    corridor cross-sections. Built once per grid (OccupancyGrid of planning.maps)."""

    def __init__(self, grid: Any, clearance: float = ROBOT_CLEARANCE_M):
        import cv2
        self.grid = grid
        self.res = float(grid.resolution)
        self.ox, self.oy = float(grid.origin[0]), float(grid.origin[1])
        self.free = np.asarray(grid.free, dtype=bool) & ~np.asarray(grid.occupied, dtype=bool)
        self.h, self.w = self.free.shape
        edt = cv2.distanceTransform(np.where(self.free, 255, 0).astype(np.uint8), cv2.DIST_L2,
                                    cv2.DIST_MASK_PRECISE)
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
    def dijkstra(self, src: tuple[int, int], passable: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
        """Distances (m, inf where unreachable) and predecessors (flat index, -1) from ``src``."""
        pas = self.passable if passable is None else passable
        h, w = pas.shape
        W = w + 2
        padded = np.zeros((h + 2, W), dtype=bool)
        padded[1:-1, 1:-1] = pas
        ok = padded.ravel().tolist()
        n = len(ok)
        dist = [math.inf] * n
        prev = [-1] * n
        c, d = self.cres, self.cres * math.sqrt(2.0)
        nbrs = ((1, c), (-1, c), (W, c), (-W, c), (W + 1, d), (W - 1, d), (-W + 1, d), (-W - 1, d))
        s = (src[1] + 1) * W + (src[0] + 1)
        if not (0 <= src[0] < w and 0 <= src[1] < h) or not ok[s]:
            raise ValueError(f"source cell {src} is not passable")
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
        dist_a = np.asarray(dist).reshape(h + 2, W)[1:-1, 1:-1]
        prev_a = np.asarray(prev).reshape(h + 2, W)
        return dist_a, prev_a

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


def _smooth_route(points: np.ndarray, step: float = STEP_M, window_m: float = 0.7) -> np.ndarray:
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
    p = _smooth_route(raw)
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


# ------------------------------------------------------------------------------ generator
@dataclass
class Generated:
    """A generated scenario and what the generator knows about it."""

    scenario: Scenario
    shortest_m: float  # length of the shortest legal route start -> goal (m)
    route: np.ndarray  # (M, 2) that route
    features: dict = field(default_factory=dict)  # counts: gates, reversed_gates, singles, slaloms, ...
    gate_sections: list = field(default_factory=list)  # (left_cone, right_cone, wall_a, wall_b, route_dir)

    @property
    def shortest_time_s(self) -> float:
        return self.shortest_m / MAX_SPEED


class _Placer:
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


def _sample_index(rng: np.random.Generator, mask: np.ndarray) -> Optional[int]:
    idx = np.nonzero(mask)[0]
    return int(rng.choice(idx)) if len(idx) else None


def _gate_at(route: Route, i: int, rng: np.random.Generator) -> Optional[tuple[np.ndarray, np.ndarray]]:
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


def _section_ends(route: Route, i: int) -> tuple[np.ndarray, np.ndarray]:
    return route.p[i] + route.n[i] * route.wl[i], route.p[i] - route.n[i] * route.wr[i]


def _block_line(fs: FreeSpace, mask: np.ndarray, a: np.ndarray, b: np.ndarray, extend: float = 0.3,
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


def _block_disc(fs: FreeSpace, mask: np.ndarray, x: float, y: float, r: float) -> None:
    ys, xs = np.mgrid[0:fs.ch, 0:fs.cw]
    cx, cy = fs.coarse_centre(xs, ys)
    mask &= ~((cx - x) ** 2 + (cy - y) ** 2 <= r * r)


def _block_box(fs: FreeSpace, mask: np.ndarray, box: tuple, pad: float) -> None:
    ys, xs = np.mgrid[0:fs.ch, 0:fs.cw]
    cx, cy = fs.coarse_centre(xs, ys)
    x0, y0, x1, y1 = box
    dx = np.maximum(np.maximum(x0 - cx, cx - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - cy, cy - y1), 0.0)
    mask &= ~(dx * dx + dy * dy <= pad * pad)


def _legal_mask(fs: FreeSpace, gate_sections: Sequence, n_reversed: int) -> np.ndarray:
    """Coarse passable cells of a legal route: cones kept clear of (disc 0.25 m), every gate's
    outer flanks closed (cone to wall), the first ``n_reversed`` sections (reversed gates) closed."""
    mask = fs.passable.copy()
    for g, (left, right, wa, wb, _) in enumerate(gate_sections):
        if g < n_reversed:
            _block_line(fs, mask, wa, wb)
            continue
        for wall in (wa, wb):
            cone = left if np.hypot(*(wall - left)) < np.hypot(*(wall - right)) else right
            _block_line(fs, mask, wall, cone, extend_b=False)
        for cone in (left, right):
            _block_disc(fs, mask, cone[0], cone[1], 0.25)
    return mask


def _crosses(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Does the polyline cross the segment a-b?"""
    d = b - a
    side = (path[:, 0] - a[0]) * d[1] - (path[:, 1] - a[1]) * d[0]
    for j in np.nonzero(np.sign(side[:-1]) * np.sign(side[1:]) < 0)[0]:
        p, q = path[j], path[j + 1]
        f = side[j] / (side[j] - side[j + 1])
        x = p + f * (q - p)
        t = float(np.dot(x - a, d) / np.dot(d, d))
        if 0.0 <= t <= 1.0:
            return True
    return False


def legal_reachability(fs: FreeSpace, gates: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]],
                       obstacles: Sequence[Obstacle]) -> Callable[[np.ndarray, np.ndarray], bool]:
    """A test ``reach(a_xy, b_xy)``: can the robot get from a to b legally?

    Free space is cut along every gate's cross-section (``(left, right, wall_a, wall_b,
    direction)``) and around static obstacles; each gate joins the region before it to the
    region after it in its legal direction only.
    """
    import cv2
    mask = fs.passable.copy()
    for ob in obstacles:
        if ob.box is not None:
            _block_box(fs, mask, ob.box, ROBOT_CLEARANCE_M)
        elif not ob.moving:
            _block_disc(fs, mask, ob.circle[0], ob.circle[1], ob.circle[2] + ROBOT_CLEARANCE_M)
    for _, _, wa, wb, _ in gates:
        _block_line(fs, mask, wa, wb)
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)

    def label(xy: np.ndarray) -> int:
        ix, iy = fs.to_coarse(float(xy[0]), float(xy[1]))
        if 0 <= ix < fs.cw and 0 <= iy < fs.ch:
            return int(labels[iy, ix])
        return 0

    def label_near(xy: np.ndarray, d: np.ndarray) -> int:
        for k in np.arange(0.2, 1.6, 0.1):
            lab = label(xy + d * k)
            if lab:
                return lab
        return 0

    edges: dict[int, set[int]] = {}
    for left, right, _, _, direction in gates:
        mid = (left + right) / 2.0
        d = np.array([math.cos(direction), math.sin(direction)])
        a, b = label_near(mid, -d), label_near(mid, d)
        if a and b and a != b:
            edges.setdefault(a, set()).add(b)

    def reach(a_xy: np.ndarray, b_xy: np.ndarray) -> bool:
        la = label(np.asarray(a_xy, float))
        lb = label(np.asarray(b_xy, float))
        if not la or not lb:
            return False
        seen, todo = {la}, [la]
        while todo:
            u = todo.pop()
            if u == lb:
                return True
            for v in edges.get(u, ()):
                if v not in seen:
                    seen.add(v)
                    todo.append(v)
        return False

    return reach


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) from point p to the segment a-b."""
    ab = b - a
    f = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.hypot(*(p - (a + f * ab))))


def _r3(v: float) -> float:
    return round(float(v), 3)


def _yaw_deg_rounded(yaw: float) -> float:
    """A yaw (rad) rounded to whole degrees, so the YAML reads cleanly."""
    return wrap_angle(math.radians(round(math.degrees(yaw))))


def generate_scenario(grid: Any, map_path: Optional[Union[str, Path]], rng: np.random.Generator,
                      seed: int = 0, fs: Optional[FreeSpace] = None, tries: int = 20) -> Generated:
    """One random scenario on ``grid`` (see the module docstring). Deterministic given ``rng``."""
    fs = fs or FreeSpace(grid)
    ys, xs = np.nonzero(fs.passable)
    if len(xs) == 0:
        raise ValueError("the map has no free space where the robot fits")
    cx, cy = fs.coarse_centre(xs, ys)
    roomy = fs.clearance_at(np.stack([cx, cy], axis=1)) >= 0.45
    diag = math.hypot(fs.w * fs.res, fs.h * fs.res)
    best = None
    for _ in range(tries):
        i = int(rng.choice(np.nonzero(roomy)[0])) if roomy.any() else int(rng.integers(len(xs)))
        src = (int(xs[i]), int(ys[i]))
        dist, prev = fs.dijkstra(src)
        d = dist[ys, xs]
        finite = np.isfinite(d)
        far = finite & roomy & (d >= 0.7 * np.max(d[finite])) & \
            (np.hypot(cx - cx[i], cy - cy[i]) >= 0.25 * diag)
        if not far.any():
            continue
        j = int(rng.choice(np.nonzero(far)[0]))
        best = (i, j, prev)
        break
    if best is None:
        raise ValueError("found no start and goal far apart on this map")
    i, j, prev = best
    start_xy = np.array([cx[i], cy[i]])
    goal_xy = np.array([cx[j], cy[j]])
    raw = fs.path_to(prev, (int(xs[j]), int(ys[j])))
    route = make_route(fs, raw)
    features: Counter = Counter()
    cones: list[Cone] = []
    gate_sections: list = []

    # a reversed gate across the route, where closing that cross-section leaves a detour
    if rng.random() < 0.35:
        mask = route.straight & route.stable & (route.width <= 3.3) & (route.width >= 1.2)
        mask &= (route.s > 0.2 * route.length) & (route.s < 0.8 * route.length)
        for _ in range(6):
            k = _sample_index(rng, mask)
            if k is None:
                break
            pos = _gate_at(route, k, rng)
            if pos is None:
                mask[k] = False
                continue
            wa, wb = _section_ends(route, k)
            blocked = fs.passable.copy()
            _block_line(fs, blocked, wa, wb)
            dist2, prev2 = fs.dijkstra(fs.to_coarse(*start_xy), blocked)
            gcell = fs.to_coarse(*goal_xy)
            if not np.isfinite(dist2[gcell[1], gcell[0]]):
                mask[max(0, k - 15):k + 15] = False  # the only way: no reversed gate here
                continue
            left_pos, right_pos = pos  # w.r.t. the route; reversed: the left-side colour on the right
            cones.append(Cone(float(right_pos[0]), float(right_pos[1]), str(rng.choice(LEFT_COLOURS))))
            cones.append(Cone(float(left_pos[0]), float(left_pos[1]), str(rng.choice(RIGHT_COLOURS))))
            rdir = math.atan2(route.t[k][1], route.t[k][0])
            gate_sections.append((right_pos, left_pos, wa, wb, wrap_angle(rdir + math.pi)))
            features["reversed_gates"] += 1
            route = make_route(fs, fs.path_to(prev2, gcell))
            break

    placer = _Placer(route, reserved=[np.array([c.x, c.y]) for c in cones])
    # placements away from the reversed gate
    if cones:
        far_from = np.min(np.stack([np.hypot(*(route.p - np.array([c.x, c.y])).T) for c in cones]), axis=0)
        usable = far_from >= MIN_CONE_SPACING_M
    else:
        usable = np.ones(len(route.s), dtype=bool)

    spans: list[tuple[np.ndarray, np.ndarray]] = []  # slalom extent (first, last cone)

    def reserve(k: int, half: float) -> bool:
        s0, s1 = route.s[k] - half, route.s[k] + half
        if not placer.free_interval(s0, s1):
            return False
        placer.intervals.append((s0, s1))
        return True

    def single_cone(k: int, colour: str, offset: Optional[float] = None) -> Optional[np.ndarray]:
        half = route.width[k] / 2.0
        keep_left = colour in LEFT_COLOURS
        # room on the passing side >= 0.8 m beyond the cone's base; the cone >= 0.15 m from the wall
        lo, hi = -0.35, 0.35
        if keep_left:
            lo = max(lo, 0.8 + 0.075 - half)
        else:
            hi = min(hi, half - 0.8 - 0.075)
        lo, hi = max(lo, -(half - 0.15)), min(hi, half - 0.15)
        if lo > hi:
            return None
        o = float(rng.uniform(lo, hi)) if offset is None else offset
        if not lo <= o <= hi:
            return None
        return route.centre(k) + route.n[k] * o

    # a slalom: 3 cones 2.8 m apart, alternating sides of the centre line
    if rng.random() < 0.7:
        gap = int(round(2.8 / STEP_M))
        m = len(route.s)
        ok = usable & route.straight & route.stable & (route.width >= 1.6) & (route.width <= 3.5)
        run_ok = np.zeros(m, dtype=bool)
        span = 2 * gap
        if m > span:  # each cone on a steady corridor stretch, the whole slalom nearly straight
            k = np.arange(m - span)
            w = route.width
            run_ok[k] = (ok[k] & ok[k + gap] & ok[k + span]
                         & (np.maximum.reduce([w[k], w[k + gap], w[k + span]])
                            - np.minimum.reduce([w[k], w[k + gap], w[k + span]]) < 0.3)  # one corridor
                         & (np.einsum("ij,ij->i", route.t[k], route.t[k + span]) > math.cos(math.radians(25.0))))
        for _ in range(10):
            k = _sample_index(rng, run_ok)
            if k is None:
                break
            run_ok[k] = False
            first_left = bool(rng.random() < 0.5)
            placed = []
            for c in range(3):
                kk = k + c * gap
                on_left = first_left ^ (c % 2 == 1)
                colour = str(rng.choice(LEFT_COLOURS if on_left else RIGHT_COLOURS))
                xy = single_cone(kk, colour, offset=0.35 if on_left else -0.35)
                if xy is None:
                    placed = None
                    break
                placed.append((xy, colour))
            if not placed or not all(placer.cone_ok(xy) for xy, _ in placed):
                continue
            s0, s1 = route.s[k] - 1.5, route.s[k + span] + 1.5
            if not placer.free_interval(s0, s1):
                continue
            placer.intervals.append((s0, s1))
            spans.append((placed[0][0], placed[-1][0]))
            for xy, colour in placed:
                cones.append(Cone(float(xy[0]), float(xy[1]), colour))
                placer.cones.append(xy)
            features["slaloms"] += 1
            break

    # gates across corridors, legal along the route
    n_gates = int(rng.integers(1, 4))
    mask = usable & route.straight & route.stable & (route.width <= 3.3) & (route.width >= 1.2)
    for _ in range(n_gates * 8):
        if features["gates"] >= n_gates:
            break
        k = _sample_index(rng, mask)
        if k is None:
            break
        mask[k] = False
        pos = _gate_at(route, k, rng)
        if pos is None:
            continue
        left_pos, right_pos = pos
        if not (placer.cone_ok(left_pos) and placer.cone_ok(right_pos)):
            continue
        if not reserve(k, 1.5):
            continue
        cones.append(Cone(float(left_pos[0]), float(left_pos[1]), str(rng.choice(LEFT_COLOURS))))
        cones.append(Cone(float(right_pos[0]), float(right_pos[1]), str(rng.choice(RIGHT_COLOURS))))
        placer.cones += [left_pos, right_pos]
        wa, wb = _section_ends(route, k)
        gate_sections.append((left_pos, right_pos, wa, wb, math.atan2(route.t[k][1], route.t[k][0])))
        features["gates"] += 1

    # the legal route: through the gates' gaps (flanks closed, cones kept clear of, reversed gates
    # closed); a gate the legal route does not cross is taken away again
    n_reversed = features["reversed_gates"]
    for _ in range(4):
        mask = _legal_mask(fs, gate_sections, n_reversed)
        dist3, prev3 = fs.dijkstra(fs.to_coarse(*start_xy), mask)
        gcell = fs.to_coarse(*goal_xy)
        legal = list(range(n_reversed, len(gate_sections)))
        if not np.isfinite(dist3[gcell[1], gcell[0]]):
            drop = legal[-1:]  # cannot happen with gap >= 0.9 m; be safe
        else:
            route = make_route(fs, fs.path_to(prev3, gcell))
            drop = [g for g in legal if not _crosses(route.p, gate_sections[g][0], gate_sections[g][1])]
        if not drop:
            break
        for g in sorted(drop, reverse=True):
            left_pos, right_pos = gate_sections[g][:2]
            cones = [c for c in cones if not (np.hypot(c.x - left_pos[0], c.y - left_pos[1]) < 1e-9
                                              or np.hypot(c.x - right_pos[0], c.y - right_pos[1]) < 1e-9)]
            del gate_sections[g]
            features["gates"] -= 1
    placer = _Placer(route, reserved=[np.array([c.x, c.y]) for c in cones])
    for left_pos, right_pos, *_ in gate_sections[n_reversed:]:
        k = int(np.argmin(np.hypot(*(route.p - (left_pos + right_pos) / 2.0).T)))
        placer.intervals.append((route.s[k] - 1.5, route.s[k] + 1.5))
    for a, b in spans:  # the slalom, on the new route
        ka = int(np.argmin(np.hypot(*(route.p - a).T)))
        kb = int(np.argmin(np.hypot(*(route.p - b).T)))
        placer.intervals.append((route.s[min(ka, kb)] - 1.5, route.s[max(ka, kb)] + 1.5))
    if n_reversed:
        rev = np.array([c for sec in gate_sections[:n_reversed] for c in sec[:2]])
        usable = np.min(np.stack([np.hypot(*(route.p - c).T) for c in rev]), axis=0) >= MIN_CONE_SPACING_M
    else:
        usable = np.ones(len(route.s), dtype=bool)

    obstacles: list[Obstacle] = []

    def far_from_cones(xy: np.ndarray, d: float) -> bool:
        return all(math.hypot(c.x - xy[0], c.y - xy[1]) >= d for c in cones)

    # a moving obstacle crossing the route, ping-pong from wall to wall
    if rng.random() < 0.8:
        mask = usable & route.stable & (route.width >= 1.8)
        for _ in range(12):
            k = _sample_index(rng, mask)
            if k is None:
                break
            mask[k] = False
            r = float(rng.uniform(0.15, 0.3))
            half = min(route.width[k] / 2.0, 2.5) - r - 0.15
            a = route.centre(k) + route.n[k] * half
            b = route.centre(k) - route.n[k] * half
            seg_mid = (a + b) / 2.0
            if not far_from_cones(seg_mid, half + r + 0.6) or min(np.hypot(*(seg_mid - start_xy)),
                                                                  np.hypot(*(seg_mid - goal_xy))) < half + 2.0:
                continue
            if not reserve(k, 1.5):
                continue
            obstacles.append(Obstacle(circle=(_r3(a[0]), _r3(a[1]), _r3(r)), path=((_r3(b[0]), _r3(b[1])),),
                                      speed=_r3(rng.uniform(0.15, 0.35))))
            features["moving_obstacles"] += 1
            placer.cones.append(seg_mid)  # no cone placed later comes close to its track
            break

    # single cones
    for _ in range(int(rng.integers(0, 3))):
        mask = usable & route.straight & route.stable & (route.width >= 1.4) & (route.width <= 3.5)
        for _ in range(8):
            k = _sample_index(rng, mask)
            if k is None:
                break
            mask[k] = False
            colour = str(rng.choice(LEFT_COLOURS + RIGHT_COLOURS + ("green",), p=[0.3, 0.1, 0.3, 0.2, 0.1]))
            xy = single_cone(k, colour if colour != "green" else "red")
            if xy is None or not placer.cone_ok(xy) or not reserve(k, 1.5):
                continue
            cones.append(Cone(float(xy[0]), float(xy[1]), colour))
            placer.cones.append(xy)
            features["single_cones"] += 1
            break

    # static obstacles against a wall of the route, leaving >= 1.0 m
    for _ in range(int(rng.integers(0, 3))):
        mask = usable & route.stable & (route.width >= 1.6)
        for _ in range(8):
            k = _sample_index(rng, mask)
            if k is None:
                break
            mask[k] = False
            r = float(rng.uniform(0.15, 0.35))
            w = route.width[k]
            if w - 2 * r - 0.05 < 1.0:
                continue
            side = 1.0 if rng.random() < 0.5 else -1.0
            c = route.centre(k) + route.n[k] * side * (w / 2.0 - r - 0.05)
            if not far_from_cones(c, r + 1.0) or np.hypot(*(c - start_xy)) < 1.5 or np.hypot(*(c - goal_xy)) < 1.5:
                continue
            if any(_segment_distance(c, np.array(o.circle[:2]), np.array(o.path[0])) < r + o.circle[2] + 1.0
                   for o in obstacles if o.moving):
                continue
            if not reserve(k, 1.0):
                continue
            if rng.random() < 0.5:
                obstacles.append(Obstacle(circle=(_r3(c[0]), _r3(c[1]), _r3(r))))
            else:
                obstacles.append(Obstacle(box=(_r3(c[0] - r), _r3(c[1] - r), _r3(c[0] + r), _r3(c[1] + r))))
            features["static_obstacles"] += 1
            break

    reach = legal_reachability(fs, gate_sections, obstacles)
    if not reach(start_xy, goal_xy):  # a static obstacle closed the way: drop them
        obstacles = [o for o in obstacles if o.moving]
        features["static_obstacles"] = 0
        reach = legal_reachability(fs, gate_sections, obstacles)

    # kidnaps to random free poses, the goal still legally reachable from there
    kidnaps: list[Kidnap] = []
    n_kid = int(rng.choice([0, 1, 2], p=[0.45, 0.45, 0.1]))
    t_route = route.length / MAX_SPEED
    moving_segs = [(np.array(o.circle[:2]), np.array(o.path[0]), o.circle[2]) for o in obstacles if o.moving]

    def landing_ok(xy: np.ndarray) -> bool:
        # 2 m from cones: the relocalize circle after a sensed kidnap stays out of their pass range
        if fs.clearance_at(xy)[0] < 0.45 or not far_from_cones(xy, 2.0):
            return False
        for o in obstacles:
            if o.moving:
                continue
            ox, oy = o.position_at(0.0)
            rr = o.circle[2] if o.circle is not None else 0.5 * math.hypot(o.box[2] - o.box[0], o.box[3] - o.box[1])
            if math.hypot(xy[0] - ox, xy[1] - oy) < rr + 1.0:
                return False
        for a, b, rr in moving_segs:
            if _segment_distance(xy, a, b) < rr + 1.5:
                return False
        return bool(np.hypot(*(xy - goal_xy)) >= 2.0) and reach(xy, goal_xy)

    t_next = 20.0
    for _ in range(n_kid):
        t_hi = max(t_next + 5.0, 0.6 * t_route)
        at = round(float(rng.uniform(t_next, t_hi)), 1)
        for _ in range(30):
            if rng.random() < 0.5:
                k = int(rng.integers(0, len(route.s)))
                xy = route.centre(k) + route.n[k] * float(rng.uniform(-0.3, 0.3))
            else:
                q = int(rng.integers(len(xs)))
                xy = np.array([cx[q], cy[q]]) + rng.uniform(-0.04, 0.04, 2)
            if landing_ok(xy):
                yaw = _yaw_deg_rounded(float(rng.uniform(-math.pi, math.pi)))
                kidnaps.append(Kidnap(at=at, to=Pose2D(_r3(xy[0]), _r3(xy[1]), yaw),
                                      sensed=bool(rng.random() < 0.8), lift_s=3.0))
                features["kidnaps"] += 1
                break
        t_next = at + 30.0

    start_dir = math.atan2(route.t[0][1], route.t[0][0])
    start = Pose2D(_r3(start_xy[0]), _r3(start_xy[1]),
                   _yaw_deg_rounded(start_dir + float(rng.uniform(-math.pi / 3, math.pi / 3))))
    goal_dir = math.atan2(route.t[-1][1], route.t[-1][0])
    goal = Pose2D(_r3(goal_xy[0]), _r3(goal_xy[1]), _yaw_deg_rounded(goal_dir))
    cones = [Cone(_r3(c.x), _r3(c.y), c.colour) for c in cones]
    time_limit = float(round(max(300.0, 4.0 * t_route + 120.0 * (1 + len(kidnaps))), -1))
    scenario = Scenario(start=start, goal=goal, map_path=Path(map_path).resolve() if map_path else None,
                        cones=cones, obstacles=obstacles, kidnaps=kidnaps, time_limit=time_limit, seed=int(seed))
    return Generated(scenario, route.length, route.p, dict(features), gate_sections)


# ------------------------------------------------------------------------------ running
_WORKER: dict = {}


def _worker_freespace(map_path: Optional[str]) -> tuple[Any, FreeSpace]:
    key = str(map_path)
    if key not in _WORKER:
        from planning.maps import default_map_path, load_map
        grid = load_map(map_path or default_map_path())
        _WORKER[key] = (grid, FreeSpace(grid))
    return _WORKER[key]


def default_runner(scenario: Scenario, seed: int, out_dir: Optional[Path], quiet: bool = True) -> dict:
    """The simulator's mission loop (mission.sim.run.run_scenario)."""
    from mission.sim.run import run_scenario
    return run_scenario(scenario, seed, out_dir, quiet=quiet)


def scenario_seed(base_seed: int, index: int) -> int:
    return int(base_seed) * 1000 + int(index)


def _job(args: tuple) -> dict:
    index, map_path, base_seed, out_root, runner = args
    grid, fs = _worker_freespace(map_path)
    seed = scenario_seed(base_seed, index)
    row: dict = {"index": index, "seed": seed}
    try:
        gen = generate_scenario(grid, map_path, np.random.default_rng([int(base_seed), int(index)]), seed=seed, fs=fs)
    except ValueError as err:
        row.update(success=False, reason="generator_error", error=str(err))
        return row
    row.update(shortest_m=round(gen.shortest_m, 3), shortest_time_s=round(gen.shortest_time_s, 2),
               features=gen.features)
    tmp = None
    if out_root is not None:
        out_dir = Path(out_root) / f"run_{index:03d}"
    else:
        tmp = tempfile.mkdtemp(prefix="cone-bench-")
        out_dir = Path(tmp)
    t0 = time.perf_counter()
    try:
        summary = dict(runner(gen.scenario, seed, out_dir, quiet=True) or {})
    except Exception as err:  # one broken run must not end the batch
        summary = {"success": False, "reason": "error", "error": f"{type(err).__name__}: {err}"}
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    row["wall_time_s"] = round(time.perf_counter() - t0, 3)
    for key in ("success", "reason", "sim_time_s", "cone_violations", "collisions", "kidnaps",
                "kidnaps_recovered", "gates_passed", "error"):
        if key in summary:
            row[key] = summary[key]
    row["success"] = bool(row.get("success", False))
    row.setdefault("reason", "error")
    if row["success"] and row.get("sim_time_s"):
        row["time_ratio"] = round(float(row["sim_time_s"]) / max(gen.shortest_time_s, 1e-9), 3)
    return row


def failure_reason(row: dict) -> str:
    """Why a run failed: its summary reason, or what spoiled a run that reached the goal."""
    reason = str(row.get("reason"))
    if reason == "goal_reached":
        bad = [what for what, key in (("violations", "cone_violations"), ("collisions", "collisions"))
               if int(row.get(key, 0) or 0)]
        return "goal_reached_with_" + "_and_".join(bad) if bad else "goal_reached_not_success"
    return reason


@dataclass
class BenchResult:
    map: str
    seed: int
    jobs: int
    rows: list[dict]
    wall_time_s: float

    def aggregate(self) -> dict:
        rows = self.rows
        n = len(rows)
        ok = [r for r in rows if r.get("success")]
        viol = [int(r.get("cone_violations", 0) or 0) for r in rows]
        coll = [int(r.get("collisions", 0) or 0) for r in rows]
        kid = sum(int(r.get("kidnaps", 0) or 0) for r in rows)
        recovered = sum(int(r["kidnaps_recovered"]) if "kidnaps_recovered" in r
                        else (int(r.get("kidnaps", 0) or 0) if r.get("success") else 0) for r in rows)
        times = [float(r["sim_time_s"]) for r in ok if r.get("sim_time_s") is not None]
        ratios = [float(r["time_ratio"]) for r in ok if r.get("time_ratio") is not None]
        fails = Counter(failure_reason(r) for r in rows if not r.get("success"))
        return {
            "map": self.map, "scenarios": n, "seed": self.seed, "jobs": self.jobs,
            "wall_time_s": round(self.wall_time_s, 2),
            "successes": len(ok), "success_rate": round(len(ok) / n, 4) if n else 0.0,
            "cone_violations": sum(viol), "runs_with_violations": sum(1 for v in viol if v),
            "collisions": sum(coll), "runs_with_collisions": sum(1 for c in coll if c),
            "kidnaps": kid, "kidnaps_recovered": recovered,
            "mean_sim_time_s": round(float(np.mean(times)), 2) if times else None,
            "mean_time_ratio": round(float(np.mean(ratios)), 3) if ratios else None,
            "median_time_ratio": round(float(np.median(ratios)), 3) if ratios else None,
            "failures_by_reason": dict(sorted(fails.items(), key=lambda kv: (-kv[1], kv[0]))),
        }

    def to_json(self) -> str:
        return json.dumps({**self.aggregate(), "runs": self.rows}, indent=2)


class _Progress:
    """A one-line progress bar on stderr (a line per 10 % when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = self.ok = 0
        self._last_decile = -1

    def update(self, row: dict) -> None:
        self.done += 1
        self.ok += bool(row.get("success"))
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else 0.0
        width = 30
        fill = int(round(width * self.done / max(self.total, 1)))
        line = (f"bench [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total}  ok {self.ok}  "
                f"failed {self.done - self.ok}  {el:.0f} s elapsed, eta {eta:.0f} s")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done == self.total else ""))
            self.stream.flush()
        else:
            decile = int(10 * self.done / max(self.total, 1))
            if decile != self._last_decile or self.done == self.total:
                self._last_decile = decile
                self.stream.write(line + "\n")
                self.stream.flush()


def run_bench(map_path: Optional[Union[str, Path]] = None, scenarios: int = 50, seed: int = 1,
              jobs: Optional[int] = None, runner: Optional[Runner] = None,
              out_root: Optional[Union[str, Path]] = None, progress: bool = True) -> BenchResult:
    """Generate and run ``scenarios`` random scenarios on the map in ``jobs`` processes.

    ``runner(scenario, seed, out_dir, quiet=True) -> summary dict`` (default: the simulator).
    ``out_root``: keep every run folder there (``run_000`` ...); else temporary folders.
    Rows come back in scenario order; the result is the same for any ``jobs``.
    """
    from planning.maps import default_map_path, load_map
    map_path = str(Path(map_path).resolve()) if map_path else str(Path(default_map_path()).resolve())
    load_map(map_path)  # bad map: MapError before any process starts
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    runner = runner or default_runner
    if out_root is not None:
        Path(out_root).mkdir(parents=True, exist_ok=True)
    tasks = [(i, map_path, int(seed), str(out_root) if out_root is not None else None, runner)
             for i in range(int(scenarios))]
    bar = _Progress(len(tasks), progress)
    t0 = time.perf_counter()
    rows = []
    if jobs == 1 or len(tasks) <= 1:
        for task in tasks:
            row = _job(task)
            rows.append(row)
            bar.update(row)
    else:
        import multiprocessing as mp
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        with ctx.Pool(min(jobs, len(tasks))) as pool:
            for row in pool.imap_unordered(_job, tasks):
                rows.append(row)
                bar.update(row)
    rows.sort(key=lambda r: r["index"])
    return BenchResult(map_path, int(seed), jobs, rows, time.perf_counter() - t0)


def format_table(result: BenchResult) -> str:
    """The bench table for people."""
    a = result.aggregate()
    n = a["scenarios"]

    def pct(k: int) -> str:
        return f"{100.0 * k / n:.1f} %" if n else "-"

    lines = [
        f"cone-mission bench: {n} scenarios on {Path(a['map']).name}, seed {a['seed']}, "
        f"{a['jobs']} jobs, {a['wall_time_s']:.1f} s wall",
        f"  {'success':<28}{a['successes']}/{n}  ({pct(a['successes'])})",
        f"  {'rule violations':<28}{a['cone_violations']}  (in {a['runs_with_violations']} runs)",
        f"  {'collisions':<28}{a['collisions']}  (in {a['runs_with_collisions']} runs)",
        f"  {'kidnaps recovered':<28}{a['kidnaps_recovered']}/{a['kidnaps']}",
    ]
    if a["mean_sim_time_s"] is not None:
        lines.append(f"  {'mean sim time (successes)':<28}{a['mean_sim_time_s']:.1f} s")
        lines.append(f"  {'time / shortest possible':<28}{a['mean_time_ratio']:.2f}x mean, "
                     f"{a['median_time_ratio']:.2f}x median  (shortest = route length / {MAX_SPEED} m/s)")
    else:
        lines.append(f"  {'mean sim time (successes)':<28}-")
    if a["failures_by_reason"]:
        lines.append("  failures by reason:")
        for reason, count in a["failures_by_reason"].items():
            lines.append(f"    {reason:<26}{count}")
    else:
        lines.append("  failures by reason:        none")
    return "\n".join(lines)

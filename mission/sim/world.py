"""The simulated world's geometry: map walls, cones and obstacles (map frame, metres).

Owns contact queries (robot disc against walls, cones and obstacles), 2D ray casting for the
lidar (walls and obstacles only: cones stand below the scan plane) and line-of-sight tests for
the camera (walls and obstacles occlude; obstacles are taken as taller than the camera).

Walls are the occupancy grid's occupied cells (axis-aligned squares); unknown and
out-of-map cells are open space. Ray casting sphere-traces on a Euclidean distance field of
the occupied cells (cv2.distanceTransform), vectorised over beams with numpy, and intersects
obstacles analytically.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mission.scenario import Obstacle
from planning.distance import distance_transform
from planning.rules import CONE_BASE_RADIUS_M, Cone

_SQRT2 = math.sqrt(2.0)

try:  # the lidar's cast through the walls compiled (mission/sim/_raycast.c); optional, built where a C compiler is
    from mission.sim import _raycast as _raycast_c
except ImportError:  # pragma: no cover - depends on the install
    _raycast_c = None


def _seal_diagonals(occ: np.ndarray) -> np.ndarray:
    """Copy of ``occ`` in which diagonal-only contacts of occupied cells are closed."""
    a, b = occ[:-1, :-1], occ[1:, 1:]
    c, d = occ[:-1, 1:], occ[1:, :-1]
    diag = a & b & ~c & ~d      # cells (i, j) and (i+1, j+1)
    anti = c & d & ~a & ~b      # cells (i, j+1) and (i+1, j)
    if not (diag.any() or anti.any()):
        return occ
    out = occ.copy()
    out[:-1, 1:] |= diag        # fill (i, j+1)
    out[:-1, :-1] |= anti       # fill (i, j)
    return out


@dataclass(frozen=True)
class Contact:
    """What the robot disc touches: ``kind`` is wall|cone|obstacle, ``index`` the cone or obstacle index."""

    kind: str
    index: int = -1


class StaticMap:
    """Occupied cells of an OccupancyGrid-like object and their distance field.

    ``grid`` needs ``resolution``, ``origin`` (lower-left corner of cell (0, 0)), ``occupied``
    (bool, [iy, ix], iy = 0 at the bottom).
    """

    def __init__(self, grid, pad_m: float = 13.0) -> None:
        occ = np.asarray(grid.occupied, dtype=bool)
        self.occupied = occ
        self.res = float(grid.resolution)
        self.x0, self.y0 = float(grid.origin[0]), float(grid.origin[1])
        self.height, self.width = occ.shape
        self.edt = self._distance_field(occ)  # m, cell centre to nearest occupied centre
        # ray casting uses a sealed copy: where two occupied cells touch only at a corner,
        # one of the two free cells beside them is filled, so no ray slips between them
        sealed = _seal_diagonals(occ)
        edt_r = self.edt if sealed is occ else self._distance_field(sealed)
        # padded by more than the longest ray, so ray indices never leave the array
        self._pad = P = int(math.ceil(pad_m / self.res)) + 2
        pad = np.full((self.height + 2 * P, self.width + 2 * P), -1.0, dtype=np.float32)  # -1: off the map
        pad[P:-P, P:-P] = edt_r
        self._edt_flat = pad.ravel()
        self._pad_m = (P - 1) * self.res

    def _distance_field(self, occ: np.ndarray) -> np.ndarray:
        if not occ.any():
            return np.full(occ.shape, 1e6, dtype=np.float32)
        free = np.where(occ, 0, 255).astype(np.uint8)
        edt = distance_transform(free)
        return edt.astype(np.float32) * self.res

    # -- cells ----------------------------------------------------------------------------
    def cell(self, x, y):
        """(ix, iy) by floor(); arrays or scalars; may be out of bounds."""
        ix = np.floor((np.asarray(x) - self.x0) / self.res).astype(np.int64)
        iy = np.floor((np.asarray(y) - self.y0) / self.res).astype(np.int64)
        return ix, iy

    def occupied_at(self, x, y) -> np.ndarray:
        """True where the point lies in an occupied cell (False outside the map)."""
        ix, iy = self.cell(x, y)
        inb = (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)
        out = np.zeros(np.shape(ix), dtype=bool)
        out[inb] = self.occupied[iy[inb], ix[inb]]
        return out

    def distance_hint(self, x, y, outside: float = 1e6) -> np.ndarray:
        """Distance-field value (m) at the points' cells; ``outside`` off the map."""
        ix, iy = self.cell(x, y)
        inb = (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)
        out = np.full(np.shape(ix), outside, dtype=np.float64)
        out[inb] = self.edt[iy[inb], ix[inb]]
        return out

    def wall_clearance(self, x: float, y: float, radius: float) -> float:
        """Exact distance (m) from a point to the nearest occupied square, or a lower bound
        larger than ``radius`` when nothing is that close."""
        ix = math.floor((x - self.x0) / self.res)
        iy = math.floor((y - self.y0) / self.res)
        if 0 <= ix < self.width and 0 <= iy < self.height:
            hint = float(self.edt[iy, ix]) - _SQRT2 * self.res
            if hint > radius:
                return hint
        reach = radius + self.res
        i0 = max(0, math.floor((x - reach - self.x0) / self.res))
        i1 = min(self.width, math.floor((x + reach - self.x0) / self.res) + 1)
        j0 = max(0, math.floor((y - reach - self.y0) / self.res))
        j1 = min(self.height, math.floor((y + reach - self.y0) / self.res) + 1)
        if i0 >= i1 or j0 >= j1:
            return reach
        win = self.occupied[j0:j1, i0:i1]
        if not win.any():
            return reach
        jj, ii = np.nonzero(win)
        cx = self.x0 + (ii + i0 + 0.5) * self.res
        cy = self.y0 + (jj + j0 + 0.5) * self.res
        h = 0.5 * self.res
        dx = np.maximum(np.abs(x - cx) - h, 0.0)
        dy = np.maximum(np.abs(y - cy) - h, 0.0)
        return float(np.sqrt(dx * dx + dy * dy).min())

    # -- rays -----------------------------------------------------------------------------
    def cast(self, ox: float, oy: float, cos_a: np.ndarray, sin_a: np.ndarray, rmax: float,
             trace_iter: int = 20, chunk: int = 96, *, compiled: bool | None = None) -> np.ndarray:
        """Distance (m) along each unit direction to the first occupied cell; inf if none
        within ``rmax`` (or the ray leaves the map). Accuracy about res/32.

        Rays march through the *sealed* occupancy (diagonal-only wall contacts filled, so
        that every wall is at least res/sqrt(2) thick along any line) in steps of res/2 near
        walls and by the distance field far from them (sphere tracing). After ``trace_iter``
        steps the few rays left (grazing walls) go on in blocks of ``chunk`` samples. Hits
        are refined by bisection. A ray that only clips a wall's convex corner over less than
        res/2 may miss that corner (about 1 % of the beams on a scanned map).

        ``compiled``: the same march in C (``mission.sim._raycast``; the same ranges, several
        times faster); None (default) uses it where it was built, True requires it
        (RuntimeError without), False runs the numpy version below.
        """
        if compiled and _raycast_c is None:
            raise RuntimeError("mission.sim._raycast was not built (a C compiler and Python's headers at install)")
        use_c = _raycast_c is not None if compiled is None else compiled
        n = cos_a.shape[0]
        if use_c:
            out = np.full(n, np.inf)
            res = self.res
            if not (self.x0 <= ox < self.x0 + self.width * res and self.y0 <= oy < self.y0 + self.height * res):
                return out
            P = self._pad
            _raycast_c.cast(self._edt_flat, self._edt_flat.size, self.width + 2 * P, (ox - self.x0) / res + P,
                            (oy - self.y0) / res + P, np.ascontiguousarray(cos_a, dtype=float),
                            np.ascontiguousarray(sin_a, dtype=float), n, res, min(rmax, self._pad_m),
                            _SQRT2 * res, 0.5 * res, int(trace_iter), int(chunk), out)
            return out
        res = self.res
        h = 0.5 * res
        out = np.full(n, np.inf)
        P = self._pad
        if not (self.x0 <= ox < self.x0 + self.width * res and self.y0 <= oy < self.y0 + self.height * res):
            return out  # origin off the map: nothing to hit (documented limitation)
        rmax = min(rmax, self._pad_m)
        wp = self.width + 2 * P
        edt = self._edt_flat
        gx0 = (ox - self.x0) / res + P  # padded cell coordinates of the origin
        gy0 = (oy - self.y0) / res + P
        margin = _SQRT2 * res
        idx = np.arange(n)
        ddx, ddy = cos_a / res, sin_a / res
        t = np.zeros(n)
        t_prev = t
        hit_i, hit_lo, hit_hi = [], [], []
        i64 = np.int64
        # the loops' scalars as 0-d arrays of the dtype each operation had with Python floats
        # (float32 beside the float32 distance field): the same values, less overhead a call
        gx0, gy0, rmax_a = np.array(gx0), np.array(gy0), np.array(rmax)
        margin32, h32, zero32 = (np.array(v, dtype=np.float32) for v in (margin, h, 0.0))
        for _ in range(trace_iter):
            k = (gy0 + t * ddy).astype(i64)
            k *= wp
            k += (gx0 + t * ddx).astype(i64)
            d = edt[k]
            keep = (d > zero32) & (t < rmax_a)
            if np.count_nonzero(keep) < keep.size:  # rays stop here (np.count_nonzero: cheaper than .all())
                hit = d == 0.0
                if np.count_nonzero(hit):
                    hit_i.append(idx[hit])
                    hit_lo.append(t_prev[hit])
                    hit_hi.append(t[hit])
                idx, t, ddx, ddy, d = idx[keep], t[keep], ddx[keep], ddy[keep], d[keep]
                if idx.size == 0:
                    break
            t_prev = t
            t = np.minimum(t + np.maximum(d - margin32, h32), rmax_a)
        steps = h * np.arange(chunk, dtype=np.float64)[None, :]
        while idx.size:  # the rays still running: blocks of dense samples from t
            tt = np.minimum(t[:, None] + steps, rmax_a)
            dd = edt[(gy0 + tt * ddy[:, None]).astype(i64) * wp + (gx0 + tt * ddx[:, None]).astype(i64)]
            stop = dd <= 0.0  # occupied (0) or off the map (-1)
            done = stop.any(axis=1)
            rows = np.nonzero(done)[0]
            if rows.size:
                f = np.argmax(stop[rows], axis=1)
                real = dd[rows, f] == 0.0
                rows, f = rows[real], f[real]
                hit_i.append(idx[rows])
                hit_hi.append(tt[rows, f])
                hit_lo.append(np.where(f > 0, tt[rows, np.maximum(f - 1, 0)], t_prev[rows]))
            t_prev = tt[:, -1]
            t = t_prev + h
            keep = ~done & (t_prev < rmax_a)
            idx, t, t_prev, ddx, ddy = idx[keep], t[keep], t_prev[keep], ddx[keep], ddy[keep]
        if hit_i:
            hi_idx = np.concatenate(hit_i)
            lo = np.concatenate(hit_lo)
            hi = np.concatenate(hit_hi)
            cx, cy = cos_a[hi_idx] / res, sin_a[hi_idx] / res
            for _ in range(4):  # lo is free, hi is occupied
                mid = 0.5 * (lo + hi)
                occ = edt[(gy0 + mid * cy).astype(i64) * wp + (gx0 + mid * cx).astype(i64)] == 0.0
                hi = np.where(occ, mid, hi)
                lo = np.where(occ, lo, mid)
            out[hi_idx] = hi
        out[out > rmax] = np.inf
        return out

    def segment_clear(self, ax: float, ay: float, bx: float, by: float) -> bool:
        """True when the segment crosses no occupied cell of the sealed map (scalar sphere
        tracing: jumps by the distance field, res/2 steps near walls)."""
        length = math.hypot(bx - ax, by - ay)
        if length <= 0.0:
            return True
        res = self.res
        P = self._pad
        if not (self.x0 - self._pad_m < min(ax, bx) and max(ax, bx) < self.x0 + self.width * res + self._pad_m
                and self.y0 - self._pad_m < min(ay, by) and max(ay, by) < self.y0 + self.height * res + self._pad_m):
            return False
        ux, uy = (bx - ax) / length, (by - ay) / length
        gx0, gy0 = (ax - self.x0) / res + P, (ay - self.y0) / res + P
        wp = self.width + 2 * P
        edt = self._edt_flat
        margin = _SQRT2 * res
        h = 0.5 * res
        t = 0.0
        while True:
            d = float(edt[int((gy0 + t * uy / res)) * wp + int(gx0 + t * ux / res)])
            if d == 0.0:
                return False
            if t >= length:
                return True
            t = min(t + max(d - margin, h), length)


def ray_circles(ox: float, oy: float, cos_a: np.ndarray, sin_a: np.ndarray,
                circles: np.ndarray) -> np.ndarray:
    """Distance along each ray to the nearest circle (K,3: x, y, r) in front; inf if none
    (0 when the origin is inside a circle)."""
    out = np.full(cos_a.shape, np.inf)
    for cx, cy, r in circles:
        rx, ry = cx - ox, cy - oy
        c = rx * rx + ry * ry - r * r
        if c < 0.0:
            return np.zeros(cos_a.shape)
        b = cos_a * rx + sin_a * ry
        disc = b * b - c
        hit = (disc >= 0.0) & (b > 0.0)
        if hit.any():
            t = b[hit] - np.sqrt(disc[hit])
            out[hit] = np.minimum(out[hit], t)
    return out


def ray_boxes(ox: float, oy: float, cos_a: np.ndarray, sin_a: np.ndarray,
              boxes: np.ndarray) -> np.ndarray:
    """Distance along each ray to the nearest axis-aligned box (M,4: xmin, ymin, xmax, ymax)
    in front; inf if none (0 when the origin is inside a box)."""
    out = np.full(cos_a.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = 1.0 / cos_a
        inv_y = 1.0 / sin_a
        for x0, y0, x1, y1 in boxes:
            if x0 <= ox <= x1 and y0 <= oy <= y1:
                return np.zeros(cos_a.shape)
            tx1 = (x0 - ox) * inv_x
            tx2 = (x1 - ox) * inv_x
            ty1 = (y0 - oy) * inv_y
            ty2 = (y1 - oy) * inv_y
            # a ray parallel to an axis gives +-inf (or nan on a slab boundary): nan -> miss
            tmin = np.fmax(np.fmin(tx1, tx2), np.fmin(ty1, ty2))
            tmax = np.fmin(np.fmax(tx1, tx2), np.fmax(ty1, ty2))
            hit = (tmax >= tmin) & (tmin >= 0.0)
            out = np.where(hit & (tmin < out), tmin, out)
    return out


def point_box_distance(x: float, y: float, box: Sequence[float]) -> float:
    """Distance (m) from a point to an axis-aligned box (0 inside)."""
    x0, y0, x1, y1 = box
    dx = max(x0 - x, 0.0, x - x1)
    dy = max(y0 - y, 0.0, y - y1)
    return math.hypot(dx, dy)


class World:
    """Walls, cones and obstacles; call :meth:`set_time` once per step before queries."""

    def __init__(self, grid, cones: Sequence[Cone], obstacles: Sequence[Obstacle],
                 cone_radius: float = CONE_BASE_RADIUS_M) -> None:
        self.static = StaticMap(grid)
        self.cones = list(cones)
        self.cone_xy = np.array([[c.x, c.y] for c in self.cones], dtype=float).reshape(-1, 2)
        self.cone_radius = float(cone_radius)
        self.obstacles = list(obstacles)
        self._box_ids = [i for i, o in enumerate(self.obstacles) if o.box is not None]
        self._circle_ids = [i for i, o in enumerate(self.obstacles) if o.circle is not None]
        self.moving_ids = [i for i, o in enumerate(self.obstacles) if o.moving]
        self.boxes = np.array([self.obstacles[i].box for i in self._box_ids], dtype=float).reshape(-1, 4)
        self.circles = np.zeros((len(self._circle_ids), 3))
        for k, i in enumerate(self._circle_ids):
            self.circles[k] = self.obstacles[i].circle
        self.t = None
        self.set_time(0.0)

    def set_time(self, t: float) -> None:
        """Move the moving obstacles to sim time ``t`` (s)."""
        if self.t == t:
            return
        self.t = t
        for k, i in enumerate(self._circle_ids):
            o = self.obstacles[i]
            if o.moving:
                x, y = o.position_at(t)
                self.circles[k, 0] = x
                self.circles[k, 1] = y

    def moving_states(self) -> list[tuple[int, float, float, float]]:
        """(obstacle index, x, y, r) of the moving obstacles at the current time."""
        out = []
        for k, i in enumerate(self._circle_ids):
            if self.obstacles[i].moving:
                x, y, r = self.circles[k]
                out.append((i, float(x), float(y), float(r)))
        return out

    # -- contact ------------------------------------------------------------------------
    def clearance(self, x: float, y: float, radius: float) -> tuple[float, Contact | None]:
        """Smallest gap (m) between the robot disc at (x, y) and anything; the nearest thing
        when the gap is <= 0 (contact), else None."""
        best = self.static.wall_clearance(x, y, radius + 0.05) - radius
        what: Contact | None = Contact("wall") if best <= 0.0 else None
        if self.cone_xy.size:
            d = np.hypot(self.cone_xy[:, 0] - x, self.cone_xy[:, 1] - y) - self.cone_radius - radius
            k = int(np.argmin(d))
            if d[k] < best:
                best = float(d[k])
                what = Contact("cone", k) if best <= 0.0 else None
        for k, i in enumerate(self._circle_ids):
            cx, cy, r = self.circles[k]
            d = math.hypot(cx - x, cy - y) - r - radius
            if d < best:
                best = d
                what = Contact("obstacle", i) if best <= 0.0 else None
        for k, i in enumerate(self._box_ids):
            d = point_box_distance(x, y, self.boxes[k]) - radius
            if d < best:
                best = d
                what = Contact("obstacle", i) if best <= 0.0 else None
        return best, what

    # -- sensing ------------------------------------------------------------------------
    def cast(self, ox: float, oy: float, angles: np.ndarray, rmax: float) -> np.ndarray:
        """Ranges (m) from (ox, oy) along map-frame ``angles`` to walls and obstacles; inf = no hit."""
        c, s = np.cos(angles), np.sin(angles)
        r = self.static.cast(ox, oy, c, s, rmax)
        if self.circles.size:
            r = np.minimum(r, ray_circles(ox, oy, c, s, self.circles))
        if self.boxes.size:
            r = np.minimum(r, ray_boxes(ox, oy, c, s, self.boxes))
        r[r > rmax] = np.inf
        return r

    def line_of_sight(self, ax: float, ay: float, bx: float, by: float, stop_short: float = 0.0) -> bool:
        """True when nothing (wall or obstacle) blocks the segment from a to b, ignoring its
        last ``stop_short`` metres (the target itself, e.g. a cone standing by a wall)."""
        length = math.hypot(bx - ax, by - ay)
        if length <= stop_short:
            return True
        reach = length - stop_short
        ux, uy = (bx - ax) / length, (by - ay) / length
        for cx, cy, r in self.circles:
            rx, ry = cx - ax, cy - ay
            b = ux * rx + uy * ry
            c = rx * rx + ry * ry - r * r
            if c <= 0.0:
                return False
            disc = b * b - c
            if disc >= 0.0 and b > 0.0 and b - math.sqrt(disc) < reach:
                return False
        for x0, y0, x1, y1 in self.boxes:
            tmin, tmax = 0.0, reach
            for o, u, lo, hi in ((ax, ux, x0, x1), (ay, uy, y0, y1)):
                if abs(u) < 1e-12:
                    if o < lo or o > hi:
                        tmin, tmax = 1.0, 0.0
                        break
                    continue
                t1, t2 = (lo - o) / u, (hi - o) / u
                if t1 > t2:
                    t1, t2 = t2, t1
                tmin, tmax = max(tmin, t1), min(tmax, t2)
            if tmin <= tmax:
                return False
        return self.static.segment_clear(ax, ay, ax + reach * ux, ay + reach * uy)

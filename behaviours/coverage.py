"""Camera coverage: which cells of the static map the camera has had in view, and where a
single cone's gate partner could still hide.

A :class:`CameraCoverage` is a coarse grid (``coverage_resolution_m``) over the static map
that counts, per cell, the ticks the cell was inside the camera's horizontal field of view,
within its range and in line of sight through the map's walls (rays cast by
:func:`planning.passages.wall_distances`). A cell counted ``coverage_ticks`` times is
*covered*: a cone standing there would have been seen. Map frame, metres, radians; poses are
the estimated base pose (the camera looks along the base's +x).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from planning.geometry import Point2D, Pose2D, wrap_angle
from planning.passages import _occupied_table, wall_distances

try:  # the cells in view compiled (behaviours/_coverage.c); optional, built where a C compiler is
    from behaviours import _coverage as _coverage_c
except ImportError:  # pragma: no cover - depends on the install
    _coverage_c = None


@dataclass(frozen=True)
class Camera:
    """The camera as coverage sees it: half horizontal field of view (rad), range (m) from
    ``min_range_m`` on, rays, and the radius (m) a cone's image needs inside the field of view (its whole box must lie
    in the image to be detected: a cell at distance d is in view within
    ``half_fov - atan(cone_radius / d)`` of the axis)."""

    half_fov: float
    range_m: float
    rays: int = 33
    cone_radius: float = 0.1
    min_range_m: float = 0.3  # nearer than this the camera sees no cone (the sim camera's floor)

    @functools.cached_property
    def ray_offsets(self) -> np.ndarray:
        """The rays' bearings (rad) from the camera axis, ``-half_fov .. half_fov`` (read-only)."""
        rays = np.linspace(-self.half_fov, self.half_fov, self.rays)
        rays.setflags(write=False)
        return rays

    def in_fov(self, rel: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """Whether points at bearings ``rel`` (rad, from the camera axis) and distances
        ``dist`` (m) are in the field of view with a cone's whole image (and not too near)."""
        return ((np.abs(rel) <= self.half_fov - np.arctan2(self.cone_radius, np.maximum(dist, 1e-6)))
                & (dist >= self.min_range_m))


def camera_from(cfg) -> Camera:
    """The :class:`Camera` of a ``behaviours.config.PeekConfig`` (degrees there)."""
    return Camera(math.radians(cfg.half_fov_deg), float(cfg.range_m), max(2, int(cfg.coverage_rays)))


class CameraCoverage:
    """Per-cell counts of ticks in the camera's view over the static ``grid`` (an
    OccupancyGrid-like with ``free``, ``origin``, ``resolution``), at ``resolution`` m.

    ``free``: a coverage cell whose map cells are all free (where a cone can stand). Only its
    writer calls :meth:`mark`; readers use :meth:`covered` and :meth:`cells`."""

    def __init__(self, grid, resolution: float = 0.1, ticks_needed: int = 3):
        self.grid = grid
        self.resolution = float(resolution)
        self.ticks_needed = max(1, int(ticks_needed))
        self.origin = (float(grid.origin[0]), float(grid.origin[1]))
        free = np.asarray(grid.free, dtype=bool)
        k = max(1, int(round(self.resolution / float(grid.resolution))))
        h, w = free.shape[0] // k, free.shape[1] // k
        self.resolution = k * float(grid.resolution)
        self.free = free[:h * k, :w * k].reshape(h, k, w, k).all(axis=(1, 3))
        self.free.setflags(write=False)
        self._counts = np.zeros((h, w), dtype=np.uint8)
        self._last: Optional[tuple] = None  # (pose, camera) of the last mark, and its cells
        self._last_cells: tuple = (np.zeros(0, np.int64), np.zeros(0, np.int64))
        self.marks = 0
        self._disk_cache: Optional[tuple] = None

    @property
    def shape(self) -> tuple[int, int]:
        return self._counts.shape

    def centres(self, iy: np.ndarray, ix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame centres (m) of cells ``[iy, ix]``."""
        return (self.origin[0] + (ix + 0.5) * self.resolution, self.origin[1] + (iy + 0.5) * self.resolution)

    def cells(self, x: float, y: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """(iy, ix) of the cells whose centres lie within ``radius`` of (x, y)."""
        r = self.resolution
        h, w = self.shape
        x0 = max(0, int(math.floor((x - radius - self.origin[0]) / r)))
        x1 = min(w, int(math.ceil((x + radius - self.origin[0]) / r)) + 1)
        y0 = max(0, int(math.floor((y - radius - self.origin[1]) / r)))
        y1 = min(h, int(math.ceil((y + radius - self.origin[1]) / r)) + 1)
        if x0 >= x1 or y0 >= y1:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        iy, ix = np.mgrid[y0:y1, x0:x1]
        iy, ix = iy.ravel(), ix.ravel()
        cx, cy = self.centres(iy, ix)
        near = np.hypot(cx - x, cy - y) <= radius
        return iy[near], ix[near]

    def covered(self, iy: np.ndarray, ix: np.ndarray) -> np.ndarray:
        """Whether cells ``[iy, ix]`` have been in view long enough."""
        return self._counts[iy, ix] >= self.ticks_needed

    def covered_fraction(self) -> float:
        """Covered share of the free cells (for logs and tests)."""
        free = int(np.count_nonzero(self.free))
        return float(np.count_nonzero((self._counts >= self.ticks_needed) & self.free)) / max(free, 1)

    def _disk(self, radius: float) -> tuple[np.ndarray, ...]:
        """Cell offsets (dy, dx) within ``radius`` (plus one cell) of a cell, with their
        bearings (rad) and distances (m) centre to centre and the bearing slack (rad) of a
        cell's width at that distance; computed once per radius, with the bearing index of
        :meth:`_wedge_candidates`."""
        if self._disk_cache is None or self._disk_cache[0] != radius:
            n = int(math.ceil(radius / self.resolution)) + 1
            dy, dx = np.mgrid[-n:n + 1, -n:n + 1]
            d = np.hypot(dx, dy) * self.resolution
            keep = d <= radius + self.resolution
            dy, dx, d = dy[keep], dx[keep], d[keep]
            bearing = np.arctan2(dy, dx)
            slack = np.arctan2(self.resolution, np.maximum(d, self.resolution)) + 1e-6
            self._disk_cache = (radius, (dy, dx, bearing, d, slack), _bearing_index(bearing, d, slack, self.resolution))
        return self._disk_cache[1]

    def _disk_index(self, radius: float) -> tuple:
        """The bearing index of :meth:`_disk` (see :func:`_bearing_index`)."""
        self._disk(radius)
        return self._disk_cache[2]

    def _wedge_candidates(self, radius: float, yaw: float, half_fov: float) -> np.ndarray:
        """Indices (ascending) into :meth:`_disk` of every cell that can be in the wedge of
        :meth:`in_view` looking along ``yaw``: the cells within two cells of the centre, and
        per ring of distance the cells whose bearing lies within ``half_fov`` plus the ring's
        largest slack of ``yaw`` (a superset of the wedge, found by binary search)."""
        near, rings = self._disk_index(radius)
        parts = [near]
        for order, sorted_bearing, max_slack in rings:
            w = half_fov + max_slack + 1e-9
            if w >= math.pi:
                parts.append(order)
                continue
            lo = (yaw - w + math.pi) % (2.0 * math.pi) - math.pi
            hi = lo + 2.0 * w
            a = int(np.searchsorted(sorted_bearing, lo, side="left"))
            if hi <= math.pi:
                parts.append(order[a:int(np.searchsorted(sorted_bearing, hi, side="right"))])
            else:
                parts.append(order[a:])
                parts.append(order[:int(np.searchsorted(sorted_bearing, hi - 2.0 * math.pi, side="right"))])
        return np.sort(np.concatenate(parts))

    def in_view(self, pose: Pose2D, camera: Camera, *, compiled: Optional[bool] = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """(iy, ix) of the cells in the camera's view from ``pose``: inside the field of
        view, within range and in line of sight (each cell judged on the ray nearest its
        bearing), in the order of :meth:`_disk`. Cells are pre-selected on their bearing from
        the robot's cell (a cell's width of slack), then judged exactly from the pose.

        ``compiled``: the same tests in C (``behaviours._coverage``; the same cells, several
        times faster); None (default) uses it where it was built, True requires it
        (RuntimeError without), False runs the numpy version."""
        return self._view(pose, camera, compiled, ordered=True)

    def _view(self, pose: Pose2D, camera: Camera, compiled: Optional[bool], ordered: bool
              ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`in_view`; ``ordered`` false: the same cells in any order (for counting)."""
        if compiled and _coverage_c is None:
            raise RuntimeError("behaviours._coverage was not built (a C compiler and Python's headers at install)")
        use_c = _coverage_c is not None if compiled is None else compiled
        if use_c and math.isfinite(pose.x + pose.y + pose.yaw):
            return self._in_view_compiled(pose, camera, ordered)
        return self._in_view_numpy(pose, camera)

    def _in_view_compiled(self, pose: Pose2D, camera: Camera, ordered: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`in_view` by ``behaviours._coverage`` (the arrays of :meth:`_compiled_inputs`);
        ``ordered`` false: the same cells in the C version's order (for counting)."""
        r = self.resolution
        h, w = self.shape
        (dy, dx, bearing, d, slack), (near, order, sorted_bearing, start, ring_slack), (table, mh, mw), t = \
            self._compiled_inputs(camera)
        ry = int(math.floor((pose.y - self.origin[1]) / r))
        rx = int(math.floor((pose.x - self.origin[0]) / r))
        step = 0.5 * float(self.grid.resolution)
        out = np.empty(dy.size, np.int64)      # per call: the C loop runs without the GIL
        n = _coverage_c.in_view(
            float(pose.x), float(pose.y), float(pose.yaw), ry, rx, h, w, self.origin[0], self.origin[1], r,
            float(camera.half_fov), float(camera.range_m), float(camera.cone_radius), float(camera.min_range_m),
            dy, dx, bearing, d, slack, dy.size, near, near.size, order, sorted_bearing, start, ring_slack,
            ring_slack.size, camera.ray_offsets, camera.rays, t, t.size, step,
            table, mh, mw, float(self.grid.origin[0]), float(self.grid.origin[1]), float(self.grid.resolution), out)
        c = np.sort(out[:n]) if ordered else out[:n]
        return dy[c] + ry, dx[c] + rx

    def _compiled_inputs(self, camera: Camera) -> tuple:
        """The C version's inputs for ``camera``, C-contiguous and made once per range: the disk
        (:meth:`_disk`), its bearing index flattened (near cells; per ring the cell order and
        sorted bearings laid end to end, the rings' starts and largest slacks), the map's
        padded occupancy table and the ray's samples (as :func:`planning.passages.wall_distances`
        takes them)."""
        key = (camera.range_m, id(self.grid))
        cache = getattr(self, "_compiled_cache", None)
        if cache is None or cache[0] != key:
            disk = tuple(np.ascontiguousarray(a, dtype=dt) for a, dt in
                         zip(self._disk(camera.range_m), (np.int64, np.int64, float, float, float)))
            near, rings = self._disk_index(camera.range_m)
            order = np.concatenate([o for o, _, _ in rings] or [np.zeros(0, np.int64)]).astype(np.int64)
            sorted_bearing = np.concatenate([b for _, b, _ in rings] or [np.zeros(0)]).astype(float)
            start = np.cumsum([0] + [o.size for o, _, _ in rings]).astype(np.int64)
            ring_slack = np.array([s for _, _, s in rings], dtype=float)
            table, mh, mw = _occupied_table(self.grid)
            step = 0.5 * float(self.grid.resolution)
            t = np.arange(step, camera.range_m + step, step)
            cache = (key, (disk, (np.ascontiguousarray(near, dtype=np.int64), order, sorted_bearing, start,
                                  ring_slack), (np.ascontiguousarray(table).view(np.uint8), mh, mw), t))
            self._compiled_cache = cache
        return cache[1]

    def _in_view_numpy(self, pose: Pose2D, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`in_view` in numpy (the reference)."""
        r = self.resolution
        h, w = self.shape
        dy, dx, bearing, d, slack = self._disk(camera.range_m)
        ry = int(math.floor((pose.y - self.origin[1]) / r))
        rx = int(math.floor((pose.x - self.origin[0]) / r))
        c = self._wedge_candidates(camera.range_m, pose.yaw, camera.half_fov)
        wedge = (np.abs(wrap_angle_array(bearing[c] - pose.yaw)) <= camera.half_fov + slack[c]) | (d[c] <= 2.0 * r)
        c = c[wedge]
        iy, ix = dy[c] + ry, dx[c] + rx
        inside_map = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < w)
        iy, ix = iy[inside_map], ix[inside_map]
        if iy.size == 0:
            return iy, ix
        cx, cy = self.centres(iy, ix)
        dist = np.hypot(cx - pose.x, cy - pose.y)
        rel = wrap_angle_array(np.arctan2(cy - pose.y, cx - pose.x) - pose.yaw)
        inside = camera.in_fov(rel, dist) & (dist <= camera.range_m)
        iy, ix, rel, dist = iy[inside], ix[inside], rel[inside], dist[inside]
        reach = wall_distances(self.grid, pose.x, pose.y, camera.ray_offsets + pose.yaw, camera.range_m)
        k = np.clip(np.rint((rel + camera.half_fov) / (2.0 * camera.half_fov) * (camera.rays - 1)).astype(np.int64),
                    0, camera.rays - 1)
        seen = dist <= reach[k]
        return iy[seen], ix[seen]

    def mark(self, pose: Pose2D, camera: Camera) -> None:
        """Count one tick in view for the cells the camera sees from ``pose`` (the same cells
        again, without casting, when neither pose nor camera changed)."""
        key = (pose.x, pose.y, pose.yaw, camera)
        if key != self._last:
            self._last_cells = self._view(pose, camera, None, ordered=False)
            self._last = key
        iy, ix = self._last_cells
        flat = iy * self.shape[1]
        flat += ix
        counts = self._counts.reshape(-1)
        seen = counts[flat]
        np.minimum(seen, 254, out=seen)     # + 1, saturating at 255
        seen += 1
        counts[flat] = seen
        self.marks += 1


#: distances (m) at which the disk's rings of :func:`_bearing_index` begin (past two cells)
_RING_EDGES_M = (0.6, 1.5)


def _bearing_index(bearing: np.ndarray, d: np.ndarray, slack: np.ndarray, resolution: float):
    """The disk's bearing index: the indices of the cells within two cells of the centre
    (always in the wedge), and per ring of distance (two cells to 0.6 m, to 1.5 m, beyond)
    its cell indices sorted by bearing, the sorted bearings and the ring's largest slack."""
    near = np.flatnonzero(d <= 2.0 * resolution)
    edges = (2.0 * resolution,) + tuple(e for e in _RING_EDGES_M if e > 2.0 * resolution) + (math.inf,)
    rings = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        idx = np.flatnonzero((d > lo) & (d <= hi))
        if idx.size == 0:
            continue
        idx = idx[np.argsort(bearing[idx], kind="stable")]
        rings.append((idx, bearing[idx], float(slack[idx].max())))
    return near, rings


def wrap_angle_array(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def _segment_distance(px: np.ndarray, py: np.ndarray, a: Point2D, b: Point2D) -> np.ndarray:
    dx, dy = b.x - a.x, b.y - a.y
    length2 = dx * dx + dy * dy
    if length2 <= 1e-12:
        return np.hypot(px - a.x, py - a.y)
    t = np.clip(((px - a.x) * dx + (py - a.y) * dy) / length2, 0.0, 1.0)
    return np.hypot(px - (a.x + t * dx), py - (a.y + t * dy))


@dataclass(frozen=True)
class PartnerCells:
    """Where a single cone's partner could hide and be seen by turning: map-frame centres
    (m) of the candidate cells and their bearings (rad, map frame) from the robot."""

    x: np.ndarray
    y: np.ndarray
    bearing: np.ndarray

    @property
    def count(self) -> int:
        return int(self.x.size)


def partner_cells(coverage: CameraCoverage, robot: Pose2D, cone: Point2D, way: tuple[Point2D, ...],
                  camera: Camera, near_m: float, far_m: float, sweep_m: float) -> PartnerCells:
    """The cells where the partner of the single ``cone`` could stand unseen, and which the
    camera would see from ``robot``'s position by turning in place: free, ``near_m``-``far_m``
    from the cone, not covered, within ``sweep_m`` of the robot (where the robot's next
    metres could sweep a cone: farther cells come nearer, or into view, later) and of the
    polyline ``way`` (robot -> where it drives), not behind the robot along its first leg, in
    the camera's range and line of sight from the robot, and outside the current field of view."""
    iy, ix = coverage.cells(cone.x, cone.y, far_m)
    empty = PartnerCells(np.zeros(0), np.zeros(0), np.zeros(0))
    if iy.size == 0:
        return empty
    keep = coverage.free[iy, ix] & ~coverage.covered(iy, ix)
    iy, ix = iy[keep], ix[keep]
    x, y = coverage.centres(iy, ix)
    keep = np.hypot(x - cone.x, y - cone.y) >= near_m
    start = Point2D(robot.x, robot.y)
    points = (start,) + tuple(way)
    near_way = np.zeros(x.shape, dtype=bool)
    for a, b in zip(points[:-1], points[1:]):
        near_way |= _segment_distance(x, y, a, b) <= sweep_m
    keep &= near_way
    if len(points) > 1:
        first = points[1]
        keep &= (x - robot.x) * (first.x - robot.x) + (y - robot.y) * (first.y - robot.y) >= 0.0
    dist = np.hypot(x - robot.x, y - robot.y)
    keep &= (dist <= min(camera.range_m, sweep_m)) & (dist >= camera.min_range_m)
    x, y, dist = x[keep], y[keep], dist[keep]
    if x.size == 0:
        return empty
    bearing = np.arctan2(y - robot.y, x - robot.x)
    outside = ~camera.in_fov(wrap_angle_array(bearing - robot.yaw), dist)
    x, y, dist, bearing = x[outside], y[outside], dist[outside], bearing[outside]
    if x.size == 0:
        return empty
    # line of sight: one ray per degree of bearing the cells span
    bins = np.rint(np.degrees(bearing)).astype(np.int64)
    unique, inverse = np.unique(bins, return_inverse=True)
    reach = wall_distances(coverage.grid, robot.x, robot.y, np.radians(unique.astype(float)), camera.range_m)
    seen = dist <= reach[inverse]
    return PartnerCells(x[seen], y[seen], bearing[seen])


def peek_heading(cells: PartnerCells, yaw: float, half_view: float) -> float:
    """The heading (rad, map frame) to turn to from ``yaw`` so that the farthest of ``cells``
    on the side (left or right) holding more of them comes ``half_view`` inside the camera
    axis: the turn sweeps the view over all of that side's cells on its way (of equal sides,
    the left)."""
    rel = wrap_angle_array(cells.bearing - yaw)
    left = rel[rel >= 0.0]
    right = rel[rel < 0.0]
    if left.size >= right.size:
        turn = max(float(left.max()) - half_view, 0.0)
    else:
        turn = min(float(right.min()) + half_view, 0.0)
    return wrap_angle(yaw + turn)

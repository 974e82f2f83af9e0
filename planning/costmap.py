"""Nav2-like costmaps: static map + cones + gate closures + local obstacle points, inflated.

Owns :class:`Costmap` and :func:`build_costmap`. Costs are Nav2's (uint8): ``LETHAL`` 254 on
obstacle cells, ``INSCRIBED`` 253 within ``robot_radius`` of one, then
``252 * exp(-cost_scaling_factor * (d - robot_radius))`` out to ``inflation_radius``, ``FREE``
0 beyond (d: distance between cell centres, metres, exact Euclidean through
``cv2.distanceTransform``). Cells of cost >= ``INSCRIBED`` are not traversable.

Unknown cells of the map (neither free nor occupied) are allowed, as the seed's Nav2
``allow_unknown``, but costly: they get ``unknown_cost`` (default ``UNKNOWN_COST`` = 252, the
highest traversable cost, close to NavFn's own handling of unknown space), unless the
inflation around an obstacle gives more. ``unknown_cost=0`` treats them as free,
``unknown_cost=LETHAL`` as obstacles.

Rules (shared/SPEC.md section 1): cones (``planning.rules.Cone``, base radius 0.075 m) are
obstacles; for every gate the outer flanks, from each cone to the nearest wall along the
cone-cone line, are closed as lethal lines (4-connected, so an 8-connected planner cannot
slip through); when ``robot_xy`` is on the gate's exit side ((robot - midpoint) . dir > 0)
the gap between the cones is closed too (a one-way door seen from its wrong side).

Frames: map frame, metres; arrays indexed ``[iy, ix]`` with ``iy = 0`` the bottom row, as
:class:`planning.maps.OccupancyGrid`.
"""
from __future__ import annotations

import math
from typing import Iterable, Optional, Sequence, Tuple

import cv2
import numpy as np

from planning.distance import distance_transform
from planning.maps import OccupancyGrid
from planning.rules import CONE_BASE_RADIUS_M, Cone, Gate

LETHAL = 254
INSCRIBED = 253
FREE = 0
UNKNOWN_COST = 252

ROBOT_RADIUS_M = 0.175
INFLATION_RADIUS_M = 0.45
COST_SCALING_FACTOR = 4.0

_EPS = 1e-6


def inflation_costs(dist_cells: np.ndarray, resolution: float, robot_radius: float,
                    inflation_radius: float, cost_scaling_factor: float) -> np.ndarray:
    """Nav2 inflation cost (uint8) for distances to the nearest obstacle cell, in cells."""
    d = np.asarray(dist_cells, dtype=np.float64) * resolution
    cost = np.zeros(d.shape, dtype=np.uint8)
    band = d <= inflation_radius + _EPS
    if np.any(band):
        vals = (INSCRIBED - 1) * np.exp(-cost_scaling_factor * (d[band] - robot_radius))
        cost[band] = np.clip(vals, 0, INSCRIBED - 1).astype(np.uint8)
    cost[d <= robot_radius + _EPS] = INSCRIBED
    cost[d <= _EPS] = LETHAL
    return cost


class Costmap:
    """A costmap over an :class:`OccupancyGrid`'s geometry.

    ``cost`` is a read-only uint8 array (height, width), ``[iy, ix]``, Nav2 costs.
    ``grid`` gives resolution, origin, width, height, world_to_cell and cell_to_world.
    Derive new costmaps with :meth:`with_obstacle_points`; never edit ``cost`` in place.
    """

    def __init__(self, grid: OccupancyGrid, cost: np.ndarray, robot_radius: float = ROBOT_RADIUS_M,
                 inflation_radius: float = INFLATION_RADIUS_M,
                 cost_scaling_factor: float = COST_SCALING_FACTOR, dropped_points: int = 0):
        cost = np.asarray(cost, dtype=np.uint8)
        if cost.shape != (grid.height, grid.width):
            raise ValueError(f"cost shape {cost.shape} does not match the grid {(grid.height, grid.width)}")
        if cost.flags.writeable:
            cost = cost.copy()
            cost.flags.writeable = False
        self.grid = grid
        self.cost = cost
        self.robot_radius = float(robot_radius)
        self.inflation_radius = float(inflation_radius)
        self.cost_scaling_factor = float(cost_scaling_factor)
        self.dropped_points = int(dropped_points)  # non-finite / off-map points ignored so far
        self._cache: dict = {}  # planner data (weights, labels), filled lazily

    # geometry passthrough
    @property
    def resolution(self) -> float:
        return self.grid.resolution

    @property
    def origin(self) -> Tuple[float, float]:
        return self.grid.origin

    @property
    def width(self) -> int:
        return self.grid.width

    @property
    def height(self) -> int:
        return self.grid.height

    def world_to_cell(self, x, y):
        return self.grid.world_to_cell(x, y)

    def cell_to_world(self, ix, iy):
        return self.grid.cell_to_world(ix, iy)

    def in_bounds(self, ix, iy):
        return self.grid.in_bounds(ix, iy)

    def cost_at_world(self, x: float, y: float) -> int:
        """Cost of the cell holding the map-frame point (m); ``LETHAL`` outside the grid."""
        ix, iy = self.grid.world_to_cell(x, y)
        if not self.grid.in_bounds(ix, iy):
            return LETHAL
        return int(self.cost[iy, ix])

    def costs_at_world(self, xs, ys) -> np.ndarray:
        """Vectorised :meth:`cost_at_world` for arrays of points (``LETHAL`` outside)."""
        ix, iy = self.grid.world_to_cell(np.asarray(xs, float), np.asarray(ys, float))
        ix = np.atleast_1d(ix)
        iy = np.atleast_1d(iy)
        out = np.full(ix.shape, LETHAL, dtype=np.uint8)
        inside = self.grid.in_bounds(ix, iy)
        out[inside] = self.cost[iy[inside], ix[inside]]
        return out

    def is_traversable_world(self, x: float, y: float) -> bool:
        """Whether the robot centre may be at the point: cost below ``INSCRIBED``."""
        return self.cost_at_world(x, y) < INSCRIBED

    def with_obstacle_points(self, points_xy) -> "Costmap":
        """A new costmap with the cells holding ``points_xy`` ((N, 2) map frame, m) lethal.

        Re-inflates only a window around the points (inflation is a max over obstacles, so
        ``max(old, inflation of the new points)`` is exact). Non-finite and off-map points
        are ignored and counted in ``dropped_points``.
        """
        pts = np.asarray(points_xy, dtype=float)
        if pts.size == 0:
            return self
        pts = pts.reshape(-1, 2)
        finite = np.isfinite(pts).all(axis=1)
        ix, iy = self.grid.world_to_cell(pts[finite, 0], pts[finite, 1])
        inside = self.grid.in_bounds(ix, iy)
        dropped = self.dropped_points + int((~finite).sum() + (~inside).sum())
        ix, iy = ix[inside], iy[inside]
        if ix.size == 0:
            out = Costmap(self.grid, self.cost, self.robot_radius, self.inflation_radius,
                          self.cost_scaling_factor, dropped)
            out._cache = self._cache  # same costs: share planner data
            return out
        cost, window = _add_obstacles(self.cost, ix, iy, self.grid.resolution, self.robot_radius,
                                      self.inflation_radius, self.cost_scaling_factor)
        out = Costmap(self.grid, cost, self.robot_radius, self.inflation_radius,
                      self.cost_scaling_factor, dropped)
        _derive_planner_cache(self, out, window)
        return out


def _add_obstacles(cost: np.ndarray, ix: np.ndarray, iy: np.ndarray, resolution: float,
                   robot_radius: float, inflation_radius: float, csf: float):
    """Return (new cost array, window) with cells (ix, iy) lethal and inflated around them."""
    h, w = cost.shape
    r = int(math.ceil(inflation_radius / resolution)) + 1
    x0, x1 = max(int(ix.min()) - r, 0), min(int(ix.max()) + r + 1, w)
    y0, y1 = max(int(iy.min()) - r, 0), min(int(iy.max()) + r + 1, h)
    src = np.full((y1 - y0, x1 - x0), 255, dtype=np.uint8)
    src[iy - y0, ix - x0] = 0
    dist = distance_transform(src)
    add = inflation_costs(dist, resolution, robot_radius, inflation_radius, csf)
    out = np.array(cost, copy=True)
    np.maximum(out[y0:y1, x0:x1], add, out=out[y0:y1, x0:x1])
    out.flags.writeable = False
    return out, (y0, y1, x0, x1)


# ------------------------------------------------------------------ planner weights
# NavFn's cost model: entering a cell of cost c (< INSCRIBED) weighs 1 + c * COST_FACTOR / NEUTRAL_COST
# per metre of step; cells of cost >= INSCRIBED weigh inf. planning.planner searches on these.

NEUTRAL_COST = 50.0
COST_FACTOR = 0.8

WEIGHT_LUT = np.full(256, np.inf, dtype=np.float32)
WEIGHT_LUT[:INSCRIBED] = 1.0 + np.arange(INSCRIBED, dtype=np.float64) * (COST_FACTOR / NEUTRAL_COST)
WEIGHT_LUT64 = WEIGHT_LUT.astype(np.float64)
WEIGHT_LUT64[:INSCRIBED] = 1.0 + np.arange(INSCRIBED, dtype=np.float64) * (COST_FACTOR / NEUTRAL_COST)
_WEIGHT_LUT_ROW = WEIGHT_LUT.reshape(1, 256)  # cv2.LUT's table shape
ESCAPE_WEIGHT = float(1.0 + INSCRIBED * (COST_FACTOR / NEUTRAL_COST))


def weights_from_cost(cost: np.ndarray) -> np.ndarray:
    """Per-cell traversal weight (float32, >= 1; inf for cost >= INSCRIBED).

    float32 is what pyastar2d takes; exact costs use the float64 table. OpenCV's table lookup
    gives the same values as numpy's ``take``, about 4x faster on DIEM's 1.9 M cells.
    """
    c = np.ascontiguousarray(cost, dtype=np.uint8)
    if c.ndim != 2 or c.size == 0:
        return WEIGHT_LUT.take(c.ravel()).reshape(c.shape)
    return cv2.LUT(c, _WEIGHT_LUT_ROW)


def cached_weights(costmap: Costmap) -> np.ndarray:
    """The costmap's weight array (height, width), computed once per costmap."""
    w = costmap._cache.get("weights")
    if w is None:
        w = weights_from_cost(costmap.cost)
        w.flags.writeable = False
        costmap._cache["weights"] = w
    return w


def _derive_planner_cache(parent: Costmap, child: Costmap, window) -> None:
    """Carry the parent's planner weights into the child, updating only ``window``.

    The parent's weights are computed if missing: siblings (one per lidar update) share them.
    """
    weights = cached_weights(parent)
    y0, y1, x0, x1 = window
    wts = weights.copy()
    wts[y0:y1, x0:x1] = weights_from_cost(child.cost[y0:y1, x0:x1])
    child._cache["weights"] = wts


# ------------------------------------------------------------------ building


def _static_cost(grid: OccupancyGrid, robot_radius: float, inflation_radius: float,
                 csf: float, unknown_cost: int) -> np.ndarray:
    """Inflated costs of the map alone, cached on the (immutable) grid."""
    key = ("static_cost", robot_radius, inflation_radius, csf, unknown_cost)
    cached = grid._cache.get(key)
    if cached is not None:
        return cached
    obstacles = grid.occupied
    if unknown_cost >= LETHAL:
        obstacles = obstacles | grid.unknown
    src = np.where(obstacles, 0, 255).astype(np.uint8)
    dist = distance_transform(src)
    cost = inflation_costs(dist, grid.resolution, robot_radius, inflation_radius, csf)
    if 0 < unknown_cost < LETHAL:
        unk = grid.unknown
        cost[unk] = np.maximum(cost[unk], np.uint8(unknown_cost))
    cost.flags.writeable = False
    grid._cache[key] = cost
    return cost


def _disc_cells(grid: OccupancyGrid, x: float, y: float, radius: float):
    """Cells the disc of ``radius`` around (x, y) overlaps, plus the cell holding (x, y)."""
    res = grid.resolution
    cx, cy = grid.world_to_cell(x, y)
    n = int(math.ceil(radius / res)) + 1
    ox = np.arange(cx - n, cx + n + 1)
    oy = np.arange(cy - n, cy + n + 1)
    gx, gy = np.meshgrid(ox, oy)
    wx, wy = grid.cell_to_world(gx, gy)
    half = 0.5 * res
    # distance from the centre to the nearest point of each cell square
    ddx = np.maximum(np.abs(wx - x) - half, 0.0)
    ddy = np.maximum(np.abs(wy - y) - half, 0.0)
    keep = ddx * ddx + ddy * ddy < radius * radius - 1e-12
    keep |= (gx == cx) & (gy == cy)
    gx, gy = gx[keep], gy[keep]
    inside = grid.in_bounds(gx, gy)
    return gx[inside], gy[inside]


def _ray_to_wall(grid: OccupancyGrid, x: float, y: float, ux: float, uy: float):
    """First occupied cell (or the last in-bounds cell) along the ray from (x, y) along u."""
    res = grid.resolution
    xmin, ymin, xmax, ymax = grid.extent
    max_len = math.hypot(xmax - xmin, ymax - ymin)
    t = np.arange(0.0, max_len + res, res / 4.0)
    ix, iy = grid.world_to_cell(x + ux * t, y + uy * t)
    inside = grid.in_bounds(ix, iy)
    if not inside[0]:
        return None
    n_in = int(np.argmin(inside)) if not inside.all() else inside.size
    ix, iy = ix[:n_in], iy[:n_in]
    hit = grid.occupied[iy, ix]
    k = int(np.argmax(hit)) if hit.any() else n_in - 1
    return int(ix[k]), int(iy[k])


def _draw_line(mask: np.ndarray, a, b) -> None:
    """Rasterise a 4-connected line between cells a=(ix, iy) and b (inclusive)."""
    cv2.line(mask, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 1, thickness=1,
             lineType=cv2.LINE_4)


def gate_exit_side(gate: Gate, robot_xy) -> bool:
    """Whether ``robot_xy`` lies on the gate's exit side: (robot - midpoint) . dir > 0."""
    mid = gate.midpoint
    d = gate.direction
    return (robot_xy[0] - mid.x) * math.cos(d) + (robot_xy[1] - mid.y) * math.sin(d) > 0.0


def rule_obstacles(grid: OccupancyGrid, cones: Iterable[Cone] = (), gates: Iterable[Gate] = (),
                   robot_xy: Optional[Sequence[float]] = None,
                   cone_radius: float = CONE_BASE_RADIUS_M) -> np.ndarray:
    """Lethal cells the rules add (cones, closed gate flanks, closed one-way doors): bool mask."""
    mask = np.zeros((grid.height, grid.width), dtype=np.uint8)
    all_cones = list(cones)
    gates = list(gates)
    for g in gates:
        all_cones.extend((g.left, g.right))
    for c in all_cones:
        if not (math.isfinite(c.x) and math.isfinite(c.y)):
            continue
        gx, gy = _disc_cells(grid, c.x, c.y, cone_radius)
        mask[gy, gx] = 1
    for g in gates:
        a, b = g.left, g.right
        if not all(math.isfinite(v) for v in (a.x, a.y, b.x, b.y)):
            continue
        length = math.hypot(a.x - b.x, a.y - b.y)
        if length <= 0.0:
            continue
        ux, uy = (a.x - b.x) / length, (a.y - b.y) / length
        ca = grid.world_to_cell(a.x, a.y)
        cb = grid.world_to_cell(b.x, b.y)
        for cone_cell, cone, sx, sy in ((ca, a, ux, uy), (cb, b, -ux, -uy)):
            end = _ray_to_wall(grid, cone.x, cone.y, sx, sy)
            if end is not None:
                _draw_line(mask, cone_cell, end)
        if robot_xy is not None and gate_exit_side(g, robot_xy):
            _draw_line(mask, ca, cb)
    return mask.astype(bool)


def build_costmap(grid: OccupancyGrid, cones: Iterable[Cone] = (), gates: Iterable[Gate] = (),
                  robot_xy: Optional[Sequence[float]] = None, robot_radius: float = ROBOT_RADIUS_M,
                  inflation_radius: float = INFLATION_RADIUS_M,
                  cost_scaling_factor: float = COST_SCALING_FACTOR, *,
                  unknown_cost: int = UNKNOWN_COST) -> Costmap:
    """Build the inflated costmap of ``grid`` with the rules' obstacles (see module doc).

    ``robot_xy`` (map frame, m) decides which one-way doors are closed; ``None`` closes none.
    The map's own inflation is cached per grid, the rules' cells are inflated in a window,
    so rebuilding with new cones and gates is cheap.
    """
    if not 0 <= int(unknown_cost) <= LETHAL:
        raise ValueError(f"unknown_cost must be in 0..{LETHAL}, got {unknown_cost}")
    if not (robot_radius >= 0.0 and inflation_radius >= robot_radius and cost_scaling_factor >= 0.0):
        raise ValueError("need 0 <= robot_radius <= inflation_radius and cost_scaling_factor >= 0")
    base = _static_cost(grid, float(robot_radius), float(inflation_radius),
                        float(cost_scaling_factor), int(unknown_cost))
    cm = Costmap(grid, base, robot_radius, inflation_radius, cost_scaling_factor)
    # Every rule-free costmap of this grid has the same costs: share its planner data.
    cm._cache = grid._cache.setdefault(("planner", float(robot_radius), float(inflation_radius),
                                        float(cost_scaling_factor), int(unknown_cost)), {})
    extra = rule_obstacles(grid, cones, gates, robot_xy)
    if not extra.any():
        return cm
    iy, ix = np.nonzero(extra)
    cost, window = _add_obstacles(base, ix, iy, grid.resolution, robot_radius, inflation_radius,
                                  cost_scaling_factor)
    out = Costmap(grid, cost, robot_radius, inflation_radius, cost_scaling_factor)
    _derive_planner_cache(cm, out, window)
    return out

"""Global path planning on a :class:`planning.costmap.Costmap`, NavFn-like.

Owns :func:`plan_path` (A* or Dijkstra, 8-connected, goal tolerance), :class:`Plan`, and the
path helpers :func:`polyline_cost` and :func:`resample_path`; the string pulling,
:func:`planning.string_pull.prune_path`, is re-exported here.

Cost model (NavFn's): entering a cell of Nav2 cost ``c`` (< ``INSCRIBED``) costs
``step * (1 + c * COST_FACTOR / NEUTRAL_COST)`` metres-equivalent, ``step`` the move length in
metres (resolution, or sqrt(2) x resolution on a diagonal); cells of cost >= ``INSCRIBED``
are blocked. A path through free cells therefore costs its length in metres. The weights
(:func:`planning.costmap.cached_weights`) belong to the costmap.

Backends:

- ``"exact"``: the project's own A* (octile heuristic, admissible and consistent) or
  Dijkstra (``use_astar=False``), with exact sqrt(2) diagonal steps. Pure Python: exact but
  about 20x slower than pyastar2d (DIEM seed route: ~0.15 s A*, ~0.3 s Dijkstra on a
  2-core Xeon; the default map: ~35 ms A*).
- ``"pyastar2d"``: the C++ A* of the optional ``pyastar2d`` package on the same weights
  (about 20x faster). It charges a diagonal step like a straight one, so its cell path
  zigzags between equal-cost diagonals; plan_path therefore string-pulls it against the
  costmap (:func:`prune_path`, never into costlier cells than the cell path visited) and
  resamples it every resolution, which makes it about as short as the exact optimum or
  shorter (any-angle). Used by ``method="auto"`` for A* when the package is importable;
  without it ``auto`` falls back to ``"exact"``.

Shared by both: a start inside the inscribed zone (or on any blocked cell) may leave it
through inscribed (not lethal) cells within ``robot_radius`` + 2 cells; when the goal cell is
blocked or unreachable, the plan goes to the reachable traversable cell nearest to the goal
within ``tolerance`` (reachability from 8-connected components). Frames: map frame, metres.
"""
from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from planning.costmap import ESCAPE_WEIGHT, INSCRIBED, LETHAL, WEIGHT_LUT64, Costmap, cached_weights
from planning.string_pull import prune_compiled_available, prune_path  # noqa: F401 (re-exported)

_log = logging.getLogger(__name__)

SQRT2 = math.sqrt(2.0)
METHODS = ("auto", "exact", "pyastar2d")


def _labels(costmap: Costmap) -> np.ndarray:
    """8-connected component labels of the traversable cells (0 = blocked)."""
    lab = costmap._cache.get("labels")
    if lab is None:
        import cv2

        passable = np.isfinite(cached_weights(costmap)).astype(np.uint8)
        _, lab = cv2.connectedComponents(passable, connectivity=8, ltype=cv2.CV_32S)
        costmap._cache["labels"] = lab
    return lab


try:  # optional C++ A*
    import pyastar2d as _pyastar2d
except Exception:  # pragma: no cover - depends on the environment
    _pyastar2d = None

_PYASTAR_RAW: Optional[bool] = None


def pyastar2d_available() -> bool:
    """Whether the optional ``pyastar2d`` package can be used."""
    return _pyastar2d is not None


def _pyastar_search(weights: np.ndarray, start: Tuple[int, int], goal: Tuple[int, int]):
    """pyastar2d on (row, col) = (iy, ix); returns an (N, 2) array of (iy, ix) or None."""
    global _PYASTAR_RAW
    h, w = weights.shape
    if _PYASTAR_RAW is None:
        _PYASTAR_RAW = False
        try:  # the raw entry point skips the wrapper's copy and min() check
            probe = _pyastar2d.astar.astar(np.ones(4, np.float32), 2, 2, 0, 3, True, 0)
            _PYASTAR_RAW = probe is not None and len(probe) == 2
        except Exception:
            _PYASTAR_RAW = False
    if _PYASTAR_RAW:
        flat = weights.reshape(-1)
        if not flat.flags.c_contiguous:
            flat = np.ascontiguousarray(flat)
        return _pyastar2d.astar.astar(flat, h, w, start[0] * w + start[1], goal[0] * w + goal[1], True, 0)
    return _pyastar2d.astar_path(np.ascontiguousarray(weights), start, goal, allow_diagonal=True)


def _exact_list(costmap: Costmap) -> list:
    """Padded (1-cell inf border) flat Python list of weights, cached per costmap."""
    wl = costmap._cache.get("wlist")
    if wl is None:
        # one shared float object per cost value: 4x less memory than ndarray.tolist()
        table = WEIGHT_LUT64.tolist()
        codes = np.pad(costmap.cost, 1, mode="constant", constant_values=LETHAL).ravel().tolist()
        wl = list(map(table.__getitem__, codes))
        costmap._cache["wlist"] = wl
    return wl


def _exact_search(wl: list, width: int, height: int, start: Tuple[int, int],
                  goal: Tuple[int, int], use_astar: bool) -> Optional[List[Tuple[int, int]]]:
    """Exact 8-connected A*/Dijkstra on the padded weight list. Cells are (iy, ix)."""
    W = width + 2
    s = (start[0] + 1) * W + start[1] + 1
    t = (goal[0] + 1) * W + goal[1] + 1
    tx, ty = goal[1] + 1, goal[0] + 1
    n = len(wl)
    inf = math.inf
    g = [inf] * n
    closed = bytearray(n)
    parent = {}
    nbrs = ((1, 1.0), (-1, 1.0), (W, 1.0), (-W, 1.0),
            (W + 1, SQRT2), (W - 1, SQRT2), (-W + 1, SQRT2), (-W - 1, SQRT2))
    k = SQRT2 - 2.0
    g[s] = 0.0
    heap = [(0.0, 0.0, s)]
    push, pop = heapq.heappush, heapq.heappop
    found = False
    while heap:
        _, ng_neg, u = pop(heap)
        if closed[u]:
            continue
        if u == t:
            found = True
            break
        closed[u] = 1
        gu = g[u]
        for off, step in nbrs:
            v = u + off
            wv = wl[v]
            if wv == inf or closed[v]:
                continue
            ng = gu + step * wv
            if ng < g[v]:
                g[v] = ng
                parent[v] = u
                if use_astar:
                    dx = v % W - tx
                    dy = v // W - ty
                    if dx < 0:
                        dx = -dx
                    if dy < 0:
                        dy = -dy
                    f = ng + dx + dy + k * (dx if dx < dy else dy)
                else:
                    f = ng
                push(heap, (f, -ng, v))
    if not found:
        return None
    cells = []
    u = t
    while u != s:
        cells.append((u // W - 1, u % W - 1))
        u = parent[u]
    cells.append((start[0], start[1]))
    cells.reverse()
    return cells


@dataclass
class Plan:
    """A global plan: ``points`` (N, 2) map-frame metres from the start to the goal.

    ``points[0]`` is the start position itself, then the centres of the path's cells;
    the last point is the goal itself when its cell was reached, else the centre of
    ``reached_goal_cell`` (ix, iy) (goal tolerance). ``cost`` is the exact NavFn-like cost
    of the cell path (metres-equivalent: a path over free cells costs its length).
    ``cells`` (N, 2) holds the path's (ix, iy) cells; ``method`` the backend used.
    """

    points: np.ndarray
    cost: float
    reached_goal_cell: tuple
    cells: Optional[np.ndarray] = None
    method: str = "exact"

    @property
    def length_m(self) -> float:
        """Polyline length of ``points``, metres."""
        if len(self.points) < 2:
            return 0.0
        return float(np.sum(np.hypot(*np.diff(self.points, axis=0).T)))


def path_cost(costmap: Costmap, cells_iy_ix: np.ndarray) -> float:
    """Exact cost (metres-equivalent) of an 8-connected cell path given as (iy, ix) rows."""
    cells = np.asarray(cells_iy_ix, dtype=np.int64).reshape(-1, 2)
    if len(cells) < 2:
        return 0.0
    steps = np.abs(np.diff(cells, axis=0))
    if np.any(steps > 1):
        raise ValueError("cells are not 8-connected")
    length = np.where(steps.sum(axis=1) == 2, SQRT2, 1.0)
    entered = WEIGHT_LUT64[costmap.cost[cells[1:, 0], cells[1:, 1]]]
    return float(np.sum(length * entered) * costmap.resolution)


def _escape_cells(costmap: Costmap, start: Tuple[int, int]) -> Tuple[np.ndarray, np.ndarray]:
    """Blocked-but-not-lethal cells near the start that the robot may leave through."""
    res = costmap.resolution
    r = costmap.robot_radius + 2.0 * res
    n = int(math.ceil(r / res))
    iy0, ix0 = start
    ys = np.arange(max(iy0 - n, 0), min(iy0 + n + 1, costmap.height))
    xs = np.arange(max(ix0 - n, 0), min(ix0 + n + 1, costmap.width))
    gy, gx = np.meshgrid(ys, xs, indexing="ij")
    near = ((gy - iy0) ** 2 + (gx - ix0) ** 2) * res * res <= r * r
    c = costmap.cost[gy, gx]
    keep = near & (c >= INSCRIBED) & (c < LETHAL)
    return gy[keep], gx[keep]


def _goal_candidates(costmap: Costmap, weights: np.ndarray, goal_xy, tolerance: float):
    """Traversable cells (iy, ix) within ``tolerance`` of the goal, nearest first.

    The goal's own cell, when traversable, always comes first.
    """
    grid = costmap.grid
    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    gix, giy = grid.world_to_cell(gx, gy)
    res = costmap.resolution
    n = int(math.ceil(max(tolerance, 0.0) / res)) + 1
    ys = np.arange(max(giy - n, 0), min(giy + n + 1, costmap.height))
    xs = np.arange(max(gix - n, 0), min(gix + n + 1, costmap.width))
    if ys.size == 0 or xs.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    cy, cx = np.meshgrid(ys, xs, indexing="ij")
    wx, wy = grid.cell_to_world(cx, cy)
    d = np.hypot(wx - gx, wy - gy)
    own = (cx == gix) & (cy == giy)
    keep = ((d <= tolerance) | own) & np.isfinite(weights[cy, cx])
    cy, cx, d, own = cy[keep], cx[keep], d[keep], own[keep]
    order = np.lexsort((cx, cy, d, ~own))
    return np.stack([cy[order], cx[order]], axis=1)


@dataclass(frozen=True)
class _Request:
    """A checked plan request: start and goal (map frame, m), tolerance (m, >= 0), the search
    cells (iy, ix) and the backend."""

    sx: float
    sy: float
    gx: float
    gy: float
    tolerance: float
    start: Tuple[int, int]
    goal_cell: Tuple[int, int]
    fast: bool


def _check_request(costmap: Costmap, start_xy, goal_xy, tolerance, use_astar: bool,
                   method: str) -> Optional[_Request]:
    """The request in cells, or None (non-finite input, logged; start off the map).

    Raises ValueError for an unknown method, RuntimeError for ``"pyastar2d"`` when missing.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    sx, sy, gx, gy = (float(v) for v in (start_xy[0], start_xy[1], goal_xy[0], goal_xy[1]))
    if not all(math.isfinite(v) for v in (sx, sy, gx, gy, float(tolerance))):
        # bad data in a running pipeline: no plan, never a crash
        _log.warning("plan_path: non-finite start %r / goal %r / tolerance %r: no plan",
                     start_xy, goal_xy, tolerance)
        return None
    if method == "pyastar2d" and _pyastar2d is None:
        raise RuntimeError("plan_path(method='pyastar2d'): the pyastar2d package is not installed")
    fast = use_astar and _pyastar2d is not None and method in ("auto", "pyastar2d")
    grid = costmap.grid
    six, siy = grid.world_to_cell(sx, sy)
    if not grid.in_bounds(six, siy):
        return None
    gix, giy = grid.world_to_cell(gx, gy)
    return _Request(sx, sy, gx, gy, max(float(tolerance), 0.0), (siy, six), (giy, gix), fast)


def _reachable_labels(costmap: Costmap, weights: np.ndarray, start: Tuple[int, int],
                      esc_y: np.ndarray, esc_x: np.ndarray) -> set:
    """Component labels the start can reach: its own, or (a blocked start) those of the
    traversable cells touching the escape zone or the start cell."""
    lab = _labels(costmap)
    if np.isfinite(weights[start]):
        return {int(lab[start])}
    ys = np.concatenate([esc_y, [start[0]]])
    xs = np.concatenate([esc_x, [start[1]]])
    found = set()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            yy, xx = ys + dy, xs + dx
            ok = (yy >= 0) & (yy < costmap.height) & (xx >= 0) & (xx < costmap.width)
            found.update(int(v) for v in np.unique(lab[yy[ok], xx[ok]]))
    found.discard(0)
    return found


def _searcher(costmap: Costmap, weights: np.ndarray, req: _Request, use_astar: bool,
              esc_y: np.ndarray, esc_x: np.ndarray) -> Callable:
    """``search(target (iy, ix)) -> (N, 2) (iy, ix) cells or None`` on the request's backend,
    with the escape cells opened (``ESCAPE_WEIGHT``) when the start is blocked."""
    start = req.start
    if req.fast:
        w_search = weights
        if esc_y.size:
            w_search = weights.copy()
            w_search[esc_y, esc_x] = ESCAPE_WEIGHT

        def search(target):
            path = _pyastar_search(w_search, start, target)
            return None if path is None else np.asarray(path, dtype=np.int64).reshape(-1, 2)
        return search
    wl = _exact_list(costmap)
    W = costmap.width + 2

    def search(target):
        saved = []
        for yy, xx in zip(esc_y.tolist(), esc_x.tolist()):
            i = (yy + 1) * W + xx + 1
            saved.append((i, wl[i]))
            wl[i] = ESCAPE_WEIGHT
        try:
            cells = _exact_search(wl, costmap.width, costmap.height, start, target, use_astar)
        finally:
            for i, v in saved:
                wl[i] = v
        return None if cells is None else np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    return search


def _search_goal(costmap: Costmap, search: Callable, candidates: np.ndarray, goal_cell,
                 reachable: Callable[[], set]):
    """(cells, target) of the first goal candidate the search reaches, or (None, None).

    The goal cell itself is tried first, before labelling, when it heads the candidates and
    no labels are cached; then candidates in reachable components, at most four searches."""
    cells = target = None
    first = (int(candidates[0][0]), int(candidates[0][1]))
    if first == goal_cell and costmap._cache.get("labels") is None:
        cells, target = search(first), first
    if cells is not None:
        return cells, target
    labels = _labels(costmap)
    ok = reachable()
    tried = 0
    for cy, cx in candidates:
        cand = (int(cy), int(cx))
        if int(labels[cand]) not in ok or cand == target:
            continue
        cells = search(cand)
        tried += 1
        if cells is not None:
            return cells, cand
        if tried >= 4:  # the escape zone can over-estimate reachability; stop early
            break
    return None, None


def _escape_cost(costmap: Costmap, cells: np.ndarray) -> float:
    """Cost of a cell path as searched from a blocked start: blocked cells at ESCAPE_WEIGHT."""
    c = costmap.cost[cells[1:, 0], cells[1:, 1]]
    entered = np.where(c >= INSCRIBED, ESCAPE_WEIGHT, WEIGHT_LUT64[np.minimum(c, INSCRIBED - 1)])
    steps = np.abs(np.diff(cells, axis=0))
    length = np.where(steps.sum(axis=1) == 2, SQRT2, 1.0)
    return float(np.sum(length * entered) * costmap.resolution)


def _cell_points(costmap: Costmap, cells: np.ndarray, req: _Request, target) -> np.ndarray:
    """(N >= 2, 2) map-frame points of a cell path: the start itself, the cell centres, and the
    goal itself when its cell was reached."""
    wx, wy = costmap.grid.cell_to_world(cells[:, 1], cells[:, 0])
    pts = np.stack([np.atleast_1d(wx), np.atleast_1d(wy)], axis=1)
    if len(pts) == 1:
        pts = np.vstack([pts, pts])
    pts[0] = (req.sx, req.sy)
    pts[-1] = (req.gx, req.gy) if target == req.goal_cell else pts[-1]
    return pts


def _smoothed(costmap: Costmap, pts: np.ndarray) -> np.ndarray:
    """String-pulled and resampled points; the escape from a blocked start is left as
    searched, smoothing starts at the first free cell."""
    own = costmap.costs_at_world(pts[:, 0], pts[:, 1])
    k = int(np.argmax(own < INSCRIBED)) if np.any(own < INSCRIBED) else len(pts) - 1
    tail = resample_path(prune_path(costmap, pts[k:]), costmap.resolution)
    return np.vstack([pts[:k], tail])


def plan_path(costmap: Costmap, start_xy: Sequence[float], goal_xy: Sequence[float],
              tolerance: float = 0.5, use_astar: bool = True, *, method: str = "auto",
              smooth: Optional[bool] = None) -> Optional[Plan]:
    """Plan from ``start_xy`` to ``goal_xy`` (map frame, m) on ``costmap``; None if unreachable.

    8-connected, cost-aware like NavFn (module doc). ``use_astar=False`` runs Dijkstra
    (always the exact backend). ``tolerance`` (m): when the goal cell is blocked or
    unreachable, plan to the reachable traversable cell nearest to the goal within it.
    ``method``: ``"auto"`` (pyastar2d for A* when installed, else exact), ``"exact"`` or
    ``"pyastar2d"`` (raises RuntimeError when the package is missing).
    ``smooth``: string-pull the cell path (:func:`prune_path`) and resample it every
    resolution; ``None`` (default) smooths the pyastar2d backend's paths only, whose
    equal-cost diagonals zigzag. A smoothed plan's ``cost`` is :func:`polyline_cost` of its
    points; ``cells`` always holds the searched cell path.
    Non-finite coordinates give None (logged); an unknown method raises ValueError.
    """
    req = _check_request(costmap, start_xy, goal_xy, tolerance, use_astar, method)
    if req is None:
        return None
    weights = cached_weights(costmap)
    candidates = _goal_candidates(costmap, weights, (req.gx, req.gy), req.tolerance)
    if len(candidates) == 0:
        return None
    esc_y, esc_x = (np.zeros(0, np.int64),) * 2
    if not np.isfinite(weights[req.start]):
        esc_y, esc_x = _escape_cells(costmap, req.start)
    search = _searcher(costmap, weights, req, use_astar, esc_y, esc_x)
    cells, target = _search_goal(costmap, search, candidates, req.goal_cell,
                                 lambda: _reachable_labels(costmap, weights, req.start, esc_y, esc_x))
    if cells is None:
        return None
    pts = _cell_points(costmap, cells, req, target)
    if req.fast if smooth is None else smooth:
        pts = _smoothed(costmap, pts)
        cost = polyline_cost(costmap, pts)
    elif esc_y.size:  # cost with the escape cells' weight, as searched
        cost = _escape_cost(costmap, cells)
    else:
        cost = path_cost(costmap, cells)
    return Plan(points=pts, cost=cost, reached_goal_cell=(target[1], target[0]),
                cells=np.stack([cells[:, 1], cells[:, 0]], axis=1),
                method="pyastar2d" if req.fast else "exact")


# ------------------------------------------------------------------ path helpers


def polyline_cost(costmap: Costmap, points: np.ndarray) -> float:
    """NavFn-like cost of a polyline (metres-equivalent): integral of the cell weight.

    Sampled every half cell; inscribed cells count with the escape weight, lethal or
    off-map ones make the cost infinite.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return 0.0
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    n = np.maximum(np.ceil(lengths / (0.5 * costmap.resolution)).astype(np.int64), 1)
    idx = np.repeat(np.arange(len(seg)), n)
    frac = (np.arange(idx.size) - np.repeat(np.cumsum(n) - n, n) + 0.5) / np.repeat(n, n)
    xs = pts[idx, 0] + seg[idx, 0] * frac
    ys = pts[idx, 1] + seg[idx, 1] * frac
    c = costmap.costs_at_world(xs, ys)
    w = np.where(c >= INSCRIBED, ESCAPE_WEIGHT, WEIGHT_LUT64[np.minimum(c, INSCRIBED - 1)])
    w = np.where(c >= LETHAL, np.inf, w)
    return float(np.sum(w * np.repeat(lengths / n, n)))


def resample_path(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along the polyline (endpoints kept), map frame."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2 or spacing <= 0.0:
        return pts.copy()
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total <= 0.0:
        return pts[[0, -1]].copy()
    n = max(int(math.ceil(total / spacing)), 1)
    q = np.linspace(0.0, total, n + 1)
    return np.stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])], axis=1)

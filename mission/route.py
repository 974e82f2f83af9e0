"""Gates on the route (SPEC section 1): which gates the shortest legal route passes through.

The judge's view of what a run had to do. On the bench generator's coarse free-space grid
(:class:`planning.freespace.FreeSpace`: cells where the robot fits), every gate's
cross-section is closed from wall to wall (the free distance along the gate's line beyond
each cone, at most 5 m: going around a gate's outside within pass range breaks a cone rule),
static obstacles of the scenario are closed too, and each gate becomes a one-way edge from a
point before it to a point after it in its legal direction (a gate seen reversed is a closed
door). Shortest distances inside the cut free space come from Dijkstra runs from the start
and from each gate's exit; the route is the shortest path over that small graph. Map frame,
metres.
"""
from __future__ import annotations

import heapq
import math
from typing import Any, Optional, Sequence

import numpy as np

from planning.freespace import ROBOT_CLEARANCE_M, FreeSpace, block_box, block_disc, block_line
from planning.rules import Gate

SIDE_M = 0.45  # the gate's entry and exit points lie this far before and after its midpoint
CUT_REACH_M = 5.0


class RouteGates:
    """Gates on the shortest legal route between points, for one map, gate set and obstacles."""

    def __init__(self, grid: Any, gates: Sequence[Gate], obstacles: Sequence = (),
                 fs: Optional[FreeSpace] = None) -> None:
        self.fs = fs = fs or FreeSpace(grid)
        self.gates = list(gates)
        mask = fs.passable.copy()
        for ob in obstacles:
            if getattr(ob, "box", None) is not None:
                block_box(fs, mask, ob.box, ROBOT_CLEARANCE_M)
            elif not getattr(ob, "moving", False):
                block_disc(fs, mask, ob.circle[0], ob.circle[1], ob.circle[2] + ROBOT_CLEARANCE_M)
        self.entries, self.exits = [], []
        for gate in self.gates:
            left = np.array([gate.left.x, gate.left.y])
            right = np.array([gate.right.x, gate.right.y])
            u = (left - right) / max(float(np.hypot(*(left - right))), 1e-9)
            wl, _ = fs.cross_section(left[None, :], u[None, :], CUT_REACH_M)
            wr, _ = fs.cross_section(right[None, :], -u[None, :], CUT_REACH_M)
            block_line(fs, mask, left + u * float(wl[0]), right - u * float(wr[0]))
        self.mask = mask
        self._cache: dict = {}
        for gate in self.gates:
            mid = np.array([gate.midpoint.x, gate.midpoint.y])
            d = np.array([math.cos(gate.direction), math.sin(gate.direction)])
            self.entries.append(self._snap(mid, -d))
            self.exits.append(self._snap(mid, d))

    def _cell(self, xy: np.ndarray) -> Optional[tuple[int, int]]:
        ix, iy = self.fs.to_coarse(float(xy[0]), float(xy[1]))
        if 0 <= ix < self.fs.cw and 0 <= iy < self.fs.ch and self.mask[iy, ix]:
            return ix, iy
        return None

    def _snap(self, mid: np.ndarray, d: np.ndarray) -> Optional[tuple[int, int]]:
        for k in np.arange(SIDE_M, 1.6, 0.1):
            cell = self._cell(mid + d * k)
            if cell is not None:
                return cell
        return None

    def _near_cell(self, xy: np.ndarray) -> Optional[tuple[int, int]]:
        """The passable cell of ``xy``, else the nearest one within 0.5 m."""
        cell = self._cell(xy)
        if cell is not None:
            return cell
        ix, iy = self.fs.to_coarse(float(xy[0]), float(xy[1]))
        best, best_d = None, math.inf
        r = 5
        for jy in range(max(iy - r, 0), min(iy + r + 1, self.fs.ch)):
            for jx in range(max(ix - r, 0), min(ix + r + 1, self.fs.cw)):
                if self.mask[jy, jx] and (jx - ix) ** 2 + (jy - iy) ** 2 < best_d:
                    best, best_d = (jx, jy), (jx - ix) ** 2 + (jy - iy) ** 2
        return best

    def _distances(self, cell: tuple[int, int]) -> np.ndarray:
        """Shortest distances (m) in the cut free space from ``cell`` (cached: a gate's exit is
        a source for every query)."""
        if cell not in self._cache:
            self._cache[cell] = self.fs.dijkstra(cell, self.mask)[0]
        return self._cache[cell]

    def on_route(self, start_xy: Sequence[float], goal_xy: Sequence[float]) -> Optional[list[int]]:
        """Indices of the gates the shortest legal route from ``start_xy`` to ``goal_xy``
        passes through, in order; None when no legal route exists."""
        start = self._near_cell(np.asarray(start_xy, float))
        goal = self._near_cell(np.asarray(goal_xy, float))
        if start is None or goal is None:
            return None
        n = len(self.gates)
        # graph nodes: 0 = start, 1 = goal, 2 + 2i = entry of gate i, 3 + 2i = its exit
        cells = {0: start, 1: goal}
        for i in range(n):
            if self.entries[i] is not None and self.exits[i] is not None:
                cells[2 + 2 * i], cells[3 + 2 * i] = self.entries[i], self.exits[i]
        edges: dict[int, list[tuple[float, int]]] = {}
        targets = [k for k in cells if k == 1 or (k >= 2 and k % 2 == 0)]
        for src in [k for k in cells if k == 0 or (k >= 3 and k % 2 == 1)]:
            dist = self._distances(cells[src])
            for dst in targets:
                ix, iy = cells[dst]
                if math.isfinite(dist[iy, ix]):
                    edges.setdefault(src, []).append((float(dist[iy, ix]), dst))
        for i in range(n):
            if 2 + 2 * i in cells:
                edges.setdefault(2 + 2 * i, []).append((2.0 * SIDE_M, 3 + 2 * i))
        best = {0: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, 0)]
        while heap:
            du, u = heapq.heappop(heap)
            if du > best.get(u, math.inf):
                continue
            if u == 1:
                break
            for w, v in edges.get(u, ()):
                if du + w < best.get(v, math.inf):
                    best[v], prev[v] = du + w, u
                    heapq.heappush(heap, (du + w, v))
        if 1 not in best:
            return None
        order, node = [], 1
        while node in prev:
            p = prev[node]
            if p >= 2 and p % 2 == 0 and node == p + 1:
                order.append((p - 2) // 2)
            node = p
        return order[::-1]

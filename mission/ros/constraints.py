"""Planning constraints as obstacle points for stock Nav2 (the robot's planner).

Owns: turning the port's :class:`behaviours.robot.PlanningConstraints` (known cones and gates, map
frame) into 2D points that Nav2's obstacle/voxel layer marks as an extra observation source, so
that NavFn plans by the rules of SPEC section 1:

- points on each cone (centre and a ring of the base radius, 0.075 m);
- across every one-way passage the robot is on the exit side of -- a gate it has passed (a
  closed one-way door), the side of a single cone that may not be crossed from where the robot
  is -- points along the passage (:func:`planning.passages.one_way_passages`, shared with the
  simulator's navigation server). With its hysteresis: a passage closes once the robot is
  more than ``door_margin_m`` beyond its line and opens again only once the robot is that
  far back on the entry side, so it never closes on the robot while it passes through
  (:class:`DoorState`, :class:`planning.passages.PassageState`);
- on each gate's outer flanks: from each cone outwards along the cone-cone line to the nearest
  occupied map cell (at most ``flank_max_m``), so that the robot never goes around a gate.

Same rules as planning/costmap.py applies in the simulator. Map frame, metres. No ROS import:
:mod:`mission.ros.adapter` packs the result into a sensor_msgs/PointCloud2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Protocol, Sequence, Tuple

import numpy as np

from behaviours.robot import PlanningConstraints
from planning.passages import PassageState, narrow_shut, one_way_passages, passage_points
from planning.rules import CONE_BASE_RADIUS_M


class OccupancyLookup(Protocol):
    """What the flank search needs of a map: is the world point (m, map frame) occupied?"""

    def occupied_world(self, x: float, y: float) -> bool: ...


@dataclass
class GridView:
    """A nav_msgs/OccupancyGrid reduced to what the constraints need (no rotation of the origin).

    occupied: bool array (height, width), row 0 at the map's ``origin`` y (y up); cells with
              occupancy >= ``threshold`` (0-100) or, when ``unknown_is_occupied``, -1.
    free: cells with occupancy 0-25 (map_server's free cells), for the localization health.
    origin: map-frame (x, y) of the lower-left corner of cell (0, 0); resolution m/cell.
    Outside the grid counts as occupied (a wall).
    """

    occupied: np.ndarray
    origin: Tuple[float, float]
    resolution: float
    free: Optional[np.ndarray] = None   # cells with occupancy 0..free_threshold (for localization)

    @classmethod
    def from_data(cls, data: Sequence[int], width: int, height: int, resolution: float,
                  origin: Tuple[float, float], threshold: int = 65,
                  unknown_is_occupied: bool = False) -> "GridView":
        arr = np.asarray(data, dtype=np.int16).reshape(height, width)
        occ = arr >= threshold
        if unknown_is_occupied:
            occ |= arr < 0
        free = (arr >= 0) & (arr <= 25)
        return cls(occ, (float(origin[0]), float(origin[1])), float(resolution), free)

    def occupied_world(self, x: float, y: float) -> bool:
        ix = math.floor((x - self.origin[0]) / self.resolution)
        iy = math.floor((y - self.origin[1]) / self.resolution)
        h, w = self.occupied.shape
        if not (0 <= ix < w and 0 <= iy < h):
            return True
        return bool(self.occupied[iy, ix])


@dataclass(frozen=True)
class ConstraintParams:
    """spacing_m: distance between points (<= the costmap resolution, 0.06 m in the seed);
    cone_radius_m: ring radius of a cone; flank_max_m: longest flank closed when no wall is found."""

    spacing_m: float = 0.05
    cone_radius_m: float = CONE_BASE_RADIUS_M
    flank_max_m: float = 3.0
    door_margin_m: float = 0.25  # as the simulator's nav server (mission.sim.params.NavParams)


def _segment(ax: float, ay: float, bx: float, by: float, spacing: float) -> np.ndarray:
    n = max(2, int(math.ceil(math.hypot(bx - ax, by - ay) / spacing)) + 1)
    s = np.linspace(0.0, 1.0, n)
    return np.column_stack([ax + s * (bx - ax), ay + s * (by - ay)])


def cone_points(x: float, y: float, radius: float, spacing: float) -> np.ndarray:
    """Centre plus a ring of points of ``radius`` around (x, y)."""
    n = max(6, int(math.ceil(2 * math.pi * radius / spacing)))
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    ring = np.column_stack([x + radius * np.cos(a), y + radius * np.sin(a)])
    return np.vstack([[x, y], ring])


def flank_end(x: float, y: float, ux: float, uy: float, grid: Optional[OccupancyLookup],
              max_len: float, step: float) -> Tuple[float, float]:
    """Walk from (x, y) along unit (ux, uy) until an occupied cell or ``max_len``; the end point."""
    if grid is None:
        return x + ux * max_len, y + uy * max_len
    d = step
    while d < max_len:
        px, py = x + ux * d, y + uy * d
        if grid.occupied_world(px, py):
            return px, py
        d += step
    return x + ux * max_len, y + uy * max_len


DoorState = PassageState  # which one-way passages are closed, with hysteresis (planning.passages)


def constraint_points(constraints: PlanningConstraints, robot_xy: Optional[Tuple[float, float]],
                      grid: Optional[OccupancyLookup] = None,
                      params: ConstraintParams = ConstraintParams(),
                      doors: Optional[DoorState] = None) -> np.ndarray:
    """All constraint points, (N, 2) float array in the map frame (m). ``doors`` keeps the
    hysteresis between calls; without it a passage is closed past ``params.door_margin_m``."""
    parts = []
    sp = params.spacing_m
    for cone in constraints.cones:
        parts.append(cone_points(cone.x, cone.y, params.cone_radius_m, sp))
    for gate in constraints.gates:
        l, r = gate.left, gate.right
        parts.append(cone_points(l.x, l.y, params.cone_radius_m, sp))
        parts.append(cone_points(r.x, r.y, params.cone_radius_m, sp))
        w = gate.width
        if w <= 1e-6:
            continue
        ux, uy = (l.x - r.x) / w, (l.y - r.y) / w  # right -> left
        ex, ey = flank_end(l.x, l.y, ux, uy, grid, params.flank_max_m, sp)
        parts.append(_segment(l.x, l.y, ex, ey, sp))
        ex, ey = flank_end(r.x, r.y, -ux, -uy, grid, params.flank_max_m, sp)
        parts.append(_segment(r.x, r.y, ex, ey, sp))
    cells = grid if hasattr(grid, "occupied") else None  # where single cones' cuts end
    passages = one_way_passages(constraints.cones, [g for g in constraints.gates if g.width > 1e-6], cells)
    if doors is not None:
        closed = doors.update(passages, robot_xy)
    else:
        closed = [narrow_shut(p, robot_xy) or (robot_xy is not None and p.depth(*robot_xy) > params.door_margin_m)
                  for p in passages]
    parts.append(passage_points(passages, closed, sp))
    parts = [p for p in parts if len(p)]
    if not parts:
        return np.zeros((0, 2))
    return np.vstack(parts)

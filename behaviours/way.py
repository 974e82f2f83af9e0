"""Whether a gate is on the way to the goal: the check that keeps the tree from chasing a gate
seen down a side corridor.

A gate is on the way when going to it and then on to the goal adds at most ``detour_max_m``
to the way from the robot to the goal: straight-line distance robot -> gate (a lower bound of
the drive there) + planned path length gate -> goal, against the planned path length robot ->
goal, both on the static map's costmap (walls only, no rules: the gates' one-way doors could
only lengthen the ways, so this never calls an on-route gate off it for their sake). A gate
off the way is not targeted; if the route does lead through it, the planner's path (which
keeps every door's direction) still takes the robot through. Map frame, metres.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional, Tuple

from planning.costmap import build_costmap
from planning.planner import plan_path

#: a judgement of a gate is redone once the robot moved this far (m)
REJUDGE_AFTER_M = 2.0


class WayToGoal:
    """Path lengths to the goal on ``grid`` (an OccupancyGrid), cached: per gate track, and a
    judgement per track until the robot moved ``REJUDGE_AFTER_M``."""

    def __init__(self, grid: Any, detour_max_m: float):
        self.grid = grid
        self.detour_max_m = float(detour_max_m)
        self._costmap = None
        self._to_goal: Dict[Tuple[int, Tuple[float, float]], Optional[float]] = {}
        self._verdicts: Dict[int, Tuple[float, float, bool, float]] = {}

    def _length(self, start, goal) -> Optional[float]:
        if self._costmap is None:
            self._costmap = build_costmap(self.grid)
        plan = plan_path(self._costmap, start, goal, tolerance=0.5)
        return None if plan is None else plan.length_m

    def detour_m(self, track_id: int, robot_xy, gate_xy, goal_xy) -> Optional[float]:
        """Extra metres a pass through the gate adds to the way to the goal; None when a way
        is not known (no map, no path)."""
        if self.grid is None:
            return None
        key = (track_id, (round(gate_xy[0], 1), round(gate_xy[1], 1)), (round(goal_xy[0], 2), round(goal_xy[1], 2)))
        if key not in self._to_goal:
            self._to_goal[key] = self._length(gate_xy, goal_xy)
        via = self._to_goal[key]
        direct = self._length(robot_xy, goal_xy)
        if via is None or direct is None:
            return None
        return math.hypot(gate_xy[0] - robot_xy[0], gate_xy[1] - robot_xy[1]) + via - direct

    def on_the_way(self, track_id: int, robot_xy, gate_xy, goal_xy) -> Tuple[bool, Optional[float]]:
        """(on the way, detour m); a judgement holds until the robot moved REJUDGE_AFTER_M."""
        held = self._verdicts.get(track_id)
        if held is not None and math.hypot(robot_xy[0] - held[0], robot_xy[1] - held[1]) < REJUDGE_AFTER_M:
            return held[2], held[3]
        detour = self.detour_m(track_id, robot_xy, gate_xy, goal_xy)
        ok = detour is None or detour <= self.detour_max_m
        self._verdicts[track_id] = (float(robot_xy[0]), float(robot_xy[1]), ok, detour)
        return ok, detour

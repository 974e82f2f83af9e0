"""Checks of a scenario against its map before anything runs (``cone-mission sim --check``).

:func:`check_geometry` raises a :class:`mission.scenario.ScenarioError` (bad input, exit 2)
for a start, goal, cone or kidnap target that is off the map or in a wall, a robot pose
(start, goal, kidnap target) whose footprint (the robot's 0.17 m contact disc) touches a
wall, a start or kidnap target in contact with a cone or a static obstacle, and two cones
closer than their bases. The error names the file, the line and the field (``cones[3]``,
``kidnaps[0].to``).

:func:`legal_route_problem` answers whether the goal can be reached by a legal route at
all: the free space of a costmap like the robot's (the map, the cones, the static
obstacles; planning/), cut along every gate, each gate a one-way connection in its legal
direction, searched from the start. A scenario that fails it is a mission that cannot succeed: the
run ends at once with reason ``no_legal_path`` (exit 1), not a bad input.

Map frame, metres throughout.
"""
from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from mission.scenario import Scenario, ScenarioError
from planning.geometry import Pose2D
from planning.rules import CONE_BASE_RADIUS_M

#: the robot's contact disc (m): the simulator's and the judge's
ROBOT_CONTACT_RADIUS_M = 0.17


def _fail(scenario: Scenario, key: str, message: str) -> None:
    line = scenario.lines.get(key) if getattr(scenario, "lines", None) else None
    raise ScenarioError(message, file=str(scenario.source) if scenario.source else None,
                        line=line, field=key)


def _disc_hits_wall(grid: Any, x: float, y: float, radius: float) -> bool:
    """Whether a disc (centre, radius in m) overlaps an occupied cell (exact disc-square test)."""
    res = float(grid.resolution)
    ox, oy = float(grid.origin[0]), float(grid.origin[1])
    span = int(math.ceil(radius / res)) + 1
    ix, iy = grid.world_to_cell(x, y)
    x0, x1 = max(ix - span, 0), min(ix + span + 1, grid.width)
    y0, y1 = max(iy - span, 0), min(iy + span + 1, grid.height)
    if x0 >= x1 or y0 >= y1:
        return False
    cy, cx = np.nonzero(np.asarray(grid.occupied)[y0:y1, x0:x1])
    if len(cx) == 0:
        return False
    px = ox + (cx + x0 + 0.5) * res
    py = oy + (cy + y0 + 0.5) * res
    half = res / 2.0
    dx = np.maximum(np.abs(x - px) - half, 0.0)
    dy = np.maximum(np.abs(y - py) - half, 0.0)
    return bool(np.any(dx * dx + dy * dy < radius * radius))


def _on_map(grid: Any, x: float, y: float) -> bool:
    xmin, ymin, xmax, ymax = grid.extent
    return xmin <= x < xmax and ymin <= y < ymax


def _place_problem(grid: Any, x: float, y: float, radius: float, what: str) -> Optional[str]:
    """Why a footprint of ``radius`` (m; 0: the point only) at (x, y) cannot stand there, or None."""
    if not _on_map(grid, x, y):
        xmin, ymin, xmax, ymax = grid.extent
        return (f"({x:g}, {y:g}) is off the map (x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g} m)")
    ix, iy = grid.world_to_cell(x, y)
    if grid.occupied[iy, ix]:
        return f"({x:g}, {y:g}) is inside a wall"
    if radius > 0.0 and _disc_hits_wall(grid, x, y, radius):
        return f"({x:g}, {y:g}) is too close to a wall: {what} ({radius:g} m) touches it"
    return None


def _contact_with_things(scenario: Scenario, x: float, y: float, radius: float,
                         static_only: bool) -> Optional[str]:
    """The first cone or static obstacle a disc at (x, y) touches, as words, or None."""
    for k, cone in enumerate(scenario.cones):
        if math.hypot(cone.x - x, cone.y - y) < radius + CONE_BASE_RADIUS_M:
            return f"cones[{k}]"
    for k, ob in enumerate(scenario.obstacles):
        if ob.box is not None:
            x0, y0, x1, y1 = ob.box
            dx = max(x0 - x, x - x1, 0.0)
            dy = max(y0 - y, y - y1, 0.0)
            if dx * dx + dy * dy < radius * radius:
                return f"obstacles[{k}]"
        elif ob.circle is not None and (not ob.moving or not static_only):
            cx, cy, r = ob.circle
            if math.hypot(cx - x, cy - y) < radius + r:
                return f"obstacles[{k}]"
    return None


def check_geometry(scenario: Scenario, grid: Any,
                   robot_radius: float = ROBOT_CONTACT_RADIUS_M) -> None:
    """Raise :class:`ScenarioError` naming the field when a place in the scenario is impossible.

    Robot poses (start, goal, kidnap targets): on the map, not in a wall, the robot's disc
    clear of walls; start and kidnap targets also clear of cones and static obstacles (the
    start also of the moving obstacles' first positions). Cones: on the map, their centre
    not in a wall (a cone may stand against a wall), no two cones closer than two base radii
    (their bases would overlap).
    """
    poses: list[tuple[str, Pose2D]] = [("start", scenario.start), ("goal", scenario.goal)]
    poses += [(f"kidnaps[{i}].to", k.to) for i, k in enumerate(scenario.kidnaps)]
    for key, pose in poses:
        problem = _place_problem(grid, pose.x, pose.y, robot_radius, "the robot's footprint")
        if problem:
            _fail(scenario, key, problem)
    for k, cone in enumerate(scenario.cones):
        problem = _place_problem(grid, cone.x, cone.y, 0.0, "the cone")
        if problem:
            _fail(scenario, f"cones[{k}]", problem)
    for j in range(len(scenario.cones)):
        for i in range(j):
            a, b = scenario.cones[i], scenario.cones[j]
            gap = math.hypot(a.x - b.x, a.y - b.y)
            if gap < 2.0 * CONE_BASE_RADIUS_M:
                _fail(scenario, f"cones[{j}]",
                      f"{gap:.3f} m from cones[{i}]: cones closer than {2 * CONE_BASE_RADIUS_M:g} m "
                      f"overlap (base radius {CONE_BASE_RADIUS_M:g} m)")
    for key, pose in [("start", scenario.start)] + poses[2:]:
        hit = _contact_with_things(scenario, pose.x, pose.y, robot_radius, static_only=key != "start")
        if hit:
            _fail(scenario, key, f"({pose.x:g}, {pose.y:g}): the robot's footprint "
                                 f"({robot_radius:g} m) would touch {hit}")


def _grid_with_obstacles(grid: Any, scenario: Scenario):
    """The map with the scenario's static obstacles drawn in as occupied cells."""
    static = [ob for ob in scenario.obstacles if not ob.moving]
    if not static:
        return grid
    from planning.maps import OccupancyGrid

    occ = np.array(grid.occupied, dtype=bool)
    xs, ys = grid.cell_to_world(np.arange(grid.width), np.arange(grid.height))
    half = grid.resolution / 2.0
    for ob in static:
        if ob.box is not None:
            x0, y0, x1, y1 = ob.box
            cols = (xs + half > x0) & (xs - half < x1)
            rows = (ys + half > y0) & (ys - half < y1)
            occ[np.ix_(rows, cols)] = True
        else:
            cx, cy, r = ob.circle
            cols = np.nonzero(np.abs(xs - cx) <= r + half)[0]
            rows = np.nonzero(np.abs(ys - cy) <= r + half)[0]
            if len(cols) and len(rows):
                gx, gy = np.meshgrid(xs[cols], ys[rows])
                dx = np.maximum(np.abs(gx - cx) - half, 0.0)
                dy = np.maximum(np.abs(gy - cy) - half, 0.0)
                occ[np.ix_(rows, cols)] |= dx * dx + dy * dy < r * r
    free = np.array(grid.free, dtype=bool) & ~occ
    return OccupancyGrid(grid.resolution, grid.origin, occ, free, source=grid.source)


def legal_route_problem(scenario: Scenario, grid: Any, tolerance_m: float = 0.5) -> Optional[str]:
    """None when a legal route leads from the start to within ``tolerance_m`` of the goal;
    otherwise one sentence saying that none does (the mission's ``no_legal_path``).

    Legal as the robot plans (planning/costmap.py): the robot's centre stays where the
    costmap of the map, the cones and the static obstacles is below ``INSCRIBED``; every
    gate's outer flanks are closed; each gate cuts the free space along its cross-section
    and joins the region before it to the region after it in its legal direction only (a
    one-way door). Moving obstacles block nothing (they pass).
    """
    import cv2

    from mission.judge import pair_gates
    from planning.costmap import INSCRIBED, build_costmap, rule_obstacles

    gates = [g for _, _, g in pair_gates(scenario.cones)]
    grid = _grid_with_obstacles(grid, scenario)
    costmap = build_costmap(grid, scenario.cones)
    walls = np.zeros((grid.height, grid.width), dtype=bool)
    for gate in gates:  # flanks and the gap between the cones, as lethal 4-connected lines
        beyond = (gate.midpoint.x + math.cos(gate.direction), gate.midpoint.y + math.sin(gate.direction))
        walls |= rule_obstacles(grid, (), [gate], robot_xy=beyond)
    passable = (np.asarray(costmap.cost) < INSCRIBED) & ~walls
    _, labels = cv2.connectedComponents(passable.astype(np.uint8), connectivity=8)

    def label_near(x: float, y: float, direction: Optional[tuple[float, float]] = None,
                   reach: float = 0.3) -> int:
        """Label at (x, y), else of the nearest passable cell along ``direction`` (or around)."""
        dirs = [direction] if direction else [(math.cos(a), math.sin(a))
                                              for a in np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)]
        for s in np.arange(0.0, reach + 1e-9, grid.resolution / 2.0):
            for dx, dy in dirs:
                ix, iy = grid.world_to_cell(x + dx * s, y + dy * s)
                if grid.in_bounds(ix, iy) and labels[iy, ix]:
                    return int(labels[iy, ix])
        return 0

    edges: dict[int, set[int]] = {}
    for gate in gates:  # a gate leads from the region before it to the one after it
        ux, uy = math.cos(gate.direction), math.sin(gate.direction)
        mx, my = gate.midpoint.x, gate.midpoint.y
        before = label_near(mx, my, (-ux, -uy), reach=1.5)
        after = label_near(mx, my, (ux, uy), reach=1.5)
        if before and after and before != after:
            edges.setdefault(before, set()).add(after)
    start = label_near(scenario.start.x, scenario.start.y)
    # labels of passable cells within the goal tolerance (NavFn plans to the nearest of them)
    gx, gy = scenario.goal.x, scenario.goal.y
    n = int(math.ceil(tolerance_m / grid.resolution)) + 1
    cx, cy = grid.world_to_cell(gx, gy)
    ix, iy = np.meshgrid(np.arange(cx - n, cx + n + 1), np.arange(cy - n, cy + n + 1))
    wx, wy = grid.cell_to_world(ix, iy)
    near = grid.in_bounds(ix, iy) & (np.hypot(wx - gx, wy - gy) <= tolerance_m)
    goal_labels = {int(v) for v in labels[iy[near], ix[near]] if v}
    seen, todo = {start}, [start] if start else []
    while todo:
        u = todo.pop()
        if u in goal_labels:
            return None
        for v in edges.get(u, ()):
            if v not in seen:
                seen.add(v)
                todo.append(v)
    where = (f"from the start ({scenario.start.x:g}, {scenario.start.y:g}) to the goal "
             f"({scenario.goal.x:g}, {scenario.goal.y:g})")
    if not start:
        return f"no legal route {where}: the start has no room to move (walls, cones or obstacles around it)"
    if not goal_labels:
        return f"no legal route {where}: no free place within {tolerance_m:g} m of the goal"
    return (f"no legal route {where}: walls, static obstacles, cones and the gates' flanks close "
            f"every way, or the only ways cross a gate against its direction (one-way doors)")


def check_scenario(scenario: Scenario, grid: Any) -> Optional[str]:
    """Both checks: raises ScenarioError on impossible geometry; returns the no-route sentence
    (or None when a legal route exists)."""
    check_geometry(scenario, grid)
    return legal_route_problem(scenario, grid)


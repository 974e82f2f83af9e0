"""Planner: exact costs against a reference Dijkstra, tolerance, unreachable goals, one-way
doors and gate flanks, start inside the inflation, the pyastar2d backend and its fallback."""
from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from planning import planner
from planning.costmap import INSCRIBED, LETHAL, Costmap, build_costmap
from planning.maps import OccupancyGrid, default_map_path, load_map
from planning.planner import Plan, plan_path, prune_path, resample_path
from planning.rules import Cone, make_gate

RES = 0.05
HAVE_PYASTAR = planner.pyastar2d_available()


def reference_dijkstra(cost: np.ndarray, start, goal) -> float:
    """Textbook Dijkstra on (iy, ix): entering a cell of cost c < 253 costs step * (1 + c/62.5)."""
    h, w = cost.shape
    dist = {start: 0.0}
    heap = [(0.0, start)]
    done = set()
    while heap:
        d, (y, x) = heapq.heappop(heap)
        if (y, x) in done:
            continue
        if (y, x) == goal:
            return d * RES
        done.add((y, x))
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == dy == 0:
                    continue
                ny, nx = y + dy, x + dx
                if not (0 <= ny < h and 0 <= nx < w) or cost[ny, nx] >= INSCRIBED:
                    continue
                nd = d + math.hypot(dx, dy) * (1.0 + cost[ny, nx] * 0.8 / 50.0)
                if nd < dist.get((ny, nx), math.inf):
                    dist[(ny, nx)] = nd
                    heapq.heappush(heap, (nd, (ny, nx)))
    return math.inf


def random_costmap(rng, h=24, w=28, p_block=0.25) -> Costmap:
    cost = rng.integers(0, 253, size=(h, w)).astype(np.uint8)
    cost[rng.random((h, w)) < 0.4] = 0
    cost[rng.random((h, w)) < p_block] = rng.choice([INSCRIBED, LETHAL])
    grid = OccupancyGrid.from_occupied(cost == LETHAL, RES, origin=(-0.3, 0.2))
    return Costmap(grid, cost)


def check_valid(plan: Plan, cm: Costmap):
    cells = plan.cells
    assert np.all(np.abs(np.diff(cells, axis=0)) <= 1)  # 8-connected
    assert np.all(cm.cost[cells[1:, 1], cells[1:, 0]] < INSCRIBED)


@pytest.mark.parametrize("seed", range(12))
def test_exact_cost_equals_reference_dijkstra(seed):
    rng = np.random.default_rng(seed)
    cm = random_costmap(rng)
    free = np.argwhere(cm.cost < INSCRIBED)
    s, t = free[rng.choice(len(free), 2, replace=False)]
    sxy = cm.cell_to_world(s[1], s[0])
    txy = cm.cell_to_world(t[1], t[0])
    ref = reference_dijkstra(cm.cost, tuple(s), tuple(t))
    for use_astar in (True, False):
        p = plan_path(cm, sxy, txy, tolerance=0.0, use_astar=use_astar, method="exact")
        if math.isinf(ref):
            assert p is None
            continue
        assert p is not None and p.method == "exact"
        assert p.cost == pytest.approx(ref, rel=1e-9)
        assert p.reached_goal_cell == (t[1], t[0])
        check_valid(p, cm)
        assert np.allclose(p.points[0], sxy) and np.allclose(p.points[-1], txy)
        assert p.cost == pytest.approx(planner.path_cost(cm, p.cells[:, ::-1]))


@pytest.mark.skipif(not HAVE_PYASTAR, reason="pyastar2d not installed")
@pytest.mark.parametrize("seed", range(6))
def test_pyastar2d_backend_valid_and_never_below_optimum(seed):
    rng = np.random.default_rng(100 + seed)
    cm = random_costmap(rng, p_block=0.15)
    free = np.argwhere(cm.cost < INSCRIBED)
    s, t = free[rng.choice(len(free), 2, replace=False)]
    sxy, txy = cm.cell_to_world(s[1], s[0]), cm.cell_to_world(t[1], t[0])
    exact = plan_path(cm, sxy, txy, tolerance=0.0, method="exact")
    fast = plan_path(cm, sxy, txy, tolerance=0.0, method="pyastar2d", smooth=False)
    assert (exact is None) == (fast is None)
    if exact is not None:
        assert fast.method == "pyastar2d"
        check_valid(fast, cm)
        assert fast.cost >= exact.cost - 1e-9


def room_map():
    """6 x 4 m room, walls one cell thick, an internal wall with no opening at x = 3 m."""
    occ = np.zeros((80, 120), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[:, 60] = True
    return OccupancyGrid.from_occupied(occ, RES)


def test_unreachable_goal_returns_none():
    cm = build_costmap(room_map())
    for method in ("exact", "auto"):
        assert plan_path(cm, (1.0, 2.0), (5.0, 2.0), method=method) is None


def test_goal_inside_obstacle_plans_to_nearest_cell_within_tolerance():
    occ = np.zeros((80, 120), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[30:50, 70:90] = True  # a 1 x 1 m block from (3.5, 1.5) to (4.5, 2.5)
    cm = build_costmap(OccupancyGrid.from_occupied(occ, RES))
    goal = (3.4, 2.0)  # 0.125 m from the block's first cell centre: inscribed (blocked)
    assert cm.cost_at_world(*goal) >= INSCRIBED
    for method in ("exact", "auto"):
        p = plan_path(cm, (1.0, 2.0), goal, tolerance=0.5, method=method)
        assert p is not None
        end = np.array(cm.cell_to_world(*p.reached_goal_cell))
        d = float(np.hypot(*(end - goal)))
        assert d <= 0.5
        # nearest traversable cell to the goal: the inscribed band ends 0.175 m from the block
        iy, ix = np.nonzero(cm.cost < INSCRIBED)
        wx, wy = cm.cell_to_world(ix, iy)
        assert d == pytest.approx(np.min(np.hypot(wx - goal[0], wy - goal[1])))
        assert np.allclose(p.points[-1], end)
    # deep inside the block: nothing traversable within 0.5 m
    assert plan_path(cm, (1.0, 2.0), (4.0, 2.0), tolerance=0.5) is None
    # with a larger tolerance it is reachable again
    assert plan_path(cm, (1.0, 2.0), (4.0, 2.0), tolerance=1.0) is not None


def test_tolerance_skips_unreachable_cells():
    # the goal lies in a sealed pocket; the nearest reachable cell within tolerance is outside
    occ = np.zeros((80, 120), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[30:50, 70] = occ[30:50, 90] = True
    occ[30, 70:91] = occ[49, 70:91] = True  # a closed box 1 x 1 m, empty inside
    cm = build_costmap(OccupancyGrid.from_occupied(occ, RES))
    goal = (4.0, 2.0)
    assert cm.cost_at_world(*goal) < INSCRIBED  # free, but sealed off
    assert plan_path(cm, (1.0, 2.0), goal, tolerance=0.3) is None
    p = plan_path(cm, (1.0, 2.0), goal, tolerance=1.0, method="exact")
    end = np.array(cm.cell_to_world(*p.reached_goal_cell))
    assert 0.5 < np.hypot(*(end - goal)) <= 1.0


def test_start_in_inflated_and_inscribed_area():
    cm = build_costmap(room_map())
    for start in ((0.15, 2.0), (0.2, 0.15), (1.0, 0.3)):  # 0.1-0.25 m from a wall
        assert cm.cost_at_world(*start) > 0
        for method in ("exact", "auto"):
            p = plan_path(cm, start, (2.0, 2.0), method=method)
            assert p is not None, (start, method)
            assert np.allclose(p.points[0], start) and np.allclose(p.points[-1], (2.0, 2.0))
    # smoothing leaves the escape as searched: after it, no inscribed cell is crossed
    p = plan_path(cm, (0.15, 2.0), (2.5, 0.8), method="exact", smooth=True)
    c = cm.costs_at_world(p.points[:, 0], p.points[:, 1])
    first_free = int(np.argmax(c < INSCRIBED))
    assert np.all(c[first_free:] < INSCRIBED)
    assert np.all(c[:first_free] < LETHAL)
    # the start on the outer wall's cell itself: leaves through the inscribed band
    for method in ("exact", "auto"):
        p = plan_path(cm, (0.02, 2.0), (2.0, 2.0), method=method, smooth=False)
        assert p is not None
        assert np.all(cm.cost[p.cells[1:, 1], p.cells[1:, 0]] < LETHAL)


def test_start_on_wall_cell_leaves_only_through_non_lethal_cells():
    cm = build_costmap(room_map())
    p = plan_path(cm, (3.0 + 0.5 * RES + 0.12, 2.0), (4.0, 2.0), method="exact")
    assert p is not None
    assert np.all(cm.cost[p.cells[1:, 1], p.cells[1:, 0]] < LETHAL)
    # the same start cannot escape to the other side of the internal wall
    assert plan_path(cm, (3.0 + 0.5 * RES + 0.12, 2.0), (2.0, 2.0), method="exact") is None


def loop_map():
    """Two parallel corridors between a west and an east room: a loop.

    North corridor (short): y 2.6..4.0; south corridor (long way round via y 0.2..1.6).
    """
    occ = np.ones((90, 140), dtype=bool)  # 7 x 4.5 m, all wall
    free = np.zeros_like(occ)
    free[4:86, 4:30] = True      # west room x 0.2..1.5
    free[4:86, 110:136] = True   # east room x 5.5..6.8
    free[52:80, 30:110] = True   # north corridor y 2.6..4.0
    free[4:32, 30:110] = True    # south corridor y 0.2..1.6
    occ &= ~free
    return OccupancyGrid.from_occupied(occ, RES)


def crosses(points, x0, ylo, yhi):
    """Whether the polyline crosses the vertical segment x = x0, ylo <= y <= yhi."""
    for a, b in zip(points[:-1], points[1:]):
        if (a[0] - x0) * (b[0] - x0) <= 0 and a[0] != b[0]:
            t = (x0 - a[0]) / (b[0] - a[0])
            y = a[1] + t * (b[1] - a[1])
            if ylo <= y <= yhi:
                return True
    return False


def test_reversed_gate_forces_detour_and_none_when_all_closed():
    g = loop_map()
    start, goal = (1.0, 3.3), (6.0, 3.3)
    # gate across the north corridor whose legal direction is WEST (-x): reversed for us
    gate_n = make_gate(Cone(3.5, 2.9, "red"), Cone(3.5, 3.7, "yellow"))
    assert math.cos(gate_n.direction) == pytest.approx(-1.0)
    open_plan = plan_path(build_costmap(g), start, goal, method="exact")
    assert crosses(open_plan.points, 3.5, 2.6, 4.0)
    for method in ("exact", "auto"):
        cm = build_costmap(g, gates=[gate_n], robot_xy=start)
        p = plan_path(cm, start, goal, method=method)
        assert p is not None
        assert not crosses(p.points, 3.5, 2.6, 4.0)
        assert crosses(p.points, 3.5, 0.2, 1.6)  # the south corridor detour
        assert p.length_m > open_plan.length_m + 1.0
    # seen from the other side the same gate is legal: the short way is used, between the cones
    back = plan_path(build_costmap(g, gates=[gate_n], robot_xy=goal), goal, start, method="exact")
    assert crosses(back.points, 3.5, 2.9, 3.7)
    # both corridors closed by reversed gates: no legal path
    gate_s = make_gate(Cone(3.5, 0.5, "red"), Cone(3.5, 1.3, "yellow"))
    cm = build_costmap(g, gates=[gate_n, gate_s], robot_xy=start)
    assert plan_path(cm, start, goal) is None
    assert plan_path(cm, start, goal, method="exact") is None


def test_gate_flanks_keep_plans_between_the_cones():
    # a wide open room: without flanks the plan could go around the gate on either side
    occ = np.zeros((100, 100), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    g = OccupancyGrid.from_occupied(occ, RES)
    gate = make_gate(Cone(2.5, 1.2, "red"), Cone(2.5, 0.4, "yellow"))  # legal +x, near the south wall
    assert gate.direction == pytest.approx(0.0)
    start, goal = (1.0, 4.0), (4.0, 4.0)  # the straight line passes far north of the gate
    cm = build_costmap(g, gates=[gate], robot_xy=start)
    for method in ("exact", "auto"):
        p = plan_path(cm, start, goal, method=method)
        assert p is not None
        assert crosses(p.points, 2.5, 0.4, 1.2)  # through the gate
        assert not crosses(p.points, 2.5, 1.2 + 0.01, 5.0)  # never around its outside
        assert not crosses(p.points, 2.5, 0.0, 0.4 - 0.01)
    free_plan = plan_path(build_costmap(g), start, goal, method="exact")
    assert free_plan.length_m < 3.1


def test_lidar_points_block_a_corridor():
    g = loop_map()
    start, goal = (1.0, 3.3), (6.0, 3.3)
    cm = build_costmap(g)
    wall = np.column_stack([np.full(40, 3.0), np.linspace(2.5, 4.1, 40)])
    p = plan_path(cm.with_obstacle_points(wall), start, goal)
    assert p is not None and not crosses(p.points, 3.0, 2.6, 4.0)


def test_trivial_off_map_and_bad_input():
    cm = build_costmap(room_map())
    p = plan_path(cm, (1.0, 1.0), (1.01, 1.01), method="exact")
    assert p is not None and p.cost == 0.0 and len(p.points) == 2
    assert np.allclose(p.points, [[1.0, 1.0], [1.01, 1.01]])
    p = plan_path(cm, (1.0, 1.0), (1.01, 1.01), smooth=True)
    assert p.cost == pytest.approx(math.hypot(0.01, 0.01))
    assert plan_path(cm, (-5.0, 1.0), (1.0, 1.0)) is None
    assert plan_path(cm, (1.0, 1.0), (50.0, 1.0)) is None
    assert plan_path(cm, (math.nan, 1.0), (1.0, 1.0)) is None  # bad data: no plan, no crash
    assert plan_path(cm, (1.0, 1.0), (1.0, math.inf)) is None
    with pytest.raises(ValueError):
        plan_path(cm, (1.0, 1.0), (2.0, 1.0), method="magic")


def test_fallback_without_pyastar2d(monkeypatch):
    monkeypatch.setattr(planner, "_pyastar2d", None)
    assert not planner.pyastar2d_available()
    cm = build_costmap(room_map())
    p = plan_path(cm, (0.5, 0.5), (2.5, 3.5))
    assert p is not None and p.method == "exact"
    with pytest.raises(RuntimeError, match="pyastar2d"):
        plan_path(cm, (0.5, 0.5), (2.5, 3.5), method="pyastar2d")


def test_default_map_plans_and_smoothing():
    cm = build_costmap(load_map(default_map_path()))
    start, goal = (2.0, 7.0), (28.0, 13.0)
    exact = plan_path(cm, start, goal, method="exact")
    assert exact is not None and 26.0 < exact.length_m < 40.0
    smooth = plan_path(cm, start, goal, method="exact", smooth=True)
    assert smooth.length_m <= exact.length_m + 1e-6
    dense = resample_path(smooth.points, 0.005)
    assert np.all(cm.costs_at_world(dense[:, 0], dense[:, 1]) < INSCRIBED)
    assert np.max(np.hypot(*np.diff(smooth.points, axis=0).T)) <= RES + 1e-9
    if HAVE_PYASTAR:
        fast = plan_path(cm, start, goal)
        assert fast.method == "pyastar2d"
        assert fast.length_m < exact.length_m * 1.05
        dense = resample_path(fast.points, 0.005)
        assert np.all(cm.costs_at_world(dense[:, 0], dense[:, 1]) < INSCRIBED)
        # never costlier cells than the searched cell path visited
        raw_max = cm.cost[fast.cells[:, 1], fast.cells[:, 0]].max()
        assert cm.costs_at_world(dense[:, 0], dense[:, 1]).max() <= raw_max


def test_prune_and_resample():
    cm = build_costmap(room_map())
    p = plan_path(cm, (0.5, 0.5), (2.5, 3.5), method="exact")
    pruned = prune_path(cm, p.points)
    assert 2 <= len(pruned) < len(p.points)
    assert np.allclose(pruned[0], p.points[0]) and np.allclose(pruned[-1], p.points[-1])
    assert planner.polyline_cost(cm, pruned) <= planner.polyline_cost(cm, p.points) + 1e-6
    r = resample_path(pruned, 0.1)
    assert np.allclose(r[0], pruned[0]) and np.allclose(r[-1], pruned[-1])
    assert np.max(np.hypot(*np.diff(r, axis=0).T)) <= 0.1 + 1e-9
    zig = np.array([[0.5, 0.5], [1.0, 3.5], [2.4, 3.5]])
    assert len(prune_path(cm, zig, max_cost=INSCRIBED - 1)) == 2  # the straight segment is clear


def test_prune_keeps_corners_around_obstacles():
    occ = np.zeros((80, 120), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[30:50, 70:90] = True  # block 3.5..4.5 x 1.5..2.5
    cm = build_costmap(OccupancyGrid.from_occupied(occ, RES))
    bent = np.array([[2.8, 2.0], [2.8, 3.2], [5.2, 3.2]])
    assert len(prune_path(cm, bent)) == 3  # A -> C would cross the block
    assert len(prune_path(cm, bent, max_cost=INSCRIBED - 1)) == 3
    # a detour point that is not needed goes
    loose = np.array([[2.8, 3.2], [4.0, 3.6], [5.2, 3.2]])
    assert len(prune_path(cm, loose)) == 2


def test_diem_seed_route(shared_dir):
    y = shared_dir / "maps" / "diem_map.yaml"
    if not y.is_file():
        pytest.skip(f"{y} not present")
    cm = build_costmap(load_map(y))
    p = plan_path(cm, (-19.5, 0.0), (11.8, -9.81))
    assert p is not None and 34.0 < p.length_m < 45.0
    assert np.all(cm.costs_at_world(p.points[:, 0], p.points[:, 1]) < INSCRIBED)


def test_prune_from_a_costly_start_keeps_off_a_corner():
    """A start deep in inflation (a one-way passage just closed behind the robot) does not
    license shortcuts as costly elsewhere: past the start, the pruned path is never costlier
    than the path it replaces (else it grazes the block's corner)."""
    occ = np.zeros((80, 120), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[30:50, 70:90] = True  # block 3.5..4.5 x 1.5..2.5
    occ[16, 60:66] = True     # a wall stub just south of the start (y = 0.8..0.85)
    cm = build_costmap(OccupancyGrid.from_occupied(occ, RES))
    path = resample_path(np.array([[3.2, 1.06], [3.2, 2.95], [5.2, 2.95]]), RES)
    own = cm.costs_at_world(path[:, 0], path[:, 1])
    assert own[0] > own[2:].max()  # the start is the costliest point of the path
    pruned = resample_path(prune_path(cm, path), RES / 4.0)
    far = np.hypot(pruned[:, 0] - 3.2, pruned[:, 1] - 1.06) > 2.0 * RES
    assert cm.costs_at_world(pruned[far, 0], pruned[far, 1]).max() <= own[1:].max()

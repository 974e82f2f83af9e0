"""Costmap: Nav2 inflation values, unknown cells, cones, gate flanks, one-way doors, lidar points."""
from __future__ import annotations

import math

import numpy as np
import pytest

from planning.costmap import (FREE, INSCRIBED, LETHAL, UNKNOWN_COST, Costmap, build_costmap,
                              gate_exit_side)
from planning.maps import OccupancyGrid
from planning.rules import Cone, make_gate

RES = 0.05


def nav2_cost(d: float, r=0.175, infl=0.45, k=4.0) -> int:
    """Nav2's inflation layer, written out independently of the implementation."""
    if d == 0.0:
        return LETHAL
    if d <= r + 1e-9:
        return INSCRIBED
    if d > infl + 1e-9:
        return FREE
    return int((INSCRIBED - 1) * math.exp(-k * (d - r)))


def brute_force_costs(occupied: np.ndarray) -> np.ndarray:
    oy, ox = np.nonzero(occupied)
    h, w = occupied.shape
    out = np.zeros((h, w), dtype=int)
    for iy in range(h):
        for ix in range(w):
            d = np.min(np.hypot(ox - ix, oy - iy)) * RES
            out[iy, ix] = nav2_cost(float(d))
    return out


def test_inflation_matches_nav2_formula():
    occ = np.zeros((31, 33), dtype=bool)
    occ[15, 16] = True
    occ[3, 2] = True
    cm = build_costmap(OccupancyGrid.from_occupied(occ, RES))
    expected = brute_force_costs(occ)
    assert np.array_equal(cm.cost.astype(int), expected)
    # a few values by hand: 4 cells = 0.20 m -> 252 e^-0.1 = 228; 9 cells = 0.45 m -> 83
    assert cm.cost[15, 16] == LETHAL
    assert cm.cost[15, 19] == INSCRIBED and cm.cost[15, 20] == 228
    assert cm.cost[15, 25] == 83 and cm.cost[15, 26] == FREE
    assert cm.cost_at_world(16.5 * RES, 15.5 * RES) == LETHAL
    assert cm.cost_at_world(-1.0, 0.0) == LETHAL  # off the map


def test_inflation_other_parameters():
    occ = np.zeros((21, 21), dtype=bool)
    occ[10, 10] = True
    cm = build_costmap(OccupancyGrid.from_occupied(occ, RES), robot_radius=0.1,
                       inflation_radius=0.3, cost_scaling_factor=10.0)
    for ix in range(10, 21):
        d = (ix - 10) * RES
        assert cm.cost[10, ix] == nav2_cost(d, 0.1, 0.3, 10.0)


def grid_with_unknown():
    occ = np.zeros((20, 30), dtype=bool)
    occ[:, 0] = True
    free = ~occ
    free[5:15, 20:30] = False  # unknown block
    return OccupancyGrid(RES, (0.0, 0.0), occ, free)


def test_unknown_cells_are_costly_but_allowed_by_default():
    g = grid_with_unknown()
    cm = build_costmap(g)
    assert np.all(cm.cost[5:15, 20:30] == UNKNOWN_COST)
    assert UNKNOWN_COST < INSCRIBED
    assert np.all(cm.cost[0:5, 20:30] == FREE)  # unknown does not inflate
    assert cm.cost[10, 1] == INSCRIBED  # the wall still does


def test_unknown_as_free_or_lethal():
    g = grid_with_unknown()
    assert np.all(build_costmap(g, unknown_cost=0).cost[5:15, 20:30] == FREE)
    lethal = build_costmap(g, unknown_cost=LETHAL)
    assert np.all(lethal.cost[5:15, 20:30] == LETHAL)
    assert lethal.cost[4, 25] == INSCRIBED  # inflated like walls
    with pytest.raises(ValueError):
        build_costmap(g, unknown_cost=300)


def test_cones_are_obstacles():
    g = OccupancyGrid.from_occupied(np.zeros((40, 40), dtype=bool), RES)
    cm = build_costmap(g, cones=[Cone(1.0, 1.0, "green")])
    assert cm.cost_at_world(1.0, 1.0) == LETHAL
    assert cm.cost_at_world(1.06, 1.0) == LETHAL  # base radius 0.075
    assert cm.cost_at_world(1.0 + 0.075 + 0.15, 1.0) == INSCRIBED
    assert cm.cost_at_world(1.0 + 0.075 + 0.45 + 0.1, 1.0) == FREE
    assert build_costmap(g).cost_at_world(1.0, 1.0) == FREE  # the grid's own costmap is untouched


def corridor(width_m=2.0, length_m=6.0):
    """A horizontal corridor with walls along y = 0 and y = width (one cell thick)."""
    h = int(round(width_m / RES)) + 1
    w = int(round(length_m / RES))
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = True
    occ[-1, :] = True
    return OccupancyGrid.from_occupied(occ, RES, origin=(0.0, -0.5 * RES))


def gate_across(x=3.0, y_left=1.45, y_right=0.55):
    # legal direction +x: the left (red) cone has the larger y
    return make_gate(Cone(x, y_left, "red"), Cone(x, y_right, "yellow"))


def test_gate_flanks_closed_to_the_walls_gap_open_from_entry():
    g = corridor()
    gate = gate_across()
    assert gate.direction == pytest.approx(0.0)
    cm = build_costmap(g, gates=[gate], robot_xy=(0.5, 1.0))
    assert not gate_exit_side(gate, (0.5, 1.0))
    ix = g.world_to_cell(3.0, 0.0)[0]
    col = cm.cost[:, ix]
    ys = g.cell_to_world(ix, np.arange(g.height))[1]
    outside = (ys < 0.55) | (ys > 1.45)
    assert np.all(col[outside] == LETHAL)  # both flanks, cone to wall
    assert cm.cost_at_world(3.0, 1.0) < INSCRIBED  # the gap is traversable
    assert cm.cost_at_world(2.0, 1.0) == FREE


def test_one_way_door_closed_from_exit_side():
    g = corridor()
    gate = gate_across()
    assert gate_exit_side(gate, (5.0, 1.0))
    cm = build_costmap(g, gates=[gate], robot_xy=(5.0, 1.0))
    ix = g.world_to_cell(3.0, 0.0)[0]
    assert np.all(cm.cost[:, ix] == LETHAL)
    # no robot position: doors stay open
    assert build_costmap(g, gates=[gate]).cost_at_world(3.0, 1.0) < INSCRIBED


def test_diagonal_flank_lines_have_no_diagonal_gaps():
    # a slanted gate: the flank lines are 4-connected, so no 8-connected step crosses them
    g = OccupancyGrid.from_occupied(np.pad(np.zeros((78, 78), bool), 1, constant_values=True), RES)
    gate = make_gate(Cone(2.3, 2.3, "red"), Cone(1.7, 1.7, "yellow"))
    cm = build_costmap(g, gates=[gate], robot_radius=0.0, inflation_radius=0.0)
    lethal = cm.cost == LETHAL
    # along the line x = y the mask must be crossed only through a 4-connected block
    crossing = lethal[:-1, :-1] | lethal[1:, 1:] | lethal[1:, :-1] | lethal[:-1, 1:]
    diag_gap = (~lethal[:-1, :-1] & ~lethal[1:, 1:] & lethal[1:, :-1] & lethal[:-1, 1:]) | \
               (lethal[:-1, :-1] & lethal[1:, 1:] & ~lethal[1:, :-1] & ~lethal[:-1, 1:])
    assert crossing.any() and not diag_gap.any()


def test_with_obstacle_points_equals_full_rebuild():
    rng = np.random.default_rng(3)
    g = corridor(width_m=3.0, length_m=8.0)
    base = build_costmap(g, cones=[Cone(2.0, 1.5, "blue")])
    pts = np.column_stack([rng.uniform(0.5, 7.5, 40), rng.uniform(0.2, 2.8, 40)])
    bad = np.array([[np.nan, 1.0], [100.0, 1.0], [1.0, -50.0]])
    local = base.with_obstacle_points(np.vstack([pts, bad]))
    occ = np.array(g.occupied)
    ix, iy = g.world_to_cell(pts[:, 0], pts[:, 1])
    occ[iy, ix] = True
    full = build_costmap(OccupancyGrid.from_occupied(occ, RES, g.origin), cones=[Cone(2.0, 1.5, "blue")])
    assert np.array_equal(local.cost, full.cost)
    assert local.dropped_points == 3
    assert not np.array_equal(base.cost, local.cost)  # the original is unchanged
    assert base.with_obstacle_points(np.zeros((0, 2))) is base


def test_costmap_is_read_only_and_checks_shape():
    g = corridor()
    cm = build_costmap(g)
    with pytest.raises(ValueError):
        cm.cost[1, 1] = 0
    with pytest.raises(ValueError):
        Costmap(g, np.zeros((3, 3), np.uint8))
    assert cm.width == g.width and cm.height == g.height and cm.resolution == RES
    assert cm.world_to_cell(0.01, 0.0) == g.world_to_cell(0.01, 0.0)


def test_weights_are_the_weight_table_of_each_cost_for_whole_maps_windows_and_empty_ones():
    from planning.costmap import ESCAPE_WEIGHT, INSCRIBED, WEIGHT_LUT, weights_from_cost
    rng = np.random.default_rng(3)
    cost = rng.integers(0, 256, (61, 97)).astype(np.uint8)
    for c in (cost, cost[5:40, 3:90], cost[:1, :1]):
        w = weights_from_cost(c)
        assert w.dtype == np.float32 and w.shape == c.shape
        assert np.array_equal(w, WEIGHT_LUT[c.astype(np.int64)])
    assert weights_from_cost(np.array([[0, INSCRIBED - 1, INSCRIBED, 255]], np.uint8)).tolist() == [
        [1.0, float(WEIGHT_LUT[INSCRIBED - 1]), np.inf, np.inf]]
    assert float(WEIGHT_LUT[INSCRIBED - 1]) < ESCAPE_WEIGHT
    assert weights_from_cost(np.zeros((0, 4), np.uint8)).shape == (0, 4)

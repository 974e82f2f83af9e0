"""One-way passages (planning/passages.py): gate doors and the two sides of a single cone,
their hysteresis, and plans that keep every cone on its side whichever way the robot goes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from planning.costmap import build_costmap
from planning.geometry import wrap_angle
from planning.maps import OccupancyGrid
from planning.passages import (CUT_REACH_M, SINGLE_MIN_GAP_M, PassageState, cut_direction, narrow_shut,
                               one_way_passages, passage_points, single_cone_passages, single_cones)
from planning.planner import plan_path
from planning.rules import Cone, make_gate

RES = 0.05


def corridor(length_m: float = 10.0, width_m: float = 2.0) -> OccupancyGrid:
    """A corridor along x (y from 0 to width_m), one-cell walls all round."""
    h, w = int(round(width_m / RES)) + 2, int(round(length_m / RES))
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = True
    occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid.from_occupied(occ, RES, (0.0, -RES))


def hall(size_m: float = 10.0) -> OccupancyGrid:
    n = int(round(size_m / RES))
    occ = np.zeros((n, n), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid.from_occupied(occ, RES, (0.0, 0.0))


def side_at_pass(path: np.ndarray, cone: Cone) -> float:
    """The cone's side (SPEC section 1: sign of direction x (cone - robot)) where the path goes
    by it, +1 left, -1 right."""
    k = int(np.argmin(np.hypot(path[:, 0] - cone.x, path[:, 1] - cone.y)))
    k = min(max(k, 1), len(path) - 2)
    d = path[k + 1] - path[k - 1]
    r = np.array([cone.x, cone.y]) - path[k]
    return float(np.sign(d[0] * r[1] - d[1] * r[0]))


def plan_with_passages(grid, cones, gates, start, goal, state=None):
    passages = one_way_passages(cones, gates, grid)
    closed = (state or PassageState(0.4)).update(passages, start)
    cm = build_costmap(grid, cones, gates)
    pts = passage_points(passages, closed, 0.25 * RES)
    if len(pts):
        cm = cm.with_obstacle_points(pts)
    return plan_path(cm, start, goal, tolerance=0.2)


def test_cut_follows_the_corridor_cross_section():
    g = corridor()
    red = Cone(5.0, 1.0, "red")
    assert cut_direction(g, red) == pytest.approx(math.pi / 2, abs=1e-9)
    north, south = single_cone_passages(red, g)
    # each half reaches its wall; red: north side westwards only, south side eastwards only
    assert north.b.y == pytest.approx(2.0, abs=0.06) and south.b.y == pytest.approx(0.0, abs=0.06)
    assert wrap_angle(north.direction - math.pi) == pytest.approx(0.0, abs=1e-9)
    assert south.direction == pytest.approx(0.0, abs=1e-9)
    # a yellow cone: the other way round
    n_y, s_y = single_cone_passages(Cone(5.0, 1.0, "yellow"), g)
    assert n_y.direction == pytest.approx(0.0, abs=1e-9)
    assert wrap_angle(s_y.direction - math.pi) == pytest.approx(0.0, abs=1e-9)
    # green has no side: no passage
    assert single_cone_passages(Cone(5.0, 1.0, "green"), g) == []


def test_cut_stops_where_nothing_can_be_a_pass():
    g = hall()
    for p in single_cone_passages(Cone(5.0, 5.0, "red"), g):
        assert p.a.distance_to(p.b) == pytest.approx(CUT_REACH_M, abs=0.03)


def test_gate_cones_are_not_single_cones():
    gate = make_gate(Cone(5.0, 1.6, "red"), Cone(5.0, 0.4, "yellow"))
    lone = Cone(8.0, 1.0, "blue")
    cones = [gate.left, gate.right, Cone(5.02, 0.41, "yellow"), lone]
    assert single_cones(cones, [gate]) == [lone]
    kinds = [p.kind for p in one_way_passages(cones, [gate], corridor())]
    assert kinds == ["gate", "single", "single"]


def test_passages_close_with_hysteresis_and_follow_a_moving_estimate():
    g = corridor()
    state = PassageState(0.4)
    north, south = single_cone_passages(Cone(5.0, 1.0, "red"), g)
    assert state.update([north, south], (3.0, 1.0)) == [True, False]   # coming from the west
    assert state.update([north, south], (5.2, 0.5)) == [True, False]   # in the gap: no change
    # the cone's estimate moves a little: same passages, same state
    north2, south2 = single_cone_passages(Cone(5.05, 1.02, "red"), g)
    assert state.update([north2, south2], (5.3, 0.5)) == [True, False]
    assert state.update([north2, south2], (5.6, 0.5)) == [False, True]  # through: closes behind
    assert state.update([north2, south2], (5.0, 1.6)) == [False, True]  # on the line: kept
    state.reset()
    assert state.update([north2, south2], None) == [False, False]


@pytest.mark.parametrize("colour,eastwards_side", [("red", 1.0), ("orange", 1.0), ("yellow", -1.0),
                                                    ("blue", -1.0)])
def test_plans_keep_a_single_cone_on_its_side_both_ways(colour, eastwards_side):
    g = corridor()
    cone = Cone(5.0, 1.0, colour)
    for start, goal, side in (((1.0, 1.3), (9.0, 1.3), eastwards_side), ((9.0, 0.7), (1.0, 0.7), eastwards_side),
                              ((1.0, 0.7), (9.0, 0.7), eastwards_side), ((9.0, 1.3), (1.0, 1.3), eastwards_side)):
        plan = plan_with_passages(g, [cone], [], start, goal)
        assert plan is not None
        assert side_at_pass(plan.points, cone) == side, (colour, start, goal)


def test_a_slalom_plans_as_a_weave():
    g = corridor(length_m=12.0)
    cones = [Cone(3.0, 1.0, "red"), Cone(5.0, 1.0, "yellow"), Cone(7.0, 1.0, "red"), Cone(9.0, 1.0, "yellow")]
    plan = plan_with_passages(g, cones, [], (1.0, 1.0), (11.0, 1.0))
    assert plan is not None
    assert [side_at_pass(plan.points, c) for c in cones] == [1.0, -1.0, 1.0, -1.0]
    ys = [plan.points[int(np.argmin(np.abs(plan.points[:, 0] - c.x))), 1] for c in cones]
    assert ys[0] < 1.0 < ys[1] and ys[2] < 1.0 < ys[3]   # south, north, south, north


def test_no_legal_side_no_plan():
    # a red cone whose south gap is too narrow for the robot: going east has no legal way
    g = corridor()
    cone = Cone(5.0, 0.35, "red")
    assert plan_with_passages(g, [cone], [], (1.0, 1.0), (9.0, 1.0)) is None
    west = plan_with_passages(g, [cone], [], (9.0, 1.0), (1.0, 1.0))   # westwards: its north
    assert west is not None and side_at_pass(west.points, cone) == 1.0


def test_gate_door_closes_only_from_its_exit_side():
    g = corridor()
    gate = make_gate(Cone(5.0, 1.7, "red"), Cone(5.0, 0.3, "yellow"))   # legal eastwards
    assert plan_with_passages(g, [], [gate], (1.0, 1.0), (9.0, 1.0)) is not None
    assert plan_with_passages(g, [], [gate], (9.0, 1.0), (1.0, 1.0)) is None


def test_passage_points_lie_on_closed_passages_only():
    north, south = single_cone_passages(Cone(5.0, 1.0, "red"), corridor())
    pts = passage_points([north, south], [True, False], 0.05)
    assert len(pts) >= 20 and np.all(pts[:, 1] >= 1.0 - 1e-9) and np.allclose(pts[:, 0], 5.0)
    assert passage_points([north], [False], 0.05).shape == (0, 2)


def test_crossing_against_a_passage_is_found_only_within_its_segment():
    from planning.passages import crosses_against, distance_to_passage, gate_passage
    gate = make_gate(Cone(5.0, 1.45, "red"), Cone(5.0, 0.55, "yellow"))  # legal +x
    door = gate_passage(gate)
    west = np.array([[7.0, 1.0], [3.0, 1.0]])
    assert crosses_against(door, west)
    assert not crosses_against(door, west[::-1]), "eastwards is its direction"
    assert not crosses_against(door, np.array([[7.0, 3.0], [3.0, 3.0]])), "beside the segment"
    assert crosses_against(door, np.array([[6.0, 3.0], [6.0, 1.0], [4.0, 1.0], [4.0, 3.0]]))
    assert not crosses_against(door, np.array([[6.0, 1.0]]))
    assert distance_to_passage(door, 5.0, 1.0) == pytest.approx(0.0)
    assert distance_to_passage(door, 5.0, 3.45) == pytest.approx(2.0)
    assert distance_to_passage(door, 8.0, 1.0) == pytest.approx(3.0)


def test_a_half_cut_too_narrow_for_the_robot_is_closed_both_ways():
    g = corridor()  # walls at y = 0 and y = 2
    red = Cone(5.0, 1.45, "red")   # 0.55 m to the north wall: too narrow; 1.45 m to the south
    north, south = single_cone_passages(red, g)
    assert north.narrow and not south.narrow
    assert north.a.distance_to(north.b) < SINGLE_MIN_GAP_M <= south.a.distance_to(south.b)
    # from the east the north half (westwards only) would be open: narrow, it is closed
    assert PassageState(0.4).update([north, south], (7.0, 1.0)) == [True, True]
    assert narrow_shut(north, (7.0, 1.0)) and narrow_shut(north, None)
    # the robot already at the gap: only the one-way rule, so it never closes on the robot
    assert not narrow_shut(north, (5.2, 1.8))
    assert PassageState(0.4).update([north, south], (5.2, 1.8)) == [False, True]
    # going west there is then no legal way past the cone (its south side is eastwards only)
    assert plan_with_passages(g, [red], [], (8.0, 1.0), (2.0, 1.0)) is None
    # a roomy north gap is driven through westwards
    roomy = Cone(5.0, 1.0, "red")
    plan = plan_with_passages(g, [roomy], [], (8.0, 1.0), (2.0, 1.0))
    assert plan is not None and side_at_pass(np.asarray(plan.points), roomy) > 0

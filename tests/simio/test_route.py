"""Gates on the route (SPEC section 1): the shortest legal route's gates, the kidnap's landing
route, skipped and missed gates, and the success rule that needs every gate on the route."""
from __future__ import annotations

import numpy as np

from mission.judge import judge_run
from mission.route import RouteGates
from mission.scenario import Kidnap, Scenario
from planning.geometry import Pose2D
from planning.rules import Cone, make_gate
from tests.sim.worlds import room

# a 10 x 6 m room split by a wall at x = 5 with two doorways: north (y 3.5-5.5) and south (0.5-2.5)
GRID = room(walls=[(4.9, 0.0, 5.1, 0.5), (4.9, 2.5, 5.1, 3.5), (4.9, 5.5, 5.1, 6.0)])
NORTH = [Cone(5.0, 5.2, "red"), Cone(5.0, 3.8, "yellow")]  # legal eastwards
SOUTH = [Cone(5.0, 2.2, "red"), Cone(5.0, 0.8, "yellow")]  # legal eastwards
SOUTH_REVERSED = [Cone(5.0, 0.8, "red"), Cone(5.0, 2.2, "yellow")]  # legal westwards


def gates(*pairs):
    return [make_gate(*pair) for pair in pairs]


def scen(cones, start=(1.0, 1.5), goal=(9.0, 1.5), kidnaps=()):
    return Scenario(start=Pose2D(*start, 0.0), goal=Pose2D(*goal, 0.0), cones=list(cones), kidnaps=list(kidnaps))


def straight(points, speed=0.25):
    pts = [np.asarray(p, float) for p in points]
    out, t = [], 0.0
    for a, b in zip(pts, pts[1:]):
        n = max(2, int(np.hypot(*(b - a)) / 0.02))
        for f in np.linspace(0.0, 1.0, n, endpoint=False):
            p = a + f * (b - a)
            out.append((t, p[0], p[1], 0.0))
            t += np.hypot(*(b - a)) / n / speed
    out.append((t, pts[-1][0], pts[-1][1], 0.0))
    return np.array(out)


def test_the_shortest_legal_route_takes_the_near_gate():
    rg = RouteGates(GRID, gates(NORTH, SOUTH))
    assert rg.on_route((1.0, 1.5), (9.0, 1.5)) == [1]
    assert rg.on_route((1.0, 4.5), (9.0, 4.5)) == [0]
    assert rg.on_route((9.0, 1.5), (1.0, 1.5)) is None, "both doors seen reversed: no legal way"


def test_a_reversed_gate_is_a_closed_door_and_the_route_detours():
    rg = RouteGates(GRID, gates(NORTH, SOUTH_REVERSED))
    assert rg.on_route((1.0, 1.5), (9.0, 1.5)) == [0]
    assert rg.on_route((9.0, 1.5), (1.0, 1.5)) == [1]


def test_judge_counts_the_gates_on_the_route_and_misses_the_one_not_passed():
    sc = scen(NORTH + SOUTH)
    through = judge_run(straight([(1.0, 1.5), (9.0, 1.5)]), sc, GRID)
    assert (through.gates_total, through.gates_passed, through.gates_missed) == (1, 1, [])
    assert through.all_gates_passed
    detour = judge_run(straight([(1.0, 1.5), (1.0, 4.5), (9.0, 4.5), (9.0, 1.5)]), sc, GRID)
    assert detour.gates_total == 1 and detour.gates_passed == 1, "passed the north gate instead"
    (missed,) = detour.gates_missed
    assert detour.gates[missed].midpoint.y == 1.5 and not detour.all_gates_passed, "the south gate"


def test_distinct_gates_not_crossings():
    sc = scen(SOUTH)
    back_and_forth = straight([(1.0, 1.5), (6.0, 1.5), (4.0, 1.5), (9.0, 1.5)])
    v = judge_run(back_and_forth, sc, GRID)
    assert v.gates_passed == 1 and v.gates_reversed == 1


def test_a_kidnap_past_a_gate_skips_it_and_the_landing_route_counts():
    kid = Kidnap(at=10.0, to=Pose2D(8.0, 1.5, 0.0), sensed=True)
    sc = scen(SOUTH, kidnaps=[kid])
    traj = np.vstack([straight([(1.0, 1.5), (3.5, 1.5)]), straight([(8.0, 1.5), (9.0, 1.5)]) + [20.0, 0, 0, 0]])
    v = judge_run(traj, sc, GRID)
    assert (v.gates_total, v.gates_skipped_by_kidnap, v.gates_missed) == (1, 1, [])
    kid_back = Kidnap(at=10.0, to=Pose2D(2.0, 4.5, 0.0), sensed=True)
    v = judge_run(straight([(1.0, 1.5), (9.0, 1.5)]), scen(NORTH + SOUTH, kidnaps=[kid_back]), GRID)
    (missed,) = v.gates_missed
    assert v.gates[missed].midpoint.y == 4.5, "after the kidnap the north gate is on the route"

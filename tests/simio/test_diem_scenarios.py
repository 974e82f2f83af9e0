"""The DIEM scenario templates (tests/simio/data, map in ../shared): gates across the
corridors of the seed's mission, legal along the way; the reversed gate leaves a detour."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from planning.freespace import FreeSpace, make_route
from mission.bench.legality import crosses
from mission.judge import judge_run, pair_gates
from mission.scenario import load_scenario
from tests.simio.helpers import as_trajectory, gate_sections as sections, legal_route

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def diem():
    from tests.conftest import SHARED
    path = SHARED / "maps" / "diem_map.yaml"
    if not path.is_file():
        pytest.skip(f"shared data not found at {SHARED} (only present beside the project's CI checkout)")
    from planning.maps import load_map
    grid = load_map(path)
    return grid, FreeSpace(grid)


def test_diem_gates_scenario(diem):
    grid, fs = diem
    s = load_scenario(DATA / "diem_gates.yaml")
    assert (s.start.x, s.start.y, s.start.yaw) == (-19.5, 0.0, 0.0)
    assert (s.goal.x, s.goal.y) == (11.8, -9.81)
    secs = sections(fs, s)
    assert len(secs) == 3 and any(o.moving for o in s.obstacles)
    for left, right, _, _, _, dl, dr in secs:
        assert 0.6 <= float(np.hypot(*(left - right))) <= 2.5
        assert dl <= 0.8 and dr <= 0.8  # the gate spans its corridor: walls close on both sides
    singles = [c for c in s.cones if not any(np.allclose([c.x, c.y], sec[0]) or np.allclose([c.x, c.y], sec[1])
                                             for sec in secs)]
    assert len(singles) == 1
    gates_only = dataclasses.replace(s, cones=[c for c in s.cones if c not in singles])
    route = legal_route(fs, gates_only, secs)
    v = judge_run(as_trajectory(route), gates_only, grid, np.zeros((0, 5)))
    assert v.gates_passed == 3 and v.gates_reversed == 0 and v.collisions == 0 and v.cone_violations == 0
    # the single (yellow: keep right) cone sits on its corridor's centre line with room to its north
    c = np.array([singles[0].x, singles[0].y])
    up, down = fs.cross_section(c[None], np.array([[0.0, 1.0]]))
    assert abs(up[0] - down[0]) < 0.15 and up[0] - 0.075 >= 0.8
    k = int(np.argmin(np.hypot(*(route.p - c).T)))
    assert route.t[k][0] > 0.9  # the way goes east there, so the cone's right side is its north
    # the moving obstacle crosses the legal route
    mover = next(o for o in s.obstacles if o.moving)
    assert crosses(route.p, np.array(mover.circle[:2]), np.array(mover.path[0]))


def test_diem_reversed_gate_leaves_a_detour(diem):
    grid, fs = diem
    s = load_scenario(DATA / "diem_reversed_gate.yaml")
    secs = sections(fs, s)
    d, prev = fs.dijkstra(fs.to_coarse(s.start.x, s.start.y))
    gx, gy = fs.to_coarse(s.goal.x, s.goal.y)
    shortest = make_route(fs, fs.path_to(prev, (gx, gy)))
    v = judge_run(as_trajectory(shortest), s, None, np.zeros((0, 5)))
    assert v.gates_reversed == 1  # the shortest way runs against the one-way door
    reversed_idx = [i for i, sec in enumerate(secs) if crosses(shortest.p, sec[0], sec[1])]
    assert len(reversed_idx) == 1
    ordered = [secs[i] for i in reversed_idx] + [sec for i, sec in enumerate(secs) if i not in reversed_idx]
    detour = legal_route(fs, s, ordered, n_reversed=1)
    v = judge_run(as_trajectory(detour), s, grid, np.zeros((0, 5)))
    assert v.gates_reversed == 0 and v.gates_passed == 1 and v.collisions == 0
    assert detour.length > shortest.length + 3.0

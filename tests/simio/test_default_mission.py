"""The bundled default mission on the bundled map: gates across corridors, legal along the
way to the goal, obstacles that leave the way open, a sensed kidnap to a free pose."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planning.freespace import FreeSpace, block_box
from mission.bench.legality import crosses
from mission.judge import judge_run
from mission.scenario import default_scenario
from planning.maps import default_map_path, load_map
from tests.simio.helpers import as_trajectory, gate_sections, legal_route


@pytest.fixture(scope="module")
def world():
    grid = load_map(default_map_path())
    return grid, FreeSpace(grid), default_scenario()


def test_contents(world):
    _, _, s = world
    assert s.map_path is None  # the bundled map
    assert sum(o.moving for o in s.obstacles) == 1 and sum(not o.moving for o in s.obstacles) == 1
    assert len(s.kidnaps) == 1 and s.kidnaps[0].sensed


def test_gates_span_corridors_and_are_legal_along_the_way(world):
    grid, fs, s = world
    secs = gate_sections(fs, s)
    assert len(secs) == 3
    for left, right, _, _, _, dl, dr in secs:
        assert 0.6 <= float(np.hypot(*(left - right))) <= 2.5
        assert dl <= 0.8 and dr <= 0.8
    singles = [c for c in s.cones if not any(np.allclose([c.x, c.y], sec[0]) or np.allclose([c.x, c.y], sec[1])
                                             for sec in secs)]
    assert len(singles) == 1
    gates_only = dataclasses.replace(s, cones=[c for c in s.cones if c not in singles], obstacles=[])
    route = legal_route(fs, gates_only, secs)
    v = judge_run(as_trajectory(route), gates_only, grid, np.zeros((0, 5)))
    assert (v.gates_passed, v.gates_reversed, v.cone_violations, v.collisions) == (3, 0, 0, 0)
    # without the gates the shortest way is the same corridor sequence: the gates are on the way
    d, prev = fs.dijkstra(fs.to_coarse(s.start.x, s.start.y))
    gx, gy = fs.to_coarse(s.goal.x, s.goal.y)
    free_route = fs.path_to(prev, (gx, gy))
    assert all(crosses(free_route, np.array(sec[2]), np.array(sec[3])) for sec in secs)
    # the single cone is on the way and leaves room on its side
    c = singles[0]
    assert min(np.hypot(*(route.p - [c.x, c.y]).T)) < 1.0
    # the moving obstacle sweeps into the way; the box stands on the shortest way, leaving it open
    mover = next(o for o in s.obstacles if o.moving)
    a, b = np.array(mover.circle[:2]), np.array(mover.path[0])
    f = np.clip((route.p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    gap = np.hypot(*(route.p - (a + f[:, None] * (b - a))).T).min() - mover.circle[2]
    assert gap < 0.5
    box = next(o for o in s.obstacles if o.box is not None)
    x0, y0, x1, y1 = box.box
    inside = ((free_route[:, 0] > x0 - 0.17) & (free_route[:, 0] < x1 + 0.17)
              & (free_route[:, 1] > y0 - 0.17) & (free_route[:, 1] < y1 + 0.17))
    assert inside.any()
    mask = fs.passable.copy()
    block_box(fs, mask, box.box, 0.22)
    d2, _ = fs.dijkstra(fs.to_coarse(s.start.x, s.start.y), mask)
    assert np.isfinite(d2[gy, gx])


def test_kidnap_lands_free_with_a_legal_way_on(world):
    _, fs, s = world
    k = s.kidnaps[0]
    assert fs.clearance_at(np.array([k.to.x, k.to.y]))[0] >= 0.5
    secs = gate_sections(fs, s)
    legal_route(fs, dataclasses.replace(s, obstacles=[]), secs, start=(k.to.x, k.to.y))

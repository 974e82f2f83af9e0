"""The compiled string pulling (planning/_prune.c) keeps exactly the points of prune_path's numpy
version: on planned routes of the bundled map, on random polylines that leave the grid, with the
default and explicit cost limits; it refuses bad buffers with an error; points that cannot be
cells are a ValueError in either version, and prune_path runs the numpy one where the module is
missing.

The module is found where the install put it (tests/compiled.py); under CI it must be there."""
from __future__ import annotations

import numpy as np
import pytest

from planning import string_pull
from planning.costmap import build_costmap
from planning.maps import default_map_path, load_map
from planning.planner import plan_path, prune_path
from tests.compiled import compiled_fixture, installed_extension, needs

COMPILED = installed_extension("planning", "_prune", string_pull._prune_c)
needs_compiled = needs(COMPILED, "planning._prune")


compiled = compiled_fixture(string_pull, "_prune_c", COMPILED)


@pytest.fixture(scope="module")
def costmap():
    return build_costmap(load_map(default_map_path()))


LIMITS = (None, -5, 0, 60, 128, 252, 253, 254, 255, 400)


@needs_compiled
def test_planned_routes_keep_the_same_points(costmap, compiled):
    rng = np.random.default_rng(3)
    free = np.argwhere(costmap.cost < 200)
    routes = 0
    for _ in range(25):
        (sy, sx), (gy, gx) = free[rng.integers(len(free), size=2)]
        start = costmap.grid.cell_to_world(sx, sy)
        goal = costmap.grid.cell_to_world(gx, gy)
        plan = plan_path(costmap, tuple(map(float, start)), tuple(map(float, goal)), smooth=False)
        if plan is None or len(plan.points) < 4:
            continue
        routes += 1
        for limit in LIMITS:
            a = prune_path(costmap, plan.points, limit, compiled=False)
            b = prune_path(costmap, plan.points, limit, compiled=True)
            assert np.array_equal(a, b), (start, goal, limit)
    assert routes >= 10
    # and the default: smoothing a plan gives the same plan with either
    plan = plan_path(costmap, (2.0, 7.0), (28.0, 13.0))
    with_c = plan.points
    string_pull._prune_c = None
    assert np.array_equal(plan_path(costmap, (2.0, 7.0), (28.0, 13.0)).points, with_c)


@needs_compiled
def test_random_polylines_on_and_off_the_grid_keep_the_same_points(costmap, compiled):
    rng = np.random.default_rng(4)
    ox, oy = costmap.origin
    h, w = costmap.cost.shape
    width, height = w * costmap.resolution, h * costmap.resolution
    for _ in range(150):
        k = int(rng.integers(3, 30))
        pts = np.stack([rng.uniform(ox - 2, ox + width + 2, k), rng.uniform(oy - 2, oy + height + 2, k)], axis=1)
        for limit in (None, 100, 254, 255):
            a = prune_path(costmap, pts, limit, compiled=False)
            b = prune_path(costmap, pts, limit, compiled=True)
            assert np.array_equal(a, b), (pts.tolist(), limit)


@pytest.mark.parametrize("use_compiled", [False, pytest.param(True, marks=needs_compiled)])
@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e14])
def test_points_that_cannot_be_cells_are_a_value_error_in_either_version(costmap, monkeypatch, use_compiled, bad):
    monkeypatch.setattr(string_pull, "_prune_c", COMPILED)
    pts = np.array([[2.0, 7.0], [bad, 7.5], [5.0, 7.0]])
    with pytest.raises(ValueError, match="finite"):
        prune_path(costmap, pts, compiled=use_compiled)


@needs_compiled
def test_mismatched_buffers_are_a_value_error(compiled):
    cost = np.zeros((4, 5), np.uint8)
    pts = np.zeros((3, 2))
    own = np.zeros(3, np.int64)
    with pytest.raises(ValueError, match="buffer sizes"):
        compiled.prune_indices(cost, 4, 6, pts, own, 3, 0, False)
    with pytest.raises(ValueError, match="buffer sizes"):
        compiled.prune_indices(cost, 4, 5, pts, own, 4, 0, False)
    assert compiled.prune_indices(cost, 4, 5, np.zeros((0, 2)), np.zeros(0, np.int64), 0, 0, False) == []


def test_requiring_the_compiled_version_without_it_is_a_clear_error(costmap, monkeypatch):
    monkeypatch.setattr(string_pull, "_prune_c", None)
    pts = np.array([[2.0, 7.0], [3.0, 7.0], [4.0, 7.0]])
    with pytest.raises(RuntimeError, match="planning._prune was not built"):
        prune_path(costmap, pts, compiled=True)
    assert np.array_equal(prune_path(costmap, pts), prune_path(costmap, pts, compiled=False))

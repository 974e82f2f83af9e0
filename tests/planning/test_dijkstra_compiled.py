"""The compiled Dijkstra search (planning/_dijkstra.c) gives exactly the distances and
predecessors of FreeSpace.dijkstra's Python version: on the bundled map, with the judge's kind of
mask (closed lines and discs), on a map with thin and diagonal walls, and on random grids full of
equal-length ties; an impassable or off-grid source is an error either way; it refuses bad
buffers; dijkstra runs the Python version where the module is missing. The module is found where
the install put it (tests/compiled.py); under CI it must be there."""
from __future__ import annotations

import numpy as np
import pytest

from planning import freespace
from planning.freespace import FreeSpace, block_disc, block_line
from planning.maps import OccupancyGrid, default_map_path, load_map
from tests.compiled import compiled_fixture, installed_extension, needs, thin_walls_grid

COMPILED = installed_extension("planning", "_dijkstra", freespace._dijkstra_c)
needs_compiled = needs(COMPILED, "planning._dijkstra")

compiled = compiled_fixture(freespace, "_dijkstra_c", COMPILED)


def same(fs: FreeSpace, src, mask=None) -> int:
    """Both versions from ``src``; asserts bit-equal distances and equal predecessors, returns
    the reachable cells."""
    a_dist, a_prev = fs.dijkstra(src, mask, compiled=False)
    b_dist, b_prev = fs.dijkstra(src, mask, compiled=True)
    assert a_dist.shape == b_dist.shape and a_prev.shape == b_prev.shape
    assert a_dist.tobytes() == b_dist.tobytes(), src
    assert np.array_equal(a_prev, b_prev), src
    return int(np.isfinite(a_dist).sum())


def sources(fs: FreeSpace, mask, n: int, seed: int):
    ys, xs = np.nonzero(fs.passable if mask is None else mask)
    rng = np.random.default_rng(seed)
    return [(int(xs[k]), int(ys[k])) for k in rng.choice(xs.size, n, replace=False)]


@needs_compiled
def test_the_same_search_on_the_bundled_map(compiled):
    fs = FreeSpace(load_map(default_map_path()))
    reached = [same(fs, src) for src in sources(fs, None, 6, 1)]
    assert max(reached) > 1000


@needs_compiled
def test_the_same_search_with_closed_lines_and_discs(compiled):
    """The judge's legal-route mask: gate cross-sections and obstacles closed."""
    fs = FreeSpace(load_map(default_map_path()))
    mask = fs.passable.copy()
    block_line(fs, mask, np.array([8.0, 4.0]), np.array([8.0, 10.0]))
    block_disc(fs, mask, 14.0, 7.0, 0.8)
    for src in sources(fs, mask, 4, 2):
        same(fs, src, mask)


@needs_compiled
def test_the_same_search_through_thin_and_diagonal_walls(compiled):
    fs = FreeSpace(thin_walls_grid(), clearance=0.01)
    for src in sources(fs, None, 5, 3):
        same(fs, src)


@needs_compiled
@pytest.mark.parametrize("seed", [4, 5, 6])
def test_the_same_predecessors_among_equal_length_paths(compiled, seed):
    """Open random grids: many cells are reached by several paths of the same length, where
    only the same pop order gives the same predecessor."""
    rng = np.random.default_rng(seed)
    occ = rng.random((60, 90)) < 0.15
    fs = FreeSpace(OccupancyGrid.from_occupied(occ, 0.1, (0.0, 0.0)), clearance=0.01)
    for src in sources(fs, None, 4, seed):
        same(fs, src)


@needs_compiled
def test_an_impassable_source_is_an_error_in_both(compiled):
    fs = FreeSpace(thin_walls_grid(), clearance=0.01)
    iy, ix = np.argwhere(~fs.passable)[0]
    for flag in (False, True):
        with pytest.raises(ValueError, match="not passable"):
            fs.dijkstra((int(ix), int(iy)), compiled=flag)
        with pytest.raises(ValueError, match="not passable"):
            fs.dijkstra((fs.cw + 3, 0), compiled=flag)


@needs_compiled
def test_bad_buffers_are_refused(compiled):
    ok = np.zeros(30, np.uint8)
    ok[12] = 1
    dist, prev = np.empty(30), np.empty(30, np.int64)
    with pytest.raises(ValueError):
        COMPILED.search(ok, 31, 6, 12, 1.0, 1.4, dist, prev)          # n larger than the grid
    with pytest.raises(ValueError):
        COMPILED.search(ok, 30, 6, 12, 1.0, 1.4, dist[:29], prev)     # too small an output
    with pytest.raises(ValueError):
        COMPILED.search(ok, 30, 6, 30, 1.0, 1.4, dist, prev)          # source off the grid
    COMPILED.search(ok, 30, 6, 12, 1.0, 1.4, dist, prev)
    assert dist[12] == 0.0 and np.isinf(np.delete(dist, 12)).all() and (prev == -1).all()


def test_without_the_module_the_python_version_runs(monkeypatch):
    monkeypatch.setattr(freespace, "_dijkstra_c", None)
    fs = FreeSpace(thin_walls_grid(), clearance=0.01)
    src = sources(fs, None, 1, 7)[0]
    dist, _ = fs.dijkstra(src)
    assert dist[src[1], src[0]] == 0.0 and np.isfinite(dist).sum() > 100
    with pytest.raises(RuntimeError, match="planning._dijkstra"):
        fs.dijkstra(src, compiled=True)

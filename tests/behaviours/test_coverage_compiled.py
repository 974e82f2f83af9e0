"""The compiled cells in view (behaviours/_coverage.c) are exactly those of CameraCoverage's numpy
version: on the bundled map and a small one, from poses all over them and off them, headings all
round and past +-pi, for narrow, wide and all-round cameras; the counts of a drive are the same; it
refuses bad buffers with an error, and in_view runs the numpy version where the module is missing.

Exactly the same where numpy's arctan2 is the C library's (x86-64 without AVX-512: the CI
machines). Where numpy has vector code of its own the two may differ by an ulp, so a cell on a
boundary may differ: there the test allows one cell in a thousand. The module is found where the
install put it (tests/compiled.py); under CI it must be there."""
from __future__ import annotations

import math

import numpy as np
import pytest

from behaviours import coverage
from behaviours.coverage import Camera, CameraCoverage
from planning.geometry import Pose2D
from planning.maps import OccupancyGrid, default_map_path, load_map
from tests.compiled import compiled_fixture, installed_extension, needs

COMPILED = installed_extension("behaviours", "_coverage", coverage._coverage_c)
needs_compiled = needs(COMPILED, "behaviours._coverage")

CAMERAS = (Camera(math.radians(31.8), 5.0, 33), Camera(math.radians(60.0), 3.0, 9),
           Camera(math.radians(175.0), 2.0, 9), Camera(0.3, 8.0, 2))


def _numpy_is_libm() -> bool:
    """Whether numpy's arctan2 gives the C library's values here (math.atan2 is the C library's)."""
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-10.0, 10.0, (2, 20000))
    return all(float(v) == math.atan2(x, y) for v, x, y in zip(np.arctan2(a, b), a, b))


EXACT = _numpy_is_libm()


compiled = compiled_fixture(coverage, "_coverage_c", COMPILED)


def small_grid() -> OccupancyGrid:
    """10 x 6 m at 0.05 m (origin (-1, -2)): walls round the edge, a pillar and a thin diagonal wall."""
    occ = np.zeros((120, 200), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[50:60, 80:90] = True
    for k in range(40):
        occ[20 + k, 140 + k] = True
    return OccupancyGrid.from_occupied(occ, 0.05, (-1.0, -2.0))


def poses(grid, n: int, seed: int):
    """Poses over the grid and a little beyond it, headings in [-7, 7] rad."""
    rng = np.random.default_rng(seed)
    x0, y0 = float(grid.origin[0]), float(grid.origin[1])
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    for _ in range(n):
        yield Pose2D(float(rng.uniform(x0 - 1.0, x0 + w + 1.0)), float(rng.uniform(y0 - 1.0, y0 + h + 1.0)),
                     float(rng.uniform(-7.0, 7.0)))


def assert_same_cells(cov: CameraCoverage, camera: Camera, pose: Pose2D, totals: list) -> None:
    a = cov.in_view(pose, camera, compiled=False)
    b = cov.in_view(pose, camera, compiled=True)
    if EXACT:
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), (pose, camera)
    else:
        shape = cov.shape
        sa, sb = set(np.ravel_multi_index(a, shape).tolist()), set(np.ravel_multi_index(b, shape).tolist())
        totals[0] += len(sa ^ sb)
        totals[1] += len(sa | sb)


@needs_compiled
@pytest.mark.parametrize("camera", CAMERAS)
def test_cells_in_view_equal_the_numpy_version_on_the_bundled_map(compiled, camera):
    grid = load_map(default_map_path())
    cov = CameraCoverage(grid, 0.1, 3)
    totals = [0, 0]
    for pose in poses(grid, 250, 1):
        assert_same_cells(cov, camera, pose, totals)
    assert totals[0] <= totals[1] // 1000


@needs_compiled
@pytest.mark.parametrize("resolution", [0.05, 0.1, 0.25])
def test_cells_in_view_equal_the_numpy_version_on_a_small_map(compiled, resolution):
    grid = small_grid()
    cov = CameraCoverage(grid, resolution, 3)
    totals = [0, 0]
    for camera in CAMERAS:
        for pose in poses(grid, 150, 2):
            assert_same_cells(cov, camera, pose, totals)
        # on the cell grid's lines and at its centres (distances and bearings on the boundaries)
        for pose in (Pose2D(0.0, 0.0, 0.0), Pose2D(0.05, 0.05, math.pi / 2), Pose2D(2.5, 1.0, -math.pi),
                     Pose2D(2.5, 1.0, math.pi), Pose2D(-0.975, -1.975, math.pi / 4)):
            assert_same_cells(cov, camera, pose, totals)
    assert totals[0] <= totals[1] // 1000


@needs_compiled
def test_a_drive_counts_the_same_cells_with_either_version(compiled, monkeypatch):
    grid = small_grid()
    camera = CAMERAS[0]
    counts = []
    for module in (None, COMPILED):
        monkeypatch.setattr(coverage, "_coverage_c", module)
        cov = CameraCoverage(grid, 0.1, 3)
        for k in range(120):   # a loop round the pillar, stopping now and then (the same pose again)
            a = 2.0 * math.pi * (k // 2) / 60.0
            cov.mark(Pose2D(2.6 + 1.8 * math.cos(a), 0.75 + 1.8 * math.sin(a), a + math.pi / 2), camera)
        counts.append(cov._counts.copy())
    assert counts[0].max() >= 3
    differ = int(np.count_nonzero(counts[0] != counts[1]))
    assert differ == 0 if EXACT else differ <= np.count_nonzero(counts[0]) // 1000


@needs_compiled
def test_mismatched_buffers_are_a_value_error(compiled):
    grid = small_grid()
    cov = CameraCoverage(grid, 0.1, 3)
    camera = CAMERAS[0]
    (dy, dx, bearing, d, slack), (near, order, sorted_bearing, start, ring_slack), (table, mh, mw), t = \
        cov._compiled_inputs(camera)
    out = np.empty(dy.size, np.int64)

    def call(n_disk=dy.size, out=out, rays=camera.rays, mh=mh):
        return compiled.in_view(1.0, 1.0, 0.0, 20, 20, cov.shape[0], cov.shape[1], cov.origin[0], cov.origin[1],
                                cov.resolution, camera.half_fov, camera.range_m, camera.cone_radius,
                                camera.min_range_m, dy, dx, bearing, d, slack, n_disk, near, near.size, order,
                                sorted_bearing, start, ring_slack, ring_slack.size, camera.ray_offsets, rays, t,
                                t.size, 0.025, table, mh, mw, float(grid.origin[0]), float(grid.origin[1]),
                                float(grid.resolution), out)

    assert call() > 0
    with pytest.raises(ValueError, match="dy"):
        call(n_disk=dy.size - 1)
    with pytest.raises(ValueError, match="out"):
        call(out=np.empty(dy.size - 1, np.int64))
    with pytest.raises(ValueError, match="ray_offsets"):
        call(rays=camera.rays + 1)
    with pytest.raises(ValueError, match="occupancy table"):
        call(mh=mh + 1)


def test_requiring_the_compiled_version_without_it_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(coverage, "_coverage_c", None)
    cov = CameraCoverage(small_grid(), 0.1, 3)
    pose = Pose2D(1.0, 1.0, 0.3)
    with pytest.raises(RuntimeError, match="behaviours._coverage was not built"):
        cov.in_view(pose, CAMERAS[0], compiled=True)
    got, want = cov.in_view(pose, CAMERAS[0]), cov.in_view(pose, CAMERAS[0], compiled=False)
    assert got[0].size > 100 and np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])

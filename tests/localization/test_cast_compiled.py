"""The compiled ray march (localization/_cast.c) gives exactly the ranges of cast_rays' numpy
version: on the bundled map and on a map with thin and diagonal walls, from origins all over it
and just off it, with one reach for all rays and one per ray; a ray from inside a wall reads 0 in
either; it refuses bad buffers with an error, and cast_rays runs the numpy version where the
module is missing. The module is found where the install put it (tests/compiled.py); under CI it
must be there."""
from __future__ import annotations

import math

import numpy as np
import pytest

from localization import raycast
from localization.field import DistanceField
from localization.raycast import cast_rays
from planning.geometry import Pose2D
from planning.maps import default_map_path, load_map
from tests.compiled import compiled_fixture, installed_extension, needs, thin_walls_grid

COMPILED = installed_extension("localization", "_cast", raycast._cast_c)
needs_compiled = needs(COMPILED, "localization._cast")


compiled = compiled_fixture(raycast, "_cast_c", COMPILED)


def thin_walls() -> DistanceField:
    return DistanceField(thin_walls_grid())


def compare(field: DistanceField, seed: int, casts: int) -> int:
    """Casts from random origins with both versions; asserts equal ranges, returns the hits."""
    rng = np.random.default_rng(seed)
    w, h = field.width * field.resolution, field.height * field.resolution
    angles = np.linspace(-math.pi, math.pi, 90, endpoint=False)
    hits = 0
    for i in range(casts):
        origin = Pose2D(field.origin[0] + float(rng.uniform(-0.3, w + 0.3)),
                        field.origin[1] + float(rng.uniform(-0.3, h + 0.3)), float(rng.uniform(-4.0, 4.0)))
        reach = (12.0, 3.0, 0.2, rng.uniform(0.05, 8.0, angles.size))[i % 4]
        a = cast_rays(field, origin, angles, reach, compiled=False)
        b = cast_rays(field, origin, angles, reach, compiled=True)
        assert np.array_equal(a, b), (origin, i % 4, np.flatnonzero(a != b)[:5])
        hits += int(np.isfinite(a).sum())
    return hits


@needs_compiled
def test_ranges_equal_the_numpy_version_on_the_bundled_map(compiled):
    assert compare(DistanceField(load_map(default_map_path())), 1, 200) > 5000


@needs_compiled
def test_ranges_equal_the_numpy_version_through_thin_and_diagonal_walls(compiled):
    assert compare(thin_walls(), 2, 300) > 5000


@needs_compiled
def test_a_ray_from_inside_a_wall_reads_zero_in_either_version(compiled):
    field = thin_walls()
    wall = Pose2D(-2.0 + 80.5 * 0.05, -1.0 + 50.5 * 0.05, 0.0)
    for use in (False, True):
        assert np.array_equal(cast_rays(field, wall, np.arange(4.0), 5.0, compiled=use), np.zeros(4))
        assert cast_rays(field, wall, np.zeros(0), 5.0, compiled=use).size == 0


@needs_compiled
def test_mismatched_buffers_are_a_value_error(compiled):
    field = thin_walls()
    d, occ, ins = field._dist_p, field._occ_p.view(np.uint8), field._inside_p.view(np.uint8)
    ones, zeros, out = np.ones(3), np.zeros(3), np.empty(3)

    def call(n_table=d.size, wp=field._wp, n=3, out=out):
        return compiled.cast(d, occ, ins, n_table, wp, field.width, field.height, field.origin[0], field.origin[1],
                             field.resolution, 1.0, 1.0, ones, zeros, ones * 5.0, n, 100, 0.0125, 0.075, out)

    assert call() is None and np.isfinite(out).all()
    for bad in (dict(n_table=d.size - 1), dict(wp=field._wp + 1), dict(n=2), dict(out=np.empty(4))):
        with pytest.raises(ValueError, match="buffer sizes"):
            call(**bad)


def test_requiring_the_compiled_version_without_it_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(raycast, "_cast_c", None)
    field = thin_walls()
    origin = Pose2D(1.0, 1.0, 0.2)
    with pytest.raises(RuntimeError, match="localization._cast was not built"):
        cast_rays(field, origin, np.arange(8.0), 6.0, compiled=True)
    got = cast_rays(field, origin, np.arange(8.0), 6.0)
    assert np.isfinite(got).sum() >= 4 and np.array_equal(got, cast_rays(field, origin, np.arange(8.0), 6.0,
                                                                          compiled=False))

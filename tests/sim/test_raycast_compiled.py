"""The compiled lidar cast (mission/sim/_raycast.c) gives exactly the ranges of StaticMap.cast's
numpy version: on the bundled map and on a map with thin and diagonal walls, from origins all over
it (and just off it), for long and short reaches and for every mix of sphere tracing and dense
blocks; the whole default mission drives the same; it refuses bad buffers with an error, and cast
runs the numpy version where the module is missing. The module is found where the install put it
(tests/compiled.py); under CI it must be there."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mission.sim import world
from mission.sim.world import StaticMap
from planning.maps import default_map_path, load_map
from tests.compiled import compiled_fixture, installed_extension, needs, thin_walls_grid

COMPILED = installed_extension("mission.sim", "_raycast", world._raycast_c)
needs_compiled = needs(COMPILED, "mission.sim._raycast")


compiled = compiled_fixture(world, "_raycast_c", COMPILED)


def thin_walls() -> StaticMap:
    return StaticMap(thin_walls_grid())


def compare(static: StaticMap, seed: int, casts: int, **kw) -> int:
    """Casts from random origins with both versions; asserts equal ranges, returns the hits."""
    rng = np.random.default_rng(seed)
    w, h = static.width * static.res, static.height * static.res
    hits = 0
    for i in range(casts):
        ox = static.x0 + float(rng.uniform(-0.3, w + 0.3))
        oy = static.y0 + float(rng.uniform(-0.3, h + 0.3))
        angles = float(rng.uniform(-4.0, 4.0)) + np.linspace(-math.pi, math.pi, 181, endpoint=False)
        c, s = np.cos(angles), np.sin(angles)
        rmax = (12.0, 3.0, 0.2, 40.0)[i % 4]
        a = static.cast(ox, oy, c, s, rmax, compiled=False, **kw)
        b = static.cast(ox, oy, c, s, rmax, compiled=True, **kw)
        assert np.array_equal(a, b), (ox, oy, rmax, kw, np.flatnonzero(a != b)[:5])
        hits += int(np.isfinite(a).sum())
    return hits


@needs_compiled
def test_ranges_equal_the_numpy_version_on_the_bundled_map(compiled):
    static = StaticMap(load_map(default_map_path()))
    assert compare(static, 1, 300) > 10000


@needs_compiled
@pytest.mark.parametrize("trace_iter, chunk", [(20, 96), (0, 1), (2, 5), (6, 96)])
def test_ranges_equal_the_numpy_version_through_thin_and_diagonal_walls(compiled, trace_iter, chunk):
    assert compare(thin_walls(), 2, 120, trace_iter=trace_iter, chunk=chunk) > 1000


@needs_compiled
def test_the_default_mission_drives_the_same_with_either_version(compiled, monkeypatch, tmp_path):
    import dataclasses

    from mission.scenario import default_scenario
    from mission.sim.run import RunOptions, run_scenario
    scenario = dataclasses.replace(default_scenario(), time_limit=60.0)   # past the first gates
    trajectories = []
    for name, module in (("numpy", None), ("compiled", COMPILED)):
        monkeypatch.setattr(world, "_raycast_c", module)
        summary = run_scenario(scenario, RunOptions(out_dir=tmp_path / name, mcap=False))
        assert summary["sim_time_s"] >= 59.0
        trajectories.append((tmp_path / name / "trajectory.csv").read_bytes())
    assert trajectories[0] == trajectories[1]


@needs_compiled
def test_mismatched_buffers_are_a_value_error(compiled):
    static = thin_walls()
    edt = static._edt_flat
    c, s, out = np.ones(4), np.zeros(4), np.empty(4)
    wp = static.width + 2 * static._pad

    def call(n_edt=edt.size, n=4, out=out):
        return compiled.cast(edt, n_edt, wp, 100.0, 100.0, c, s, n, 0.05, 5.0, 0.07, 0.025, 20, 96, out)

    assert call() is None and np.all(out > 0)
    with pytest.raises(ValueError, match="buffer sizes"):
        call(n_edt=edt.size + 1)
    with pytest.raises(ValueError, match="buffer sizes"):
        call(out=np.empty(3))
    with pytest.raises(ValueError, match="buffer sizes"):
        call(n=3)


def test_requiring_the_compiled_version_without_it_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(world, "_raycast_c", None)
    static = thin_walls()
    c, s = np.cos(np.arange(8.0)), np.sin(np.arange(8.0))
    with pytest.raises(RuntimeError, match="mission.sim._raycast was not built"):
        static.cast(1.0, 1.0, c, s, 8.0, compiled=True)
    assert np.array_equal(static.cast(1.0, 1.0, c, s, 8.0), static.cast(1.0, 1.0, c, s, 8.0, compiled=False))

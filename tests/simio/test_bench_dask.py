"""`bench --scheduler`: the batch on a Dask LocalCluster on loopback gives the local run's rows."""
from __future__ import annotations

import sys

import pytest

distributed = pytest.importorskip("distributed")
cloudpickle = pytest.importorskip("cloudpickle")

from mission.bench import run_bench  # noqa: E402
from mission.bench.dask_executor import _local_map, map_bundle  # noqa: E402

# this module's runners travel to the workers by value (the workers need not import tests/)
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def seeded_runner(scenario, seed, out_dir, quiet=True):
    """An outcome that depends on the generated scenario and the seed only."""
    ok = (seed + len(scenario.cones)) % 3 != 0
    return {"success": ok, "reason": "goal_reached" if ok else "time_limit",
            "sim_time_s": round(100.0 + len(scenario.cones) * 1.5 + len(scenario.obstacles), 3),
            "cone_violations": 0, "collisions": int(seed % 4 == 0), "kidnaps": len(scenario.kidnaps)}


def dying_runner(scenario, seed, out_dir, quiet=True):
    """Scenario 1 escapes the job's error handling (a BaseException): the task fails on the cluster."""
    if seed % 1000 == 1:
        raise SystemExit("worker-side failure")
    return seeded_runner(scenario, seed, out_dir, quiet)


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, worker_dashboard_address=None, silence_logs=40) as c:
        yield c


def test_dask_rows_equal_the_local_run_and_a_failed_task_is_a_row(cluster):
    local = run_bench(None, scenarios=3, seed=3, jobs=1, runner=seeded_runner, progress=False)
    on_dask = run_bench(None, scenarios=3, seed=3, runner=seeded_runner, progress=False,
                        scheduler=cluster.scheduler_address)
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    assert _strip(on_dask.rows) == _strip(local.rows)
    assert on_dask.aggregate()["successes"] == local.aggregate()["successes"]

    broken = run_bench(None, scenarios=3, seed=3, runner=dying_runner, progress=False,
                       scheduler=cluster.scheduler_address)
    assert [r["index"] for r in broken.rows] == [0, 1, 2]
    assert broken.rows[1]["reason"] == "error" and broken.rows[1]["error"].startswith("dask task failed")
    assert _strip([broken.rows[0], broken.rows[2]]) == _strip([local.rows[0], local.rows[2]])


def test_the_map_travels_with_the_task(tmp_path):
    from planning.maps import default_map_path, load_map
    bundle = map_bundle(str(default_map_path()))
    assert len(bundle) == 2  # the YAML and its image
    gone = tmp_path / "elsewhere" / default_map_path().name  # a path the worker does not have
    local = _local_map(str(gone), bundle)
    assert local != str(gone)
    a, b = load_map(local), load_map(default_map_path())
    assert (a.occupied == b.occupied).all() and a.resolution == b.resolution and a.origin == b.origin
    assert _local_map(str(default_map_path()), bundle) == str(default_map_path())

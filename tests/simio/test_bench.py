"""The bench: generator properties on the bundled map, the batch runner and its table."""
from __future__ import annotations

import importlib
import json
import math
import sys

import numpy as np
import pytest

from mission.bench import MAX_SPEED, format_table, generate_scenario, legal_reachability, run_bench
from mission.bench import batch
from planning.freespace import FreeSpace, block_box, block_disc, block_line
from mission.cli import main as cli_main
from mission.judge import judge_run, pair_gates
from mission.scenario import load_scenario, scenario_to_yaml
from planning.maps import default_map_path, load_map

N_GEN = 14


@pytest.fixture(scope="module")
def world():
    grid = load_map(default_map_path())
    return grid, FreeSpace(grid)


@pytest.fixture(scope="module")
def generated(world):
    grid, fs = world
    return [generate_scenario(grid, default_map_path(), np.random.default_rng([3, i]), seed=i, fs=fs)
            for i in range(N_GEN)]


def route_trajectory(gen):
    r = gen.route
    return np.c_[np.arange(len(r)) * 0.4, r, np.zeros(len(r))]


def test_start_and_goal_far_apart(world, generated):
    grid, fs = world
    diag = math.hypot(grid.width * grid.resolution, grid.height * grid.resolution)
    for gen in generated:
        s = gen.scenario
        assert math.hypot(s.goal.x - s.start.x, s.goal.y - s.start.y) >= 0.25 * diag
        assert gen.shortest_m >= 0.25 * diag
        assert fs.clearance_at(np.array([[s.start.x, s.start.y], [s.goal.x, s.goal.y]])).min() >= 0.4
        assert gen.shortest_time_s == pytest.approx(gen.shortest_m / MAX_SPEED)


def test_gates_span_corridors_with_legal_widths(world, generated):
    _, fs = world
    n_gates = 0
    for gen in generated:
        for left, right, _, _, _ in gen.gate_sections:
            width = float(np.hypot(*(left - right)))
            assert 0.9 - 1e-9 <= width <= 2.5 + 1e-9
            u = (left - right) / width
            # from each cone outwards along the gate line: a wall close by on both sides
            out_l, _ = fs.cross_section(left[None], u[None])
            out_r, _ = fs.cross_section(right[None], -u[None])
            assert 0.05 <= out_l[0] <= 0.85 and 0.05 <= out_r[0] <= 0.85
            assert out_l[0] + out_r[0] <= 0.95
            n_gates += 1
    assert n_gates >= N_GEN  # at least one per scenario on average


def test_legal_gates_are_passed_along_the_route_and_reversed_ones_avoided(world, generated):
    grid, fs = world
    reversed_seen = 0
    for gen in generated:
        s = gen.scenario
        gates = pair_gates(s.cones)
        assert len(gates) == gen.features.get("gates", 0) + gen.features.get("reversed_gates", 0)
        v = judge_run(route_trajectory(gen), s, None, np.zeros((0, 5)))
        assert v.gates_passed == gen.features.get("gates", 0)
        assert v.gates_reversed == 0
        reversed_seen += gen.features.get("reversed_gates", 0)
        # the route through the gates keeps their direction; a closed cross-section of a reversed gate
        # leaves the way open (the detour is the route)
        mask = fs.passable.copy()
        for left, right, wa, wb, direction in gen.gate_sections:
            mid = (left + right) / 2.0
            k = int(np.argmin(np.hypot(*(gen.route - mid).T)))
            k0, k1 = max(k - 3, 0), min(k + 3, len(gen.route) - 1)
            dot = np.dot(gen.route[k1] - gen.route[k0], [math.cos(direction), math.sin(direction)])
            if np.hypot(*(gen.route[k] - mid)) < 1.0:
                assert dot > 0.0  # a legal gate the route passes, along its direction
            else:
                block_line(fs, mask, wa, wb)  # a reversed gate off the route
        for ob in s.obstacles:
            if ob.box is not None:
                block_box(fs, mask, ob.box, 0.22)
            elif not ob.moving:
                block_disc(fs, mask, ob.circle[0], ob.circle[1], ob.circle[2] + 0.22)
        dist, _ = fs.dijkstra(fs.to_coarse(s.start.x, s.start.y), mask)
        gx, gy = fs.to_coarse(s.goal.x, s.goal.y)
        assert np.isfinite(dist[gy, gx])
    assert reversed_seen >= 1


def test_route_gates_lie_on_the_way_a_robot_replans_at_a_reversed_gate(world):
    """A robot that knows only the map meets a reversed gate on its map route and re-plans
    from 2-6 m before it: every route gate must be on those ways too (issue9-2 drew gates on
    the legal route from the start that such a robot never comes by)."""
    from mission.bench.legality import crosses
    grid, fs = world
    checked = 0
    for i in range(40):
        gen = generate_scenario(grid, default_map_path(), np.random.default_rng([2, i]), seed=i, fs=fs)
        n_rev = gen.features.get("reversed_gates", 0)
        if not n_rev:
            assert gen.discovery == []
            continue
        assert gen.discovery, "a reversed gate comes with the re-planned ways"
        for _, _, wall_a, wall_b, _ in gen.gate_sections[n_rev:]:
            for way in gen.discovery:   # the way comes through the gate's corridor (its cross-section)
                assert crosses(way, wall_a, wall_b)
            checked += 1
    assert checked >= 3


def test_cones_obstacles_and_kidnaps_are_placed_sensibly(world, generated):
    _, fs = world
    kinds = set()
    for gen in generated:
        s = gen.scenario
        kinds |= {k for k, v in gen.features.items() if v}
        xy = np.array([[c.x, c.y] for c in s.cones]).reshape(-1, 2)
        assert fs.is_free(xy).all()
        reach = legal_reachability(fs, gen.gate_sections, s.obstacles)
        assert reach(np.array([s.start.x, s.start.y]), np.array([s.goal.x, s.goal.y]))
        for k in s.kidnaps:
            p = np.array([k.to.x, k.to.y])
            assert fs.clearance_at(p)[0] >= 0.45
            assert len(xy) == 0 or np.hypot(*(xy - p).T).min() >= 2.0
            assert reach(p, np.array([s.goal.x, s.goal.y]))
            assert 0.0 < k.at < s.time_limit
        for ob in s.obstacles:
            if ob.moving:
                pts = np.array([ob.circle[:2], *ob.path])
                assert (fs.clearance_at(pts) >= ob.circle[2]).all()
    assert {"gates", "reversed_gates", "single_cones", "slaloms", "static_obstacles", "moving_obstacles",
            "kidnaps"} <= kinds


def test_generator_is_deterministic_and_writes_valid_files(world, generated, tmp_path):
    grid, fs = world
    again = generate_scenario(grid, default_map_path(), np.random.default_rng([3, 5]), seed=5, fs=fs)
    text = scenario_to_yaml(generated[5].scenario)
    assert scenario_to_yaml(again.scenario) == text
    path = tmp_path / "gen.yaml"
    path.write_text(text)
    back = load_scenario(path)
    assert back.cones == generated[5].scenario.cones and back.seed == 5


# --------------------------------------------------------------------------- batch + table
def fake_runner(scenario, seed, out_dir, quiet=True):
    """Outcome as a function of the seed, so the test can recompute the table."""
    ok = seed % 3 != 0
    return {"success": ok, "reason": "goal_reached" if ok else ("time_limit" if seed % 2 else "no_legal_path"),
            "sim_time_s": 150.0 + seed % 7, "cone_violations": int(seed % 4 == 1 and not ok),
            "collisions": int(seed % 5 == 2), "kidnaps": len(scenario.kidnaps)}


def test_bench_table_from_a_fake_runner(tmp_path, monkeypatch):
    mod = tmp_path / "simio_fake_runner.py"
    mod.write_text("from math import fsum\n" + "\n".join(
        __import__("inspect").getsource(fake_runner).splitlines()) + "\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    runner = importlib.import_module("simio_fake_runner").fake_runner

    one = run_bench(None, scenarios=6, seed=2, jobs=1, runner=runner, progress=False)
    two = run_bench(None, scenarios=6, seed=2, jobs=2, runner=runner, progress=False)
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in one.rows]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time_s"} for r in two.rows]

    seeds = [2000 + i for i in range(6)]
    assert [r["seed"] for r in one.rows] == seeds
    a = one.aggregate()
    ok = [s for s in seeds if s % 3 != 0]
    assert a["successes"] == len(ok) and a["success_rate"] == pytest.approx(len(ok) / 6, abs=1e-4)
    assert a["cone_violations"] == sum(s % 4 == 1 and s % 3 == 0 for s in seeds)
    assert a["collisions"] == sum(s % 5 == 2 for s in seeds)
    fails = {}
    for s in seeds:
        if s % 3 == 0:
            reason = "time_limit" if s % 2 else "no_legal_path"
            fails[reason] = fails.get(reason, 0) + 1
    assert a["failures_by_reason"] == fails
    ratios = [r["sim_time_s"] / (r["shortest_m"] / MAX_SPEED) for r in one.rows if r["success"] and not r["kidnaps"]]
    assert a["time_ratio_runs"] == len(ratios) and all("time_ratio" not in r for r in one.rows if r["kidnaps"])
    assert a["mean_time_ratio"] == pytest.approx(np.mean(ratios), abs=1e-3)
    assert a["success_wilson_lower_95"] < a["success_rate"]
    for r in one.rows:
        if not r["success"]:
            cell = a["failure_taxonomy"][r["reason"]]
            assert all(cell[f] >= 1 for f in r["taxonomy"])
    assert a["mean_sim_time_s"] == pytest.approx(np.mean([150.0 + s % 7 for s in ok]), abs=0.01)
    kid_ok = sum(r["kidnaps"] for r in one.rows if r["success"])
    assert a["kidnaps_recovered"] == kid_ok and a["kidnaps"] == sum(r["kidnaps"] for r in one.rows)

    table = format_table(one)
    assert f"{len(ok)}/6" in table and "failures by reason" in table and "Wilson" in table
    assert "reason x feature" in table
    for reason, count in fails.items():
        assert reason in table
    assert json.loads(one.to_json())["runs"][0]["seed"] == 2000


def test_a_crashing_runner_is_an_error_row():
    def boom(scenario, seed, out_dir, quiet=True):
        raise RuntimeError("kaput")
    res = run_bench(None, scenarios=2, seed=1, jobs=1, runner=boom, progress=False)
    assert [r["reason"] for r in res.rows] == ["error", "error"] and "kaput" in res.rows[0]["error"]
    assert res.aggregate()["failures_by_reason"] == {"error": 2}


def test_bench_cli_json_and_bad_input(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(batch, "default_runner", fake_runner)
    assert cli_main(["bench", "--scenarios", "3", "--seed", "4", "--jobs", "1", "--json"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["scenarios"] == 3 and len(data["runs"]) == 3 and "bench [" in captured.err
    assert cli_main(["bench", "-n", "3", "--seed", "4", "-j", "1", "--quiet", "--min-success", "1.0"]) == 1
    assert "success" in capsys.readouterr().out
    assert cli_main(["bench", "--map", str(tmp_path / "none.yaml")]) == 2
    err = capsys.readouterr().err
    assert "none.yaml" in err and "--map" in err and len(err.strip().splitlines()) == 1
    assert cli_main(["bench", "--scenarios", "0"]) == 2


def test_failure_reasons_name_what_spoiled_a_reached_goal():
    from mission.bench import failure_reason
    assert failure_reason({"reason": "time_limit"}) == "time_limit"
    assert failure_reason({"reason": "goal_reached", "cone_violations": 2}) == "goal_reached_with_violations"
    assert failure_reason({"reason": "goal_reached", "cone_violations": 1, "collisions": 1}) == \
        "goal_reached_with_violations_and_collisions"


def test_bench_config_reaches_every_run_and_the_table(monkeypatch, capsys, tmp_path):
    seen = []

    def runner(scenario, seed, out_dir, quiet=True, config=None, mcap=False):
        seen.append((config.waypoints.fusion if config else None, mcap, scenario.start == config.start))
        return {"success": True, "reason": "goal_reached", "sim_time_s": 10.0}

    monkeypatch.setattr(batch, "default_runner", runner)
    cfg = tmp_path / "fusion.yaml"
    cfg.write_text("waypoints:\n  fusion: seed\n")
    assert cli_main(["bench", "-n", "2", "--seed", "4", "-j", "1", "--quiet", "--config", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "config fusion.yaml" in out.splitlines()[0]
    assert seen == [("seed", False, False), ("seed", False, False)]  # (the runner puts the scenario's poses on)
    assert cli_main(["bench", "-n", "1", "--config", str(tmp_path / "none.yaml")]) == 2
    assert "none.yaml" in capsys.readouterr().err
    assert cli_main(["bench", "-n", "1", "--mcap"]) == 2
    assert "--mcap needs --out" in capsys.readouterr().err
def test_wilson_lower_bound():
    from mission.bench.batch import wilson_lower
    assert wilson_lower(0, 0) == 0.0
    assert wilson_lower(97, 100) == pytest.approx(0.9155, abs=1e-3)
    assert wilson_lower(200, 200) == pytest.approx(0.9812, abs=1e-3)
    assert wilson_lower(0, 10) == 0.0


def test_keep_failures_keeps_only_the_failed_run_folders(tmp_path, monkeypatch):
    def runner(scenario, seed, out_dir, quiet=True):
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "summary.json").write_text("{}")
        return fake_runner(scenario, seed, out_dir, quiet)
    res = run_bench(None, scenarios=6, seed=2, jobs=1, runner=runner, out_root=tmp_path, progress=False,
                    keep="failures")
    kept = sorted(p.name for p in tmp_path.iterdir())
    assert kept == [f"run_{r['index']:03d}" for r in res.rows if not r["success"]] and kept
    monkeypatch.setattr(batch, "default_runner", fake_runner)
    assert cli_main(["bench", "-n", "2", "--keep", "failures"]) == 2, "--keep needs --out"

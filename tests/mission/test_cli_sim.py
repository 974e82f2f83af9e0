"""`cone-mission sim` end to end: the bundled mission, determinism, exit codes, the run folder."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "mission.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("default")
    done = cli("sim", "--out", str(out), "--json")
    return done, out


def test_default_mission_succeeds_without_contact_or_violation(default_run):
    done, out = default_run
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)
    assert summary["success"] is True and summary["reason"] == "goal_reached"
    assert summary["collisions"] == 0 and summary["cone_violations"] == 0
    assert summary["kidnaps"] == 1 and summary["kidnaps_recovered"] == 1
    assert summary["gates_passed"] >= 3
    for name in ("summary.json", "trajectory.csv", "obstacles.csv", "events.jsonl", "ticks.jsonl",
                 "scenario.yaml", "mission.png", "run.mcap"):
        assert (out / name).is_file(), name
    assert (out / "trajectory.csv").read_text().splitlines()[0] == "t,x,y,yaw"


def test_the_kidnap_goes_guard_then_relocalize_then_resumes(default_run):
    _, out = default_run
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    branches = [e["branch"] for e in events if e["type"] == "branch"]
    i = branches.index("kidnap guard")
    assert branches[i + 1] == "relocalize"
    assert branches[i + 2] in ("final goal", "follow waypoint")
    assert any(e["type"] == "relocalized" for e in events)


def test_judge_agrees_with_the_summary(default_run):
    _, out = default_run
    done = cli("judge", str(out), "--json")
    assert done.returncode == 0, done.stderr
    verdict = json.loads(done.stdout)
    summary = json.loads((out / "summary.json").read_text())
    assert verdict["cone_violations"] == summary["cone_violations"] == 0
    assert verdict["collisions"] == summary["collisions"] == 0


def test_tree_state_from_the_run_folder(default_run):
    _, out = default_run
    done = cli("tree", "--run", str(out), "--at", "42.0")
    assert done.returncode == 0, done.stderr
    assert "active branch: kidnap guard" in done.stderr


def short_scenario(tmp_path, seed=3):
    path = tmp_path / "short.yaml"
    path.write_text("start: [3.5, 12.0, 0.0]\ngoal: [12.0, 13.0, 0.0]\ncones:\n  - [8.0, 13.5, red]\n"
                    "  - [8.0, 12.5, yellow]\nobstacles:\n  - {circle: [10.0, 11.4, 0.2], path: [[10.0, 13.5]], "
                    f"speed: 0.3}}\ntime_limit: 25\nseed: {seed}\n")
    return path


def test_same_scenario_and_seed_give_an_identical_trajectory(tmp_path):
    scenario = short_scenario(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli("sim", str(scenario), "--out", str(a), "--quiet").returncode in (0, 1)
    assert cli("sim", str(scenario), "--out", str(b), "--quiet").returncode in (0, 1)
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()
    c = tmp_path / "c"
    cli("sim", str(scenario), "--out", str(c), "--quiet", "--seed", "4")
    assert (a / "trajectory.csv").read_bytes() != (c / "trajectory.csv").read_bytes()


def test_time_limit_fails_with_exit_1(tmp_path):
    scenario = short_scenario(tmp_path)
    scenario.write_text(scenario.read_text().replace("time_limit: 25", "time_limit: 5"))
    done = cli("sim", str(scenario), "--out", str(tmp_path / "run"), "--json")
    assert done.returncode == 1
    assert json.loads(done.stdout)["reason"] == "time_limit"
    events = [json.loads(line) for line in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    assert [(e["success"], e["reason"]) for e in events if e["type"] == "mission_end"] == [(False, "time_limit")]
    assert events[-1]["type"] == "mission_end"


def test_bad_scenario_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("start: [0, 0, 0]\ngoal: [1, 1, 0]\ncones:\n  - [1, 2, purple]\n")
    done = cli("sim", str(bad))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert str(bad) in lines[0] and "purple" in lines[0]


def test_sim_config_sets_the_mission_and_the_scenario_keeps_its_poses(monkeypatch, tmp_path, capsys):
    import mission.sim.run as run_mod
    from mission import cli as cli_main
    from mission.scenario import default_scenario

    got = {}

    def fake(scenario, options):
        got["options"], got["scenario"] = options, scenario
        return {"success": True, "reason": "goal_reached", "sim_time_s": 1.0, "wall_time_s": 1.0,
                "realtime_factor": 1.0, "cpu_time_s": 1.0, "gates_passed": 0, "cone_violations": 0,
                "collisions": 0, "kidnaps": 0, "kidnaps_recovered": 0}

    monkeypatch.setattr(run_mod, "run_scenario", fake)
    cfg = tmp_path / "m.yaml"
    cfg.write_text("waypoints:\n  fusion: seed\nsides:\n  blue: left\n")
    assert cli_main.main(["sim", "--config", str(cfg), "--out", str(tmp_path / "r"), "--no-mcap",
                          "--mcap-images", "all"]) == 0
    o = got["options"]
    assert o.config.waypoints.fusion == "seed" and o.config.sides["blue"].value == "left"
    assert o.mcap is False and o.mcap_image_hz is None and o.live is None and o.realtime == 0.0
    assert run_mod.mission_config_for(default_scenario(), o.config).start == default_scenario().start
    assert cli_main.main(["sim", "--mcap-images", "fast"]) == 2  # a usage error: one line, status 2
    assert "expected a rate in Hz or 'all'" in capsys.readouterr().err

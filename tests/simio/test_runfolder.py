"""The run folder (SPEC section 3): files, headers, summary keys, determinism, judge, CLI."""
from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.cli import main as cli_main
from mission.judge import judge_folder
from mission.runfolder import SUMMARY_KEYS, RunRecorder
from mission.scenario import Kidnap, Obstacle, Scenario, load_scenario
from planning.geometry import Pose2D
from planning.rules import Cone

SPEC_KEYS = ["success", "reason", "sim_time_s", "wall_time_s", "path_length_m", "collisions",
             "cone_violations", "gates_total", "gates_passed", "gates_skipped_by_kidnap", "kidnaps", "ticks", "seed"]


def scenario(map_path: Path, cones=None) -> Scenario:
    return Scenario(
        start=Pose2D(0.0, 0.0, 0.0), goal=Pose2D(8.0, 0.0, 0.0), map_path=map_path,
        cones=cones if cones is not None else [Cone(4.0, 0.5, "red"), Cone(4.0, -0.5, "yellow")],
        obstacles=[Obstacle(box=(6.0, 1.5, 6.5, 2.0)),
                   Obstacle(circle=(2.0, 2.0, 0.2), path=((2.0, 1.0),), speed=0.2)],
        kidnaps=[Kidnap(at=10.0, to=Pose2D(1.0, -1.0, 0.0))], time_limit=100.0, seed=5)


def record(out: Path, s: Scenario, grid, traj: np.ndarray, summary=None, judge=None) -> dict:
    rec = RunRecorder(out, s, grid)
    rec.record_event({"t": 0.0, "type": "branch", "branch": "final_goal"})
    for i, (t, x, y, yaw) in enumerate(traj):
        ob = s.obstacles[1]
        ox, oy = ob.position_at(t)
        rec.record_step(t, Pose2D(x, y, yaw), Pose2D(x + 0.05, y - 0.03, yaw), [(1, ox, oy, 0.2)])
        if i % 10 == 0:
            rec.record_tick({"t": t, "tick": i // 10, "statuses": {"root": "RUNNING"}, "branch": "final_goal"})
        if i == 20:
            rec.record_plan(t, np.array([[x, y], [4.0, 0.0], [8.0, 0.0]]))
            rec.record_event({"t": t, "type": "waypoint", "x": 4.0, "y": 0.0})
            rec.record_event({"t": t, "type": "goal_requested", "x": 8.0, "y": 0.0, "yaw": 0.0})
    rec.record_event({"t": float(traj[-1, 0]), "type": "goal_result", "status": "succeeded"})
    return rec.finish(summary if summary is not None else {"success": True, "reason": "goal_reached"}, judge=judge)


def test_files_headers_and_summary_keys(tmp_path, tmp_map, room, line):
    traj = line([(0.0, 0.0), (8.0, 0.0)])
    out = tmp_path / "run"
    summary = record(out, scenario(tmp_map), room, traj)
    for name in ("summary.json", "trajectory.csv", "obstacles.csv", "events.jsonl", "ticks.jsonl",
                 "scenario.yaml", "mission.png"):
        assert (out / name).is_file(), name
    assert list(summary)[:len(SPEC_KEYS)] == SPEC_KEYS == list(SUMMARY_KEYS)
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == summary
    assert summary["gates_passed"] == 1 and summary["cone_violations"] == 0 and summary["collisions"] == 0
    assert summary["seed"] == 5 and summary["ticks"] == len(range(0, len(traj), 10))
    assert summary["path_length_m"] == pytest.approx(8.0, abs=1e-3)
    assert summary["sim_time_s"] == pytest.approx(traj[-1, 0], abs=1e-4)
    assert summary["kidnaps"] == 1  # the scenario's kidnap at 10 s happened before the end

    rows = (out / "trajectory.csv").read_text().splitlines()
    assert rows[0] == "t,x,y,yaw" and len(rows) == len(traj) + 1
    assert rows[1] == "0.0000,0.0000,0.0000,0.0000"
    orows = (out / "obstacles.csv").read_text().splitlines()
    assert orows[0] == "t,id,x,y,r" and len(orows) == len(traj) + 1 and orows[1].split(",")[1] == "1"

    events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    assert all("t" in e and "type" in e for e in events)
    assert [e["t"] for e in events] == sorted(e["t"] for e in events)
    assert {"branch", "waypoint", "goal_result", "cone_pass", "gate_passed"} <= {e["type"] for e in events}
    ticks = [json.loads(x) for x in (out / "ticks.jsonl").read_text().splitlines()]
    assert len(ticks) == summary["ticks"] and ticks[0]["tick"] == 0

    back = load_scenario(out / "scenario.yaml")
    assert back.map_path == tmp_map.resolve() and back.seed == 5 and back.cones == scenario(tmp_map).cones
    img = cv2.imread(str(out / "mission.png"))
    assert img is not None and img.shape[0] > 200 and img.shape[1] > 400
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # a drawing, not a blank page


def test_writer_is_deterministic(tmp_path, tmp_map, room, line):
    traj = line([(0.0, 0.0), (4.0, 1.0), (8.0, 0.0)])
    a = tmp_path / "a"
    b = tmp_path / "b"
    record(a, scenario(tmp_map), room, traj)
    record(b, scenario(tmp_map), room, traj)
    for name in ("trajectory.csv", "obstacles.csv", "events.jsonl", "ticks.jsonl", "scenario.yaml", "mission.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_judge_feeds_the_summary_and_keeps_the_callers_values(tmp_path, tmp_map, room, line):
    traj = line([(0.0, 0.0), (4.0, 0.0), (4.0, 0.0), (8.0, 0.0)])
    s = scenario(tmp_map, cones=[Cone(4.0, -0.6, "red")])  # passed on the right: a violation
    out = tmp_path / "run"
    summary = record(out, s, room, traj, {"success": True, "reason": "goal_reached", "collisions": 3,
                                          "extra": "kept"}, judge=True)
    assert summary["cone_violations"] == 1 and summary["collisions"] == 0
    assert summary["sim_collisions"] == 3 and summary["extra"] == "kept"
    types = [json.loads(x)["type"] for x in (out / "events.jsonl").read_text().splitlines()]
    assert types.count("violation") == 1
    verdict = judge_folder(out)
    assert verdict.cone_violations == 1 and verdict.collisions == 0


def test_a_caller_that_judged_is_trusted(tmp_path, tmp_map, room, line):
    traj = line([(0.0, 0.0), (8.0, 0.0)])
    out = tmp_path / "run"
    given = {"success": False, "reason": "time_limit", "collisions": 0, "cone_violations": 0, "gates_passed": 7}
    summary = record(out, scenario(tmp_map), room, traj, given)
    assert summary["gates_passed"] == 7 and summary["success"] is False and summary["reason"] == "time_limit"
    types = [json.loads(x)["type"] for x in (out / "events.jsonl").read_text().splitlines()]
    assert "gate_passed" not in types


def test_judge_cli_exit_codes(tmp_path, tmp_map, room, line, capsys):
    clean, dirty = tmp_path / "clean", tmp_path / "dirty"
    record(clean, scenario(tmp_map), room, line([(0.0, 0.0), (8.0, 0.0)]))
    record(dirty, scenario(tmp_map), room, line([(0.0, 0.0), (8.0, 0.0), (8.0, 0.0), (0.0, 0.0)]))
    assert cli_main(["judge", str(clean)]) == 0
    assert "CLEAN" in capsys.readouterr().out
    assert cli_main(["judge", str(dirty), "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["cone_violations"] == 2 and data["gates_passed"] == 1 and data["clean"] is False

    (dirty / "trajectory.csv").write_text("time,x,y\n1,2,3\n")
    assert cli_main(["judge", str(dirty)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trajectory.csv" in err and "header" in err
    assert cli_main(["judge", str(tmp_path / "nowhere")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    (clean / "scenario.yaml").write_text("start: [0, 0, 0]\ngoal: [1, 1, 0]\nbogus: 1\n")
    assert cli_main(["judge", str(clean)]) == 2
    err = capsys.readouterr().err
    assert "scenario.yaml:3: field 'bogus'" in err


def test_csv_reader_checks_rows(tmp_path):
    from planning.errors import InputError
    from mission.judge import read_csv_table
    p = tmp_path / "trajectory.csv"
    p.write_text("t,x,y,yaw\n")
    assert read_csv_table(p, "t,x,y,yaw").shape == (0, 4)
    p.write_text("t,x,y,yaw\n0.0,1.0,2.0,0.5\n0.05,1.0,2.0\n")
    with pytest.raises(InputError, match="trajectory.csv"):
        read_csv_table(p, "t,x,y,yaw")
    p.write_text("t,x,y,yaw\n0.0,1.0,2.0,0.5\n0.05,nan,2.0,0.5\n")
    with pytest.raises(InputError) as info:
        read_csv_table(p, "t,x,y,yaw")
    assert info.value.line == 3 and "non-finite" in info.value.one_line()

"""`cone-mission bench --faults`: every fault class over the same scenarios, fault x outcome."""
from __future__ import annotations

import json

from mission.bench.faults import FAULT_CLASSES, FaultRunner, format_matrix, outcome, run_fault_matrix
from mission.cli import main as cli_main
from mission.commands.bench import FAULT_CLASS_NAMES


def faults_seen_runner(scenario, seed, out_dir, quiet=True):
    """Outcome from the faults put on the scenario (and the seed), so the matrix can be checked."""
    f = scenario.faults
    if f.nav_goal_rejected:
        return {"success": False, "reason": "no_legal_path", "cone_violations": 0, "collisions": 0,
                "faults": {"nav_goal_rejected": 2}}
    if f.lidar_dropout:
        raise RuntimeError("lidar gone")
    return {"success": seed % 2 == 0, "reason": "goal_reached" if seed % 2 == 0 else "time_limit",
            "cone_violations": int(seed % 3 == 0), "collisions": 0}


def test_the_cli_lists_every_fault_class():
    assert tuple(FAULT_CLASSES) == FAULT_CLASS_NAMES and not FAULT_CLASSES["none"].any
    assert all(FAULT_CLASSES[n].any for n in FAULT_CLASS_NAMES if n != "none")


def test_each_class_reaches_the_runner_and_outcomes_are_counted():
    results = run_fault_matrix(["none", "nav_goal_rejected", "lidar_dropout"], scenarios=4, seed=1, jobs=1,
                               progress=False, runner=faults_seen_runner)
    assert [r["seed"] for r in results["none"].rows] == [r["seed"] for r in results["lidar_dropout"].rows]
    assert [outcome(r) for r in results["nav_goal_rejected"].rows] == ["no_legal_path"] * 4
    assert results["nav_goal_rejected"].rows[0]["faults"] == {"nav_goal_rejected": 2}
    assert [outcome(r) for r in results["lidar_dropout"].rows] == ["crash"] * 4
    # seeds 1000..1003: success on even seeds unless a violation (seed % 3 == 0)
    assert [outcome(r) for r in results["none"].rows] == ["success", "time_limit", "violation", "time_limit"]
    text = format_matrix(results)
    lines = {line.split()[0]: line for line in text.splitlines()[2:] if line.strip() and "crash:" not in line}
    assert lines["none"].split()[1:5] == ["1/4", "1", "0", "0"] and "time_limit 2" in lines["none"]
    assert lines["lidar_dropout"].split()[1:5] == ["0/4", "0", "0", "4"] and "lidar gone" in text
    assert "no_legal_path 4" in lines["nav_goal_rejected"]


def test_fault_runner_puts_the_faults_on_the_scenario():
    seen = []
    FaultRunner(FAULT_CLASSES["pose_late"], lambda s, seed, out, quiet=True: seen.append(s.faults) or {})(
        __import__("mission.scenario", fromlist=["x"]).default_scenario(), 1, None)
    assert seen == [FAULT_CLASSES["pose_late"]]


def test_bench_faults_cli(monkeypatch, capsys):
    import mission.bench.batch as batch
    monkeypatch.setattr(batch, "default_runner", faults_seen_runner)
    assert cli_main(["bench", "--faults", "none,nav_goal_rejected", "-n", "2", "-j", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "cone-mission bench --faults: 2 scenarios" in out and "nav_goal_rejected" in out
    assert cli_main(["bench", "--faults", "none", "-n", "2", "-j", "1", "--quiet", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["none"]["runs"] == 2
    assert cli_main(["bench", "--faults", "meteor"]) == 2
    assert "unknown fault class meteor" in capsys.readouterr().err

"""People in the way: missions the simulated robot must finish, judged by ``cone-mission judge``."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mission.cli import main as cli_main
from mission.scenario import load_scenario
from mission.sim.nav_safety import SafetyLayer
from mission.sim.run import RunOptions, run_scenario

DATA = Path(__file__).resolve().parent / "data"


def test_a_person_crossing_the_corridor_ahead_is_passed_without_contact(tmp_path, capsys):
    scenario = load_scenario(DATA / "person_crossing.yaml")
    summary = run_scenario(scenario, RunOptions(out_dir=tmp_path / "run"))
    assert summary["success"] and summary["reason"] == "goal_reached", summary
    assert summary["collisions"] == 0
    assert cli_main(["judge", str(tmp_path / "run")]) == 0
    assert "CLEAN" in capsys.readouterr().out


def _closest_approach(run: Path) -> float:
    """Least distance (m) between the robot's and the person's centres over the run, from the
    run folder's true trajectory and obstacle track (one row per sim step each)."""
    traj = np.loadtxt(run / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
    person = np.loadtxt(run / "obstacles.csv", delimiter=",", skiprows=1, ndmin=2)
    assert np.array_equal(traj[:, 0], person[:, 0]), "one row per step in both"
    return float(np.hypot(traj[:, 1] - person[:, 2], traj[:, 2] - person[:, 3]).min())


@pytest.mark.parametrize("name", ["person_head_on", "person_head_on_own_line"])
def test_a_person_walking_straight_at_the_robot_is_passed_without_contact(name, tmp_path, capsys):
    # person_head_on: a line beside the robot's, with passing room; person_head_on_own_line: on
    # the robot's own line, not yielding (seed 5 ran into them before the navigation server
    # stepped aside early)
    scenario = load_scenario(DATA / f"{name}.yaml")
    run = tmp_path / "run"
    summary = run_scenario(scenario, RunOptions(out_dir=run))
    assert summary["success"] and summary["reason"] == "goal_reached", summary
    assert summary["collisions"] == 0
    assert _closest_approach(run) < 1.5, "the person really met the robot"
    assert cli_main(["judge", str(run)]) == 0
    assert "CLEAN" in capsys.readouterr().out


def test_evasive_backing_keeps_short_of_a_cone_behind():
    behind = np.array([[-0.4, 0.3]])  # base frame: 0.4 m behind, to the left
    assert SafetyLayer.passes_cone_backing(-0.26, 1.2, behind)
    assert not SafetyLayer.passes_cone_backing(0.26, 1.2, behind), "forward motion is the planner's"
    assert not SafetyLayer.passes_cone_backing(-0.26, 1.2, np.array([[0.5, 0.3]])), "cone ahead"
    assert not SafetyLayer.passes_cone_backing(-0.26, 1.2, np.array([[-0.4, 2.0]])), "beyond pass range"

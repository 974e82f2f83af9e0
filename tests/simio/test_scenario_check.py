"""Scenario geometry checks before a run (mission/scenario_check.py) and `sim --check`."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mission.scenario import ScenarioError, default_scenario, parse_scenario
from mission.scenario_check import check_geometry, check_scenario, legal_route_problem
from planning.maps import OccupancyGrid, save_map
from tests.conftest import ROOT


def _split_room() -> OccupancyGrid:
    """The 12 x 6 m room (origin (-1, -3)) with a wall across x = 5 m, open for y in [-0.6, 0.6]."""
    res = 0.05
    w, h = int(12 / res), int(6 / res)
    occ = np.zeros((h, w), dtype=bool)
    occ[:3, :] = occ[-3:, :] = True
    occ[:, :3] = occ[:, -3:] = True
    ix = int((5.0 + 1.0) / res)
    ys = (np.arange(h) + 0.5) * res - 3.0
    occ[np.abs(ys) > 0.6, ix:ix + 3] = True
    return OccupancyGrid.from_occupied(occ, res, origin=(-1.0, -3.0), source="split room")


@pytest.fixture(scope="module")
def split_room() -> OccupancyGrid:
    return _split_room()


def scenario(text: str):
    return parse_scenario(text, source="s.yaml", check_map=False)


GATE_EAST = "  - [5.1, 0.45, red]\n  - [5.1, -0.45, yellow]\n"   # legal eastwards (red on the left)
GATE_WEST = "  - [5.1, -0.45, red]\n  - [5.1, 0.45, yellow]\n"   # legal westwards only


@pytest.mark.parametrize("key, text, words", [
    ("start", "start: [20, 0, 0]\ngoal: [8, 0, 0]\n", "off the map"),
    ("goal", "start: [0, 0, 0]\ngoal: [8, -2.9, 0]\n", "inside a wall"),
    ("goal", "start: [0, 0, 0]\ngoal: [8, -2.7, 0]\n", "too close to a wall"),
    ("start", "start: [0, 2.75, 0]\ngoal: [8, 0, 0]\n", "footprint"),
    ("cones[1]", "start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n  - [2, 1, red]\n  - [5.05, 2, red]\n",
     "inside a wall"),
    ("cones[1]", "start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n  - [2, 1, red]\n  - [2.1, 1.05, yellow]\n",
     "overlap"),
    ("kidnaps[0].to", "start: [0, 0, 0]\ngoal: [8, 0, 0]\nkidnaps:\n  - {at: 5, to: [-3, 0, 0]}\n",
     "off the map"),
    ("kidnaps[0].to", "start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n  - [2, 1, red]\n"
                      "kidnaps:\n  - {at: 5, to: [2.1, 1.1, 0]}\n", "cones[0]"),
    ("start", "start: [0, 0, 0]\ngoal: [8, 0, 0]\nobstacles:\n  - {box: [-0.1, -0.1, 0.1, 0.1]}\n",
     "obstacles[0]"),
])
def test_impossible_places_are_bad_input_naming_the_field(split_room, key, text, words):
    s = scenario(text)
    with pytest.raises(ScenarioError) as info:
        check_geometry(s, split_room)
    assert info.value.field == key and words in info.value.one_line()
    assert info.value.line == s.lines[key]
    assert "s.yaml:" in info.value.one_line()


def test_the_error_line_is_the_fields_line(split_room):
    s = scenario("start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n  - [2, 1, red]\n  - [30, 1, red]\n")
    with pytest.raises(ScenarioError) as info:
        check_geometry(s, split_room)
    assert info.value.line == 5 and "s.yaml:5: field 'cones[1]'" in info.value.one_line()


def test_possible_places_pass(split_room):
    s = scenario("start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n" + GATE_EAST +
                 "  - [3.0, 2.8, green]\n"  # a cone standing against the wall is allowed
                 "kidnaps:\n  - {at: 5, to: [1, 1, 90]}\n")
    assert check_scenario(s, split_room) is None


def test_a_goal_behind_a_one_way_door_has_no_legal_route(split_room):
    forward = scenario("start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n" + GATE_EAST)
    assert legal_route_problem(forward, split_room) is None
    backward = scenario("start: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n" + GATE_WEST)
    problem = legal_route_problem(backward, split_room)
    assert problem is not None and problem.startswith("no legal route from the start (0, 0) to the goal (8, 0)")
    assert "one-way" in problem
    # the same door is the way back west
    assert legal_route_problem(scenario("start: [8, 0, 0]\ngoal: [0, 0, 0]\ncones:\n" + GATE_WEST),
                               split_room) is None


def test_a_static_obstacle_closing_the_only_way_leaves_no_route(split_room):
    s = scenario("start: [0, 0, 0]\ngoal: [8, 0, 0]\nobstacles:\n  - {box: [4.5, -0.7, 4.9, 0.7]}\n")
    assert legal_route_problem(s, split_room) is not None
    moving = scenario("start: [0, 0, 0]\ngoal: [8, 0, 0]\nobstacles:\n"
                      "  - {circle: [4.7, 0, 0.3], path: [[4.7, 2]], speed: 0.2}\n")
    assert legal_route_problem(moving, split_room) is None  # moving obstacles pass


def test_the_bundled_mission_passes():
    s = default_scenario()
    from mission.sim.run import load_grid
    assert check_scenario(s, load_grid(s)) is None


def cli(*args):
    return subprocess.run([sys.executable, "-m", "mission.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


@pytest.fixture(scope="module")
def map_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("map")
    return save_map(_split_room(), folder / "split.yaml")


def test_sim_check_validates_without_running(map_file, tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(f"map: {map_file}\nstart: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n{GATE_EAST}")
    done = cli("sim", "--check", str(good))
    assert done.returncode == 0, done.stderr
    assert "ok" in done.stdout and not (ROOT / "runs" / "good-seed0").exists()

    wall = tmp_path / "wall.yaml"
    wall.write_text(f"map: {map_file}\nstart: [0, 0, 0]\ngoal: [8, -2.9, 0]\n")
    done = cli("sim", "--check", str(wall))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "wall.yaml:3: field 'goal'" in done.stderr and "Traceback" not in done.stderr

    door = tmp_path / "door.yaml"
    door.write_text(f"map: {map_file}\nstart: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n{GATE_WEST}")
    done = cli("sim", "--check", str(door))
    assert done.returncode == 1 and "no_legal_path" in done.stdout + done.stderr


def test_sim_reports_no_legal_path_before_the_run(map_file, tmp_path):
    door = tmp_path / "door.yaml"
    door.write_text(f"map: {map_file}\nstart: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n{GATE_WEST}")
    out = tmp_path / "run"
    done = cli("sim", str(door), "--out", str(out), "--quiet")
    assert done.returncode == 1
    assert "no_legal_path" in done.stdout and "no legal route" in done.stdout
    assert "Traceback" not in done.stderr

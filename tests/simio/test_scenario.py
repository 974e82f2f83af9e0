"""Scenario loader (SPEC section 2): every field, the direction string, each error kind."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from mission.scenario import (DIRECTIONS_DEG, Scenario, ScenarioError, bundled_map_path, load_scenario,
                              parse_scenario, scenario_to_yaml)
from planning.geometry import Pose2D
from planning.rules import Cone

FULL = """\
map: maps/room.yaml
start: [1.0, 2.0, 90]
goal: "11.8, -9.81, TurtleBot4Directions.SOUTH_WEST"
cones:
  - [-17.2, 0.85, red]
  - [-17.2, -0.85, Yellow]
  - [3, 4, blue]
  - [5, 6, orange]
  - [7, 8, green]
obstacles:
  - {box: [0, 1, 2, 3]}
  - {circle: [4, 5, 0.3]}
  - {circle: [6, 7, 0.25], path: [[8, 7], [8, 9]], speed: 0.3}
kidnaps:
  - {at: 60.0, to: [1, 2, 180], sensed: true, lift_s: 2.5}
  - {at: 80, to: "3, 4, TurtleBot4Directions.EAST", sensed: false}
time_limit: 600
seed: 7
"""


@pytest.fixture()
def mapdir(tmp_path: Path) -> Path:
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "room.yaml").write_text("image: room.pgm\n")
    return tmp_path


def write(dirpath: Path, text: str, name: str = "s.yaml") -> Path:
    p = dirpath / name
    p.write_text(text)
    return p


def test_every_field(mapdir):
    s = load_scenario(write(mapdir, FULL))
    assert s.map_path == (mapdir / "maps" / "room.yaml")
    assert s.start == Pose2D(1.0, 2.0, math.radians(90))
    assert s.goal.x == 11.8 and s.goal.y == -9.81
    assert s.goal.yaw == pytest.approx(math.radians(135))
    assert s.cones[0] == Cone(-17.2, 0.85, "red")
    assert [c.colour for c in s.cones] == ["red", "yellow", "blue", "orange", "green"]
    box, circle, moving = s.obstacles
    assert box.box == (0.0, 1.0, 2.0, 3.0) and not box.moving
    assert circle.circle == (4.0, 5.0, 0.3) and not circle.moving
    assert moving.moving and moving.path == ((8.0, 7.0), (8.0, 9.0)) and moving.speed == 0.3
    k0, k1 = s.kidnaps
    assert (k0.at, k0.sensed, k0.lift_s) == (60.0, True, 2.5)
    assert k0.to.x == 1.0 and abs(abs(k0.to.yaw) - math.pi) < 1e-12
    assert (k1.at, k1.sensed, k1.lift_s) == (80.0, False, 3.0)  # lift_s default
    assert k1.to.yaw == pytest.approx(math.radians(270) - 2 * math.pi)
    assert s.time_limit == 600.0 and s.seed == 7
    assert s.source == (mapdir / "s.yaml").resolve()


def test_defaults_and_bundled_map(tmp_path):
    s = load_scenario(write(tmp_path, "start: [0, 0, 0]\ngoal: [1, 1, 0]\n"))
    assert s.map_path is None and s.cones == [] and s.obstacles == [] and s.kidnaps == []
    assert s.time_limit == 900.0 and s.seed == 0


@pytest.mark.parametrize("name,deg", sorted(DIRECTIONS_DEG.items()))
def test_direction_strings(tmp_path, name, deg):
    s = parse_scenario(f'start: "1.5, -2, TurtleBot4Directions.{name}"\ngoal: [0, 0, 0]\n', "x.yaml")
    assert (s.start.x, s.start.y) == (1.5, -2.0)
    assert math.cos(s.start.yaw) == pytest.approx(math.cos(math.radians(deg)))
    assert math.sin(s.start.yaw) == pytest.approx(math.sin(math.radians(deg)))


def test_turtlebot_directions_match_spec():
    assert DIRECTIONS_DEG == {"NORTH": 0, "NORTH_WEST": 45, "WEST": 90, "SOUTH_WEST": 135, "SOUTH": 180,
                              "SOUTH_EAST": 225, "EAST": 270, "NORTH_EAST": 315}


BASE = "start: [0, 0, 0]\ngoal: [1, 1, 0]\n"
ERRORS = [
    # (text, line, key, words in the message)
    (BASE + "colour: red\n", 3, "colour", "unknown key"),
    (BASE + "cones:\n  - [1, 2, purple]\n", 4, "cones[0][2]", "unknown colour"),
    (BASE + "cones:\n  - [1, 2]\n", 4, "cones[0]", "[x, y, colour]"),
    (BASE + "cones:\n  - [1, x, red]\n", 4, "cones[0][1]", "expected a number"),
    (BASE + "cones:\n  - [1, .inf, red]\n", 4, "cones[0][1]", "finite"),
    (BASE + "cones:\n  - [.nan, 1, red]\n", 4, "cones[0][0]", "finite"),
    (BASE + "cones: 5\n", 3, "cones", "expected a list"),
    ("start: [0, 0]\ngoal: [1, 1, 0]\n", 1, "start", "[x, y, yaw_deg]"),
    ("start: [0, 0, true]\ngoal: [1, 1, 0]\n", 1, "start[2]", "expected a number"),
    ("start: \"0, 0, TurtleBot4Directions.UP\"\ngoal: [1, 1, 0]\n", 1, "start", "unknown direction"),
    ("start: \"0, zero, TurtleBot4Directions.NORTH\"\ngoal: [1, 1, 0]\n", 1, "start", "not a number"),
    ("goal: [1, 1, 0]\n", 1, "start", "missing"),
    (BASE + "time_limit: -5\n", 3, "time_limit", "> 0"),
    (BASE + "time_limit: fast\n", 3, "time_limit", "expected a number"),
    (BASE + "seed: 1.5\n", 3, "seed", "integer"),
    (BASE + "seed: -1\n", 3, "seed", ">= 0"),
    (BASE + "kidnaps:\n  - {at: 5, to: [1, 1, 0], lift_s: -1}\n", 4, "kidnaps[0].lift_s", ">= 0"),
    (BASE + "kidnaps:\n  - {at: -5, to: [1, 1, 0]}\n", 4, "kidnaps[0].at", ">= 0"),
    (BASE + "kidnaps:\n  - {at: 5}\n", 4, "kidnaps[0].to", "missing"),
    (BASE + "kidnaps:\n  - {at: 5, to: [1, 1, 0], sensed: maybe}\n", 4, "kidnaps[0].sensed", "true or false"),
    (BASE + "kidnaps:\n  - {at: 5, to: [1, 1, 0], when: 3}\n", 4, "kidnaps[0].when", "unknown key"),
    (BASE + "obstacles:\n  - {circle: [1, 1, 0.2], path: [[2, 2]], speed: -0.3}\n", 4,
     "obstacles[0].speed", ">= 0"),
    (BASE + "obstacles:\n  - {circle: [1, 1, 0.2], path: [[2, 2]]}\n", 4, "obstacles[0].speed", "needs 'speed'"),
    (BASE + "obstacles:\n  - {circle: [1, 1, -0.2]}\n", 4, "obstacles[0].circle[2]", "> 0"),
    (BASE + "obstacles:\n  - {box: [2, 0, 1, 1]}\n", 4, "obstacles[0].box", "xmin < xmax"),
    (BASE + "obstacles:\n  - {box: [0, 0, 1, 1], circle: [1, 1, 1]}\n", 4, "obstacles[0]", "exactly one"),
    (BASE + "obstacles:\n  - {triangle: [0, 0, 1]}\n", 4, "obstacles[0].triangle", "unknown key"),
    (BASE + "obstacles:\n  - {circle: [1, 1, 0.2], path: [[2, 2, 3]], speed: 1}\n", 4,
     "obstacles[0].path[0]", "[x, y]"),
    (BASE + "map: nowhere.yaml\n", 3, "map", "not found"),
    (BASE + "map: 3\n", 3, "map", "expected a string"),
    (BASE + "seed: 1\nseed: 2\n", 4, "seed", "duplicate"),
]


@pytest.mark.parametrize("text,line,key,words", ERRORS, ids=[e[2] + ":" + e[3] for e in ERRORS])
def test_errors_name_file_line_key(tmp_path, text, line, key, words):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert isinstance(err, ValueError)
    msg = err.one_line()
    assert "\n" not in msg
    assert msg.startswith(f"{path}:{line}: field '{key}':"), msg
    assert words in msg
    assert (err.file, err.line, err.field) == (str(path), line, key)


@pytest.mark.parametrize("text,words", [
    ("start: [0, 0, 0\n", "invalid YAML"),
    ("", "empty scenario"),
    ("- 1\n- 2\n", "expected a mapping"),
])
def test_malformed_files(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError, match="invalid YAML|empty|mapping") as info:
        load_scenario(path)
    assert words in info.value.one_line() and str(path) in info.value.one_line()


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.yaml")


def test_yaml_roundtrip_absolute_map_and_seed(mapdir, tmp_path):
    s = load_scenario(write(mapdir, FULL))
    s.seed = 42  # as --seed would set it
    text = scenario_to_yaml(s)
    other = tmp_path / "elsewhere"
    other.mkdir()
    back = load_scenario(write(other, text, "scenario.yaml"))
    assert back.map_path == s.map_path and back.map_path.is_absolute()
    assert back.seed == 42
    assert back.cones == s.cones and back.obstacles == s.obstacles
    assert back.time_limit == s.time_limit
    for a, b in [(back.start, s.start), (back.goal, s.goal)] + [(x.to, y.to) for x, y in zip(back.kidnaps, s.kidnaps)]:
        assert (a.x, a.y) == (b.x, b.y) and a.yaw == pytest.approx(b.yaw, abs=1e-9)
    assert [(k.at, k.sensed, k.lift_s) for k in back.kidnaps] == [(k.at, k.sensed, k.lift_s) for k in s.kidnaps]
    assert scenario_to_yaml(back) == text  # stable


def test_yaml_bundled_map_is_written_absolute():
    s = Scenario(start=Pose2D(0, 0), goal=Pose2D(1, 0))
    text = scenario_to_yaml(s)
    assert f'map: "{bundled_map_path()}"' in text and bundled_map_path().is_absolute()
    assert "map:" not in scenario_to_yaml(s, map_abs=False)


def test_default_scenario_loads():
    from mission.scenario import default_scenario
    s = default_scenario()
    assert s.map_path is None or s.map_path.is_file()
    assert len(s.cones) >= 5 and any(o.moving for o in s.obstacles) and any(not o.moving for o in s.obstacles)
    assert [k.sensed for k in s.kidnaps] == [True]

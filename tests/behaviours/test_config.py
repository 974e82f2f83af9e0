"""Mission config: YAML and the seed's path_config.txt; every bad input names file, line, field."""
from __future__ import annotations

import math

import pytest

from behaviours.config import ConfigError, load_config, load_path_config


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_seed_path_config_is_read_unchanged(tmp_path):
    path = write(tmp_path, "path_config.txt",
                 "-19.5, 0.0, TurtleBot4Directions.NORTH\n11.8, -9.81, TurtleBot4Directions.SOUTH_EAST\n")
    start, goal = load_path_config(path)
    assert (start.x, start.y, start.yaw) == (-19.5, 0.0, 0.0)
    assert (goal.x, goal.y) == (11.8, -9.81)
    assert goal.yaw == pytest.approx(math.radians(225) - 2 * math.pi) or goal.yaw == pytest.approx(math.radians(225))


@pytest.mark.parametrize("name,deg", [("NORTH", 0), ("NORTH_WEST", 45), ("WEST", 90), ("SOUTH_WEST", 135),
                                      ("SOUTH", 180), ("SOUTH_EAST", 225), ("EAST", 270), ("NORTH_EAST", 315)])
def test_turtlebot4_directions(tmp_path, name, deg):
    path = write(tmp_path, "p.txt", f"0, 0, TurtleBot4Directions.{name}\n1, 1, TurtleBot4Directions.NORTH\n")
    start, _ = load_path_config(path)
    assert math.degrees(start.yaw) == pytest.approx(deg)


@pytest.mark.parametrize("text,line,fragment", [
    ("1, 2\n3, 4, TurtleBot4Directions.NORTH\n", 1, "3 fields"),
    ("1, 2, TurtleBot4Directions.UP\n3, 4, TurtleBot4Directions.NORTH\n", 1, "unknown direction 'UP'"),
    ("1, nan, TurtleBot4Directions.NORTH\n3, 4, TurtleBot4Directions.NORTH\n", 1, "finite"),
    ("1, 2, TurtleBot4Directions.NORTH\nx, 4, TurtleBot4Directions.NORTH\n", 2, "expected a number"),
])
def test_path_config_errors_name_file_and_line(tmp_path, text, line, fragment):
    path = write(tmp_path, "path_config.txt", text)
    with pytest.raises(ConfigError) as err:
        load_path_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}:{line}:")
    assert fragment in message
    assert "\n" not in message


def test_path_config_needs_two_poses(tmp_path):
    with pytest.raises(ConfigError, match="expected 2 pose lines"):
        load_path_config(write(tmp_path, "p.txt", "1, 2, TurtleBot4Directions.NORTH\n"))


def test_yaml_config_defaults_and_overrides(tmp_path):
    path = write(tmp_path, "mission.yaml", "start: [1, 2, 90]\ngoal: '11.8, -9.81, TurtleBot4Directions.NORTH'\n"
                 "waypoints:\n  min_observations: 3\nview_around:\n  angles_deg: [-20, 40, -20]\n"
                 "sides:\n  blue: left\n")
    cfg = load_config(path)
    assert cfg.start.yaw == pytest.approx(math.pi / 2)
    assert cfg.goal.x == 11.8
    assert cfg.waypoints.min_observations == 3
    assert cfg.waypoints.observation_max_age_s == 15.0  # seed default kept
    assert cfg.view_around.angles_deg == (-20.0, 40.0, -20.0)
    assert cfg.sides["blue"].value == "left"


@pytest.mark.parametrize("text,line,fld,fragment", [
    ("start: [0, 0, 0]\ngoal: [1, 1, 0]\nspeed: 3\n", 3, "speed", "unknown key"),
    ("start: [0, 0, 0]\ngoal: [1, 1, 0]\nwaypoints:\n  min_obs: 2\n", 4, "waypoints.min_obs", "unknown key"),
    ("start: [0, 0, 0]\ngoal: [1, 1, 0]\nrelocalize:\n  settle_s: -1.0\n", 4, "relocalize.settle_s", "negative"),
    ("start: [0, 0, 0]\ngoal: [1, .inf, 0]\n", 2, "goal[1]", "finite"),
    ("start: [0, 0]\ngoal: [1, 1, 0]\n", 1, "start", "expected [x, y, yaw_deg]"),
    ("start: [0, 0, 0]\ngoal: [1, 1, 0]\nview_around:\n  enabled: 1\n", 4, "view_around.enabled", "true or false"),
    ("start: [0, 0, 0]\ngoal: [1, 1, 0]\nsides:\n  purple: left\n", 4, "sides.purple", "unknown colour"),
    ("map: m.yaml\nstart: [0, 0, 0]\ngoal: [1, 1, 0]\ncones:\n  - [1, 0, red]\n", 4, "cones",
     "looks like a scenario file"),
])
def test_yaml_errors_name_file_line_and_field(tmp_path, text, line, fld, fragment):
    path = write(tmp_path, "mission.yaml", text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}:{line}: field '{fld}':"), message
    assert fragment in message


def test_missing_file_and_missing_goal(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="field 'goal': missing"):
        load_config(write(tmp_path, "m.yaml", "start: [0, 0, 0]\n"))


def test_invalid_yaml_names_the_line(tmp_path):
    path = write(tmp_path, "m.yaml", "start: [0, 0, 0]\ngoal: [1, 1\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value).startswith(f"{path}:")

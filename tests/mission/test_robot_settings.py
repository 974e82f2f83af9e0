"""The robot runs what the simulator tested: its shipped mission settings (ros/params/) hold
the values the bench runs with, apart from the mission's own start and goal."""
from __future__ import annotations

import dataclasses

import yaml

from behaviours.config import MissionConfig, config_to_dict, load_config
from mission.sim.params import NavParams
from tests.conftest import ROOT


def _differences(a, b, prefix=""):
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for key in sorted(set(a) | set(b)) for d in _differences(a.get(key), b.get(key), f"{prefix}.{key}")]
    return [] if a == b else [f"{prefix}: robot {a!r}, simulator {b!r}"]


def test_robot_mission_config_is_the_simulators_apart_from_start_and_goal():
    robot = load_config(ROOT / "ros/params/mission_config.yaml")
    sim = MissionConfig(start=robot.start, goal=robot.goal)
    assert _differences(config_to_dict(robot), config_to_dict(sim)) == []


def test_the_comparison_sees_a_difference():
    sim = MissionConfig()
    other = dataclasses.replace(sim, waypoints=dataclasses.replace(sim.waypoints, goal_beyond_gate_m=0.35))
    assert _differences(config_to_dict(other), config_to_dict(sim)) == [
        ".waypoints.goal_beyond_gate_m: robot 0.35, simulator 0.55"]


def test_robot_door_margin_is_the_simulators():
    from mission.ros.constraints import ConstraintParams
    from mission.ros.parameters import DEFAULT_PARAMETERS

    params = yaml.safe_load((ROOT / "ros/params/mission.yaml").read_text(encoding="utf-8"))
    node = next(iter(params.values()))["ros__parameters"]
    assert node["door_margin_m"] == DEFAULT_PARAMETERS["door_margin_m"] == ConstraintParams().door_margin_m \
        == NavParams().door_margin_m

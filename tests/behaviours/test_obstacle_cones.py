"""Cones with no side rule (green): seen by the camera only, they become obstacles for the planner
and the manoeuvres (behaviours.gather.GatherObstacleCones), never targets."""
from __future__ import annotations

import math

import numpy as np
import pytest

from behaviours import blackboard
from behaviours.gather import GatherObstacleCones, TrackGates
from behaviours.robot import PoseEstimate
from mission.scenario import Scenario
from mission.sim.run import RunOptions, run_scenario
from perception.detection import Detection
from perception.manager import PerceptionManager
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.scripted_robot import ScriptedRobot
from tests.sim.worlds import backend, quiet_params, scenario
from tests.support import context, set_bb, tick_behaviour


def _read(key):
    import py_trees
    return py_trees.blackboard.Blackboard.get(f"{blackboard.NAMESPACE}/{key}")


def _setup(events=None):
    robot = ScriptedRobot()
    ctx = context(robot, events=events)
    set_bb(pose=PoseEstimate(Pose2D(0.0, 0.0, 0.0)))
    return robot, GatherObstacleCones(ctx), TrackGates(ctx)


def test_a_green_cone_seen_twice_is_an_obstacle_for_the_planner_and_never_a_target():
    events: list = []
    robot, gather, share = _setup(events)
    robot.see_cone(3.0, 0.1)
    tick_behaviour(gather, robot)
    assert _read("obstacle_cones") == ()           # one sighting: not yet (min_observations 2)
    robot.see_cone(3.04, 0.12)
    tick_behaviour(gather, robot)
    (cone,) = _read("obstacle_cones")
    assert cone.colour == "green" and cone.x == pytest.approx(3.02) and cone.y == pytest.approx(0.11)
    assert [e["type"] for e in events].count("obstacle_cone") == 1
    tick_behaviour(share, robot)
    assert cone in robot.constraints[-1].cones     # the planner's obstacles
    assert _read("gate_tracks") == ()               # no gate track, no target
    # a sighting 1 m away is another cone
    robot.see_cone(4.0, 0.1)
    robot.see_cone(4.0, 0.1)
    tick_behaviour(gather, robot)
    assert len(_read("obstacle_cones")) == 2


def test_sightings_under_an_untrusted_pose_are_dropped_and_a_kidnap_clears_the_cones():
    robot, gather, _ = _setup()
    robot.see_cone(3.0, 0.0)
    robot.see_cone(3.0, 0.0)
    tick_behaviour(gather, robot)
    assert len(_read("obstacle_cones")) == 1
    set_bb(observation_clear_request=robot.t)       # a kidnap
    set_bb(lost=True)
    robot.see_cone(5.0, 0.0)
    robot.see_cone(5.0, 0.0)
    tick_behaviour(gather, robot)
    assert _read("obstacle_cones") == ()            # cleared, and the new ones were placed with a lost pose
    set_bb(lost=False)
    robot.see_cone(5.0, 0.0, stamp=robot.t - 0.05)  # stamped while still lost
    tick_behaviour(gather, robot)
    robot.see_cone(5.0, 0.0)
    robot.see_cone(5.0, 0.0)
    tick_behaviour(gather, robot)
    (cone,) = _read("obstacle_cones")
    assert cone.x == pytest.approx(5.0)


def test_perception_reports_green_cones_as_obstacles_not_gates():
    mgr = PerceptionManager(processing_time_s=0.0)
    boxes = [(150.0, 200.0, 170.0, 240.0), (230.0, 200.0, 250.0, 240.0)]
    dets = [Detection(boxes[0], "green", depth_m=2.0), Detection(boxes[1], "unknown", depth_m=2.0)]
    res = mgr.process_detections(dets, stamp=1.0, now=1.0, base_pose=Pose2D(5.0, 0.0, 0.0))
    assert res is not None and res.gates == [] and res.observations == []
    (obs,) = res.obstacles                          # green, not the unknown one
    assert obs.cone.colour == "green" and obs.stamp == 1.0
    assert obs.cone.x == pytest.approx(5.0 + 1.9, abs=0.1) and obs.cone.y > 0.0   # left of the robot
    assert obs.distance == pytest.approx(math.hypot(obs.cone.x - 5.0, obs.cone.y), abs=0.1)


def test_the_simulated_camera_delivers_green_cones_through_the_port():
    sc = scenario(cones=[(4.0, 3.0, "green")])
    b = backend(sc=sc, params=quiet_params(camera_enabled=True))
    cones, gates = [], []
    while b.time < 1.0:
        b.step()
        cones += b.take_cone_observations()
        gates += b.take_gate_observations()
    assert cones and gates == []
    assert all(np.hypot(o.cone.x - 4.0, o.cone.y - 3.0) < 0.25 for o in cones)
    assert b.take_cone_observations() == []


def test_the_robot_goes_round_a_green_cone_on_its_way(tmp_path):
    """A green cone on the straight way along the bundled map's north corridor (the lidar does
    not see it): reached without contact."""
    sc = Scenario(start=Pose2D(8.0, 13.0, 0.0), goal=Pose2D(13.0, 13.0, 0.0),
                  cones=[Cone(10.8, 13.0, "green")], time_limit=60.0, seed=3)
    summary = run_scenario(sc, RunOptions(out_dir=tmp_path / "run", quiet=True, mcap=False))
    assert summary["collisions"] == 0 and summary["success"], summary["reason"]

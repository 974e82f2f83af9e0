"""Waypoint fusion (the seed's policy) and target selection."""
from __future__ import annotations

import math

import pytest
from py_trees.common import Status

from behaviours.fusion import SelectWaypoint, fuse_observations, pending_observations
from behaviours import blackboard
from behaviours.blackboard import FinishedTarget
from behaviours.config import WaypointConfig
from planning.geometry import Point2D
from tests.scripted_robot import ScriptedRobot
from tests.support import config, context, set_bb, tick_behaviour

SEED = config(waypoints={"fusion": "seed"})  # these tests are about the seed's fusion


def obs(robot, x, y, **kw):
    return robot.see_gate(x, y, **kw)


def test_outliers_beyond_2_m_of_the_mean_are_dropped():
    robot = ScriptedRobot()
    observations = [obs(robot, 3.0, 0.0), obs(robot, 3.2, 0.0), obs(robot, 3.1, 0.2), obs(robot, 9.0, 0.0)]
    point, direction, count, single = fuse_observations(observations, WaypointConfig())
    assert count == 3
    assert point.x == pytest.approx(3.1) and point.y == pytest.approx(0.2 / 3)
    assert direction == pytest.approx(0.0)
    assert not single


def test_direction_is_a_circular_mean():
    robot = ScriptedRobot()
    observations = [obs(robot, 3.0, 0.0, direction=math.pi - 0.1), obs(robot, 3.0, 0.0, direction=-math.pi + 0.1)]
    _, direction, _, _ = fuse_observations(observations, WaypointConfig())
    assert abs(abs(direction) - math.pi) < 1e-9


def test_pending_excludes_reversed_and_finished():
    robot = ScriptedRobot()
    observations = [obs(robot, 3.0, 0.0), obs(robot, 6.0, 0.0, reversed_=True), obs(robot, 9.0, 0.0)]
    finished = [FinishedTarget(0, Point2D(9.3, 0.0), "reached", 1.0)]
    pending = pending_observations(observations, finished, WaypointConfig())
    assert [o.target.x for o in pending] == [3.0]


def test_select_needs_two_observations_then_keeps_the_target_id():
    robot = ScriptedRobot()
    ctx = context(robot, SEED)
    select = SelectWaypoint(ctx)
    set_bb(observations=(obs(robot, 3.0, 0.0),))
    assert tick_behaviour(select, robot) == Status.FAILURE
    set_bb(observations=(obs(robot, 3.0, 0.0), obs(robot, 3.2, 0.0)))
    assert tick_behaviour(select, robot) == Status.SUCCESS
    first = blackboard.read("current_target")
    assert first.point.x == pytest.approx(3.1)
    set_bb(observations=(obs(robot, 3.0, 0.0), obs(robot, 3.2, 0.0), obs(robot, 3.4, 0.0)))
    tick_behaviour(select, robot)
    assert blackboard.read("current_target").target_id == first.target_id


def test_select_keeps_the_current_gate_when_the_next_one_appears():
    robot = ScriptedRobot()
    ctx = context(robot, SEED)
    select = SelectWaypoint(ctx)
    set_bb(observations=(obs(robot, 3.0, 0.0), obs(robot, 3.0, 0.0)))
    tick_behaviour(select, robot)
    first = blackboard.read("current_target")
    set_bb(observations=(obs(robot, 3.0, 0.0), obs(robot, 3.0, 0.0)) + tuple(obs(robot, 7.0, 0.0) for _ in range(5)))
    tick_behaviour(select, robot)
    assert blackboard.read("current_target") == first


def test_select_clears_a_finished_target():
    robot = ScriptedRobot()
    ctx = context(robot, SEED)
    select = SelectWaypoint(ctx)
    set_bb(observations=(obs(robot, 3.0, 0.0), obs(robot, 3.0, 0.0)))
    tick_behaviour(select, robot)
    target = blackboard.read("current_target")
    set_bb(finished_targets=(FinishedTarget(target.target_id, target.point, "reached", 2.0),))
    assert tick_behaviour(select, robot) == Status.FAILURE
    assert blackboard.read("current_target") is None

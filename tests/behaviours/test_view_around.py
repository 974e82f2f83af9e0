"""view around: the seed's angle sequence, rate and acceleration limits, once per finished target."""
from __future__ import annotations

import math

import pytest
from py_trees.common import Status

from behaviours.view_around import ViewAround, turn_rate
from behaviours import blackboard
from behaviours.blackboard import FinishedTarget
from behaviours.robot import PoseEstimate
from planning.geometry import Point2D, Pose2D
from tests.scripted_robot import ScriptedRobot
from tests.support import context, set_bb


def test_turn_rate_respects_limits_and_slows_down():
    assert turn_rate(1.0, 0.0, 0.1, 0.6, 3.2) == pytest.approx(0.32)  # acceleration-limited
    assert turn_rate(1.0, 0.6, 0.1, 0.6, 3.2) == pytest.approx(0.6)  # rate-limited
    assert turn_rate(-1.0, 0.0, 0.1, 0.6, 3.2) == pytest.approx(-0.32)
    assert abs(turn_rate(0.01, 0.6, 0.1, 0.6, 3.2)) < 0.6  # close to the heading: slower


def test_sequence_right_left_back_and_done_for_the_finished_target():
    robot = ScriptedRobot(pose=Pose2D(0.0, 0.0, 1.0))
    ctx = context(robot)
    set_bb(finished_targets=(FinishedTarget(7, Point2D(1, 0), "reached", 0.0),))
    node = ViewAround(ctx)
    yaws, status = [], Status.RUNNING
    for _ in range(300):
        robot.advance(0.1)
        set_bb(pose=PoseEstimate(robot.pose, 1.0, True, robot.t))
        node.tick_once()
        status = node.status
        yaws.append(robot.pose.yaw)
        if status != Status.RUNNING:
            break
    assert status == Status.SUCCESS
    assert min(yaws) == pytest.approx(1.0 - math.radians(15), abs=math.radians(3))
    assert max(yaws) == pytest.approx(1.0 + math.radians(15), abs=math.radians(3))
    assert robot.pose.yaw == pytest.approx(1.0, abs=math.radians(2.5))
    assert all(abs(w) <= 0.6 + 1e-9 for _, _, w in robot.commands)
    assert all(v == 0.0 for _, v, _ in robot.commands), "turns in place"
    assert blackboard.read("view_around_done_for") == 7
    assert robot.last_command() == (0.0, 0.0)

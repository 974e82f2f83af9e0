"""clear local costmap under its clock-aware timeout: success, failure, no answer, exception."""
from __future__ import annotations

import pytest
from py_trees.common import Status
from py_trees.decorators import FailureIsSuccess

from behaviours.costmap import ClearLocalCostmap
from behaviours.timeout import ClockTimeout
from tests.scripted_robot import ScriptedRobot
from tests.support import context, tick_behaviour


def bounded(robot, events):
    ctx = context(robot, events=events)
    inner = ClearLocalCostmap(ctx)
    return inner, FailureIsSuccess("go on", ClockTimeout("timeout", inner, ctx.config.costmap.clear_timeout_s,
                                                         robot.now))


def test_success():
    robot, events = ScriptedRobot(), []
    inner, node = bounded(robot, events)
    assert tick_behaviour(node, robot) == Status.SUCCESS
    assert inner.status == Status.SUCCESS
    assert len(robot.clear_calls) == 1


@pytest.mark.parametrize("mode", ["fail", "raise"])
def test_failure_is_logged_and_the_mission_goes_on(mode):
    robot, events = ScriptedRobot(service_mode=mode), []
    inner, node = bounded(robot, events)
    assert tick_behaviour(node, robot) == Status.SUCCESS
    assert inner.status == Status.FAILURE
    assert [e["type"] for e in events] == ["service_failed"]


def test_no_answer_times_out_on_the_backend_clock():
    robot, events = ScriptedRobot(service_mode="hang"), []
    inner, node = bounded(robot, events)
    assert tick_behaviour(node, robot, dt=0.5) == Status.RUNNING
    assert tick_behaviour(node, robot, dt=0.5, n=2) == Status.RUNNING
    assert tick_behaviour(node, robot, dt=0.5, n=2) == Status.SUCCESS  # 2.0 s passed: timeout, go on
    assert inner.status == Status.INVALID
    assert [e["type"] for e in events] == ["service_timeout"]

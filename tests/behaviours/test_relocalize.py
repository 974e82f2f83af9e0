"""relocalize: request, the seed's circle (or a turn where there is no room), pause, verdict."""
from __future__ import annotations

import math

import pytest
from py_trees.common import Status

from behaviours.relocalize import Relocalize
from behaviours import blackboard
from tests.scripted_robot import ScriptedRobot
from tests.support import config, context, set_bb, tick_behaviour

CIRCLE_S = 2 * math.pi * 0.2 / 0.2


def make(robot, events=None, **reloc):
    ctx = context(robot, config(relocalize=reloc) if reloc else None, events)
    return Relocalize(ctx)


def run(node, robot, lost_fn=lambda t: False, seconds=40.0, dt=0.1):
    statuses = []
    for _ in range(int(seconds / dt)):
        set_bb(lost=lost_fn(robot.t), clearance_m=robot.clearance)
        statuses.append(tick_behaviour(node, robot, dt=dt))
        if statuses[-1] != Status.RUNNING:
            break
    return statuses


def test_circle_where_there_is_room_then_success():
    robot, events = ScriptedRobot(clearance=2.0), []
    node = make(robot, events)
    statuses = run(node, robot)
    assert statuses[-1] == Status.SUCCESS
    drives = {(round(v, 3), round(w, 3)) for _, v, w in robot.commands if (v, w) != (0.0, 0.0)}
    assert drives == {(0.2, 1.0)}, "circle radius 0.2 m at 0.2 m/s"
    # a full circle brings the robot back near its start
    assert math.hypot(robot.pose.x, robot.pose.y) < 0.05
    assert robot.t == pytest.approx(CIRCLE_S * (1 + 1 / 3), abs=0.35)
    assert blackboard.read("relocalization_done") == pytest.approx(robot.t, abs=0.11)
    assert len(robot.reloc_calls) == 1 and robot.reloc_calls[0][1] is None


def test_turn_in_place_without_room():
    robot = ScriptedRobot(clearance=0.4)
    node = make(robot)
    run(node, robot)
    drives = {(v, w) for _, v, w in robot.commands if (v, w) != (0.0, 0.0)}
    assert all(v == 0.0 and w > 0 for v, w in drives)
    assert math.hypot(robot.pose.x, robot.pose.y) == 0.0


def test_retries_then_succeeds_when_health_comes_back():
    robot, events = ScriptedRobot(), []
    node = make(robot, events)
    statuses = run(node, robot, lost_fn=lambda t: t < 10.0)
    assert statuses[-1] == Status.SUCCESS
    assert len(robot.reloc_calls) == 2
    assert [e for e in events if e["type"] == "relocalized"][0]["attempts"] == 2


def test_gives_up_after_max_attempts():
    robot, events = ScriptedRobot(), []
    node = make(robot, events, max_attempts=2)
    statuses = run(node, robot, lost_fn=lambda t: True, seconds=30.0)
    assert statuses[-1] == Status.RUNNING, "holds still; the tree ends the mission"
    assert blackboard.read("relocalization_failed") is True
    assert robot.last_command() == (0.0, 0.0)
    assert len(robot.reloc_calls) == 2


def test_unanswered_request_is_bounded_and_the_manoeuvre_still_runs():
    robot, events = ScriptedRobot(service_mode="hang"), []
    node = make(robot, events, request_timeout_s=1.0)
    statuses = run(node, robot)
    assert statuses[-1] == Status.SUCCESS
    assert any(e["type"] == "service_timeout" for e in events)


def test_preemption_stops_the_base():
    robot = ScriptedRobot()
    node = make(robot)
    run(node, robot, seconds=2.0)
    assert robot.last_command() != (0.0, 0.0)
    node.stop(Status.INVALID)
    assert robot.last_command() == (0.0, 0.0)

"""handle kidnap and the relocalization latch."""
from __future__ import annotations

from py_trees.common import Status

from behaviours.gather import GatherObservations, LatchRelocalization
from behaviours.kidnap import HandleKidnap
from behaviours import blackboard
from tests.scripted_robot import ScriptedRobot
from tests.support import context, set_bb, tick_behaviour


def test_lift_stops_requests_relocalization_and_queue_clear_and_keeps_running():
    robot = ScriptedRobot(t=5.0, lifted=True)
    robot.drive(0.2, 0.0)
    ctx = context(robot)
    set_bb(kidnapped=True)
    node = HandleKidnap(ctx)
    assert tick_behaviour(node, robot) == Status.RUNNING
    assert robot.last_command() == (0.0, 0.0)
    assert blackboard.read("relocalization_request") == robot.t
    assert blackboard.read("observation_clear_request") == robot.t
    assert tick_behaviour(node, robot, n=20) == Status.RUNNING, "holds while lifted"


def test_latch_follows_request_and_done_stamps():
    robot = ScriptedRobot()
    ctx = context(robot)
    latch = LatchRelocalization(ctx)
    tick_behaviour(latch, robot)
    assert blackboard.read("relocalization_needed") is False
    set_bb(relocalization_request=3.0)
    tick_behaviour(latch, robot)
    assert blackboard.read("relocalization_needed") is True
    set_bb(relocalization_done=4.0)
    tick_behaviour(latch, robot)
    assert blackboard.read("relocalization_needed") is False
    set_bb(relocalization_request=5.0)  # kidnapped again
    tick_behaviour(latch, robot)
    assert blackboard.read("relocalization_needed") is True


def test_queue_owner_carries_out_the_clear_request():
    robot = ScriptedRobot()
    ctx = context(robot)
    gather = GatherObservations(ctx)
    robot.see_gate(2.0, 0.0)
    tick_behaviour(gather, robot)
    assert len(blackboard.read("observations")) == 1
    set_bb(observation_clear_request=robot.t)
    robot.advance(0.1)
    robot.see_gate(2.0, 0.0)  # seen after the request: kept
    tick_behaviour(gather, robot)
    obs = blackboard.read("observations")
    assert len(obs) == 1 and obs[0].stamp > blackboard.read("observation_clear_request")


def test_queue_keeps_at_most_queue_size_newest():
    robot = ScriptedRobot()
    ctx = context(robot)
    gather = GatherObservations(ctx)
    for i in range(15):
        robot.see_gate(2.0 + i, 0.0)
    tick_behaviour(gather, robot)
    obs = blackboard.read("observations")
    assert len(obs) == ctx.config.waypoints.queue_size
    assert obs[-1].target.x == 16.0

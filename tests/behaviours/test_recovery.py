"""The recovery round's steps: rule-aware back-up room, back up / spin / wait succeeding,
failing, timing out on the backend clock and preempted (by a kidnap: the branch is stopped),
through the backend's manoeuvres and through drive() without them."""
from __future__ import annotations

import math

import pytest
from py_trees.common import Status

from behaviours import blackboard
from behaviours.conditions import IsRecoveryNeeded
from behaviours.recovery import BackUpIfClear, EndRecoveryRound, SpinInPlace, WaitForWay, backup_room
from behaviours.robot import PoseEstimate
from behaviours.timeout import ClockTimeout
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.scripted_robot import DriveOnlyRobot, ScriptedRobot
from tests.support import config, context, set_bb, tick_behaviour

EAST = Pose2D(0.0, 0.0, 0.0)


def track_pose(robot) -> None:
    set_bb(pose=PoseEstimate(robot.pose, 1.0, True, robot.t))


def run(node, robot, seconds: float, dt: float = 0.1) -> Status:
    for _ in range(int(round(seconds / dt))):
        robot.advance(dt)
        track_pose(robot)
        node.tick_once()
        if node.status != Status.RUNNING:
            break
    return node.status


# -- the rule ---------------------------------------------------------------------------
def test_backup_room_stops_short_of_a_cone_behind():
    cone = Cone(-0.5, 0.3, "red")  # 0.5 m behind, 0.3 m to the side: backing 0.5 m passes it
    assert backup_room(EAST, 0.30, [cone]) == pytest.approx(0.30)
    assert backup_room(EAST, 1.0, [cone], margin_m=0.15) == pytest.approx(0.35)


def test_backup_room_ignores_cones_ahead_beside_and_far_to_the_side():
    cones = [Cone(1.0, 0.0, "red"), Cone(0.2, 0.8, "yellow"), Cone(-0.3, 1.8, "red")]
    assert backup_room(EAST, 0.30, cones) == pytest.approx(0.30)


def test_backup_room_is_zero_inside_a_gate_it_would_back_out_of():
    gate = [Cone(-0.1, 0.6, "red"), Cone(-0.1, -0.6, "yellow")]  # just passed: 0.1 m behind
    assert backup_room(EAST, 0.30, gate) == 0.0


def test_backup_room_follows_the_heading():
    north = Pose2D(0.0, 0.0, math.pi / 2)
    assert backup_room(north, 0.3, [Cone(0.0, -0.3, "red")]) == pytest.approx(0.15)
    assert backup_room(north, 0.3, [Cone(-0.3, 0.2, "red")]) == pytest.approx(0.3)


# -- back up ------------------------------------------------------------------------------
def backup_node(robot, **recovery):
    ctx = context(robot, config(recovery=recovery) if recovery else None)
    track_pose(robot)
    return BackUpIfClear(ctx)


def test_backup_succeeds_through_the_backend_manoeuvre():
    robot = ScriptedRobot()
    node = backup_node(robot)
    assert run(node, robot, 5.0) == Status.SUCCESS
    assert robot.manoeuvres[0][0] == "back_up"
    assert robot.manoeuvres[0][1][:2] == (pytest.approx(0.30), pytest.approx(0.15))
    assert robot.pose.x == pytest.approx(-0.30, abs=1e-6)


def test_backup_is_cut_short_by_a_known_cone_and_skipped_without_room():
    robot = ScriptedRobot()
    node = backup_node(robot)
    set_bb(known_cones=(Cone(-0.35, 0.2, "red"),))
    assert run(node, robot, 5.0) == Status.SUCCESS
    assert robot.manoeuvres[0][1][0] == pytest.approx(0.20)
    events = []
    robot2 = ScriptedRobot()
    ctx = context(robot2, events=events)
    track_pose(robot2)
    set_bb(known_cones=(Cone(-0.1, 0.2, "red"),))
    node2 = BackUpIfClear(ctx)
    assert tick_behaviour(node2, robot2) == Status.FAILURE
    assert robot2.manoeuvres == [] and robot2.pose == EAST, "never moves past a cone"
    assert [e["type"] for e in events] == ["recovery_backup_skipped"]


def test_backup_fails_when_the_backend_stops_it_for_a_collision():
    robot = ScriptedRobot(manoeuvre_mode="fail")
    node = backup_node(robot)
    assert tick_behaviour(node, robot) == Status.FAILURE


def test_backup_raising_backend_fails_the_step_not_the_mission():
    robot = ScriptedRobot(manoeuvre_mode="raise")
    node = backup_node(robot)
    assert tick_behaviour(node, robot) == Status.FAILURE


def test_backup_times_out_on_the_backend_clock_and_stops():
    robot = ScriptedRobot(manoeuvre_mode="hang")
    ctx = context(robot)
    track_pose(robot)
    inner = BackUpIfClear(ctx)
    node = ClockTimeout("t", inner, 2.0, robot.now)
    assert tick_behaviour(node, robot, dt=0.5, n=3) == Status.RUNNING
    assert tick_behaviour(node, robot, dt=0.5, n=2) == Status.FAILURE
    assert robot.manoeuvres[0][2].status.name == "FAILED", "the hanging manoeuvre is ended by stop()"
    assert robot.last_command() == (0.0, 0.0)


def test_backup_preempted_stops_the_manoeuvre():
    robot = ScriptedRobot()
    node = backup_node(robot)
    tick_behaviour(node, robot)
    call = robot.manoeuvres[0][2]
    node.stop(Status.INVALID)  # a kidnap: the guard invalidates the recovery branch
    assert call.status.name == "FAILED"
    assert robot.last_command() == (0.0, 0.0)


def test_backup_without_manoeuvres_drives_closed_loop_within_the_scan_clearance():
    robot = DriveOnlyRobot(clearance=3.0)
    set_bb()
    node = backup_node(robot)
    set_bb(clearance_m=3.0)
    assert run(node, robot, 5.0) == Status.SUCCESS
    assert robot.pose.x == pytest.approx(-0.30, abs=0.03)
    assert robot.last_command() == (0.0, 0.0)
    robot2 = DriveOnlyRobot(clearance=0.3)
    node2 = backup_node(robot2)
    set_bb(clearance_m=0.3)  # something 0.3 m from the centre: no room
    assert tick_behaviour(node2, robot2) == Status.FAILURE


# -- spin ---------------------------------------------------------------------------------
def test_spin_succeeds_through_the_backend_and_by_drive():
    for robot in (ScriptedRobot(), DriveOnlyRobot()):
        ctx = context(robot)
        track_pose(robot)
        node = SpinInPlace(ctx)
        assert run(node, robot, 8.0) == Status.SUCCESS
        assert robot.pose.yaw == pytest.approx(math.pi / 2, abs=math.radians(3))
        assert robot.pose.x == 0.0 and robot.pose.y == 0.0, "in place"


def test_spin_failing_and_timing_out():
    robot = ScriptedRobot(manoeuvre_mode="fail")
    ctx = context(robot)
    track_pose(robot)
    assert tick_behaviour(SpinInPlace(ctx), robot) == Status.FAILURE
    robot = ScriptedRobot(manoeuvre_mode="hang")
    ctx = context(robot)
    track_pose(robot)
    node = ClockTimeout("t", SpinInPlace(ctx), 1.0, robot.now)
    assert tick_behaviour(node, robot, dt=0.5, n=3) == Status.FAILURE


# -- wait, the condition, the round's end ---------------------------------------------------
def test_wait_stands_still_for_wait_s_and_stops_when_preempted():
    robot = ScriptedRobot()
    node = WaitForWay(context(robot, config(recovery={"wait_s": 2.0})))
    assert tick_behaviour(node, robot, dt=0.5, n=4) == Status.RUNNING
    assert tick_behaviour(node, robot, dt=0.5) == Status.SUCCESS
    assert all(v == 0.0 and w == 0.0 for _, v, w in robot.commands)
    node2 = WaitForWay(context(robot))
    tick_behaviour(node2, robot)
    node2.stop(Status.INVALID)
    assert node2.status == Status.INVALID


def test_recovery_needed_after_a_failure_until_the_round_ends_or_a_kidnap_supersedes_it():
    robot = ScriptedRobot()
    ctx = context(robot)
    needed, end = IsRecoveryNeeded(ctx), EndRecoveryRound(ctx)
    assert tick_behaviour(needed, robot) == Status.FAILURE
    set_bb(final_goal_failed_at=robot.t)
    assert tick_behaviour(needed, robot) == Status.SUCCESS
    assert tick_behaviour(end, robot) == Status.SUCCESS
    assert blackboard.read("recovery_rounds") == 1
    assert tick_behaviour(needed, robot) == Status.FAILURE
    set_bb(waypoint_failed_at=robot.t + 1.0)
    assert tick_behaviour(needed, robot) == Status.SUCCESS
    set_bb(relocalization_request=robot.t + 2.0)
    assert tick_behaviour(needed, robot) == Status.FAILURE, "a kidnap since: the failure is stale"


def test_recovery_disabled_never_runs():
    robot = ScriptedRobot()
    needed = IsRecoveryNeeded(context(robot, config(recovery={"enabled": False})))
    set_bb(final_goal_failed_at=1.0)
    assert tick_behaviour(needed, robot) == Status.FAILURE

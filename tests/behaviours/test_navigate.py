"""navigate to waypoint / final goal: outcomes, progress timeout on the backend clock, preemption."""
from __future__ import annotations

from py_trees.common import Status

from behaviours.fusion import goal_beyond
from behaviours.navigate import NavigateToFinalGoal, NavigateToWaypoint
from behaviours import blackboard
from behaviours.blackboard import Target
from behaviours.robot import GoalStatus
from planning.geometry import Point2D
from tests.scripted_robot import ScriptedRobot
from tests.support import GOAL, config, context, set_bb, tick_behaviour

NO_RECOVERY = config(recovery={"enabled": False})


def target(x=3.0, y=0.0, tid=0):
    return Target(tid, Point2D(x, y), 0.0, goal_beyond(Point2D(x, y), 0.0, 0.35), 2)


def waypoint_node(robot, cfg=None):
    ctx = context(robot, cfg)
    set_bb(current_target=target())
    return NavigateToWaypoint(ctx)


def test_success_records_reached():
    robot = ScriptedRobot()
    node = waypoint_node(robot)
    assert tick_behaviour(node, robot) == Status.RUNNING
    robot.finish_active(GoalStatus.SUCCEEDED)
    assert tick_behaviour(node, robot) == Status.SUCCESS
    assert [f.outcome for f in blackboard.read("finished_targets")] == ["reached"]


def test_nav2_failure_records_failed_without_recovery():
    robot = ScriptedRobot()
    node = waypoint_node(robot, NO_RECOVERY)
    tick_behaviour(node, robot)
    robot.finish_active(GoalStatus.FAILED)
    assert tick_behaviour(node, robot) == Status.FAILURE
    assert [f.outcome for f in blackboard.read("finished_targets")] == ["failed"]


def test_nav2_failure_asks_for_recovery_rounds_then_gives_the_target_up():
    robot = ScriptedRobot()
    node = waypoint_node(robot)  # recovery.waypoint_rounds: 2
    for round_ in (1, 2):
        tick_behaviour(node, robot)
        robot.finish_active(GoalStatus.FAILED)
        assert tick_behaviour(node, robot) == Status.RUNNING, "waits for the recovery branch"
        assert blackboard.read("waypoint_failed_at") == robot.t
        assert blackboard.read("finished_targets") == ()
        assert tick_behaviour(node, robot) == Status.RUNNING, "no new goal until retried"
        assert robot.active_goal() is None
        node.stop(Status.INVALID)  # the recovery branch preempts; then the branch retries
    tick_behaviour(node, robot)
    assert len(robot.goals) == 3, "two retries of the same target"
    robot.finish_active(GoalStatus.FAILED)
    assert tick_behaviour(node, robot) == Status.FAILURE
    assert [f.outcome for f in blackboard.read("finished_targets")] == ["failed"]


def test_canceled_waypoint_goal_asks_for_no_recovery():
    robot = ScriptedRobot()
    node = waypoint_node(robot)
    tick_behaviour(node, robot)
    robot.finish_active(GoalStatus.CANCELED)
    assert tick_behaviour(node, robot) == Status.FAILURE
    assert blackboard.read("waypoint_failed_at") == float("-inf")


def test_no_progress_timeout_counts_backend_time_from_the_last_progress():
    robot = ScriptedRobot()
    node = waypoint_node(robot, NO_RECOVERY)
    tick_behaviour(node, robot)
    goal = robot.active_goal()
    goal.distance_remaining = 3.0
    assert tick_behaviour(node, robot, dt=1.0, n=10) == Status.RUNNING
    goal.distance_remaining = 2.5  # progress seen at t = 11.1 s restarts the count
    assert tick_behaviour(node, robot, dt=1.0, n=15) == Status.RUNNING  # t = 25.1: 14 s without progress
    assert tick_behaviour(node, robot, dt=1.0, n=1) == Status.FAILURE  # t = 26.1: 15 s
    assert goal.status is GoalStatus.CANCELED


def test_preemption_cancels_the_goal():
    robot = ScriptedRobot()
    node = waypoint_node(robot)
    tick_behaviour(node, robot)
    goal = robot.active_goal()
    node.stop(Status.INVALID)
    assert goal.status is GoalStatus.CANCELED
    assert robot.canceled == [goal.goal_id]


def test_final_goal_success_and_retries_without_recovery():
    robot = ScriptedRobot()
    ctx = context(robot, NO_RECOVERY)
    set_bb(goal=GOAL)
    node = NavigateToFinalGoal(ctx)
    tick_behaviour(node, robot)
    assert robot.active_goal().goal == GOAL
    robot.finish_active(GoalStatus.FAILED)
    assert tick_behaviour(node, robot) == Status.RUNNING
    assert len(robot.goals) == 2, "re-sent after a failure"
    robot.finish_active(GoalStatus.SUCCEEDED)
    assert tick_behaviour(node, robot) == Status.SUCCESS
    assert blackboard.read("final_goal_failed") is False


def test_final_goal_failure_asks_for_recovery_and_gives_up_after_max_rounds_without_progress():
    robot = ScriptedRobot()
    ctx = context(robot, config(recovery={"max_rounds": 2}))
    set_bb(goal=GOAL)
    node = NavigateToFinalGoal(ctx)
    for round_ in (1, 2):
        tick_behaviour(node, robot)
        robot.finish_active(GoalStatus.FAILED)
        assert tick_behaviour(node, robot) == Status.RUNNING
        assert blackboard.read("final_goal_failed_at") == robot.t
        node.stop(Status.INVALID)  # preempted by the recovery branch
    tick_behaviour(node, robot)
    robot.finish_active(GoalStatus.FAILED)
    assert tick_behaviour(node, robot) == Status.FAILURE
    assert blackboard.read("final_goal_failed") is True


def test_final_goal_attempt_with_progress_resets_the_rounds():
    robot = ScriptedRobot()
    ctx = context(robot, config(recovery={"max_rounds": 1}))
    set_bb(goal=GOAL)
    node = NavigateToFinalGoal(ctx)
    for _ in range(3):
        tick_behaviour(node, robot)
        goal = robot.active_goal()
        goal.distance_remaining = 10.0
        tick_behaviour(node, robot)
        goal.distance_remaining = 8.5  # 1.5 m of progress in this attempt
        tick_behaviour(node, robot)
        robot.finish_active(GoalStatus.FAILED)
        assert tick_behaviour(node, robot) == Status.RUNNING, "progress: another round"
        node.stop(Status.INVALID)
    assert blackboard.read("final_goal_failed") is False

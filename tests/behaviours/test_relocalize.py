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


def test_turn_in_place_next_to_a_known_cone_though_the_scan_shows_room():
    from behaviours.robot import PoseEstimate
    from planning.geometry import Pose2D
    from planning.rules import Cone

    robot = ScriptedRobot(clearance=2.0)  # cones are below the lidar: room by the scan
    node = make(robot)
    set_bb(pose=PoseEstimate(Pose2D(0.0, 0.0, 0.0), health=0.2, localized=False),
           known_cones=(Cone(1.2, 0.6, "red"),))
    run(node, robot)
    drives = {(v, w) for _, v, w in robot.commands if (v, w) != (0.0, 0.0)}
    assert drives and all(v == 0.0 and w > 0 for v, w in drives), "a circle would pass the cone"
    assert math.hypot(robot.pose.x, robot.pose.y) == 0.0
    # the same cone farther than cone_clear_m: the circle
    robot = ScriptedRobot(clearance=2.0)
    node = make(robot)
    set_bb(pose=PoseEstimate(Pose2D(0.0, 0.0, 0.0), health=0.2, localized=False),
           known_cones=(Cone(2.5, 0.6, "red"),))
    run(node, robot)
    assert {(round(v, 3), round(w, 3)) for _, v, w in robot.commands if (v, w) != (0.0, 0.0)} == {(0.2, 1.0)}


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


# -- which re-initialisation (local first with a trusted prior, global otherwise) ------------

from behaviours.robot import PoseEstimate  # noqa: E402
from planning.geometry import Pose2D  # noqa: E402

PRIOR = Pose2D(2.0, 1.0, 0.5)


def run_with_pose(node, robot, lost_fn, health_fn, pose_fn=lambda t: PRIOR, seconds=60.0, dt=0.1, **bb):
    statuses = []
    set_bb(pose=PoseEstimate(pose_fn(robot.t), health_fn(robot.t), not lost_fn(robot.t), robot.t), **bb)
    for _ in range(int(seconds / dt)):
        set_bb(lost=lost_fn(robot.t), clearance_m=robot.clearance,
               pose=PoseEstimate(pose_fn(robot.t), health_fn(robot.t), not lost_fn(robot.t), robot.t))
        statuses.append(tick_behaviour(node, robot, dt=dt))
        if statuses[-1] != Status.RUNNING:
            break
    return statuses


def test_a_loss_without_a_sensed_kidnap_relocalizes_around_the_last_estimate_first():
    robot, events = ScriptedRobot(), []
    node = make(robot, events)
    statuses = run_with_pose(node, robot, lost_fn=lambda t: t < 3.0, health_fn=lambda t: 0.45 if t < 3.0 else 0.9)
    assert statuses[-1] == Status.SUCCESS
    assert len(robot.reloc_calls) == 1
    _, around, std = robot.reloc_calls[0]
    assert around == PRIOR and std == (1.0, 0.8)
    start = next(e for e in events if e["type"] == "relocalize_start")
    assert start["why"] == "health" and start["prior"] == [2.0, 1.0, 0.5]


def test_a_local_attempt_that_stays_unhealthy_goes_global_early():
    robot, events = ScriptedRobot(), []
    node = make(robot, events, local_check_s=4.0)
    statuses = run_with_pose(node, robot, lost_fn=lambda t: t < 12.0, health_fn=lambda t: 0.1 if t < 12.0 else 0.9)
    assert statuses[-1] == Status.SUCCESS
    kinds = [e["kind"] for e in events if e["type"] == "relocalize_manoeuvre"]
    assert kinds[:2] == ["local", "global"]
    failed = next(e for e in events if e["type"] == "relocalize_local_failed")
    assert failed["t"] < CIRCLE_S  # well before the manoeuvre would have ended
    assert robot.reloc_calls[1][1] is None


def test_a_healthy_current_estimate_near_the_prior_is_retried_not_thrown_away():
    robot, events = ScriptedRobot(), []
    node = make(robot, events)
    moved = Pose2D(2.4, 1.1, 0.45)
    # the first attempt never settles (the backend keeps saying lost) but health is good
    statuses = run_with_pose(node, robot, lost_fn=lambda t: t < 20.0, health_fn=lambda t: 0.7,
                             pose_fn=lambda t: PRIOR if t < 1.0 else moved)
    assert statuses[-1] == Status.SUCCESS
    assert [c[1] for c in robot.reloc_calls[:2]] == [PRIOR, moved]
    assert robot.reloc_calls[1][2] == (0.3, 0.3)


@pytest.mark.parametrize("why,extra", [("sensed kidnap", {"kidnap_sensed": True}),
                                       ("recheck", {"relocalization_done": -5.0})])
def test_a_sensed_kidnap_or_a_contradicted_relocalization_goes_global(why, extra):
    robot, events = ScriptedRobot(), []
    robot.t = 0.0
    node = make(robot, events)
    statuses = run_with_pose(node, robot, lost_fn=lambda t: t < 3.0, health_fn=lambda t: 0.9, **extra)
    assert statuses[-1] == Status.SUCCESS
    assert robot.reloc_calls[0][1] is None
    assert next(e for e in events if e["type"] == "relocalize_start")["why"] == why


def test_relocalizing_is_bounded_in_time():
    robot, events = ScriptedRobot(), []
    node = make(robot, events, time_limit_s=20.0, max_attempts=50)
    statuses = run(node, robot, lost_fn=lambda t: True, seconds=40.0)
    assert statuses[-1] == Status.RUNNING and blackboard.read("relocalization_failed") is True
    lost = next(e for e in events if e["type"] == "localization_lost")
    assert lost["t"] == pytest.approx(20.0, abs=0.2)


# -- the leg: a global attempt after a failed one drives a few metres of new view -------------

from planning.rules import Cone  # noqa: E402
from tests.scripted_robot import DriveOnlyRobot  # noqa: E402


def free_at(best_k: int, best_m: float, other_m: float = 0.6, n: int = 16) -> tuple:
    return tuple(best_m if k == best_k else other_m for k in range(n))


def run_legs(node, robot, seconds=60.0, dt=0.1, cones=()):
    """Lost all along after a sensed kidnap (every attempt global); the estimate is the truth."""
    statuses = []
    for _ in range(int(seconds / dt)):
        set_bb(lost=True, clearance_m=robot.clearance, free_m=robot.free, kidnap_sensed=True,
               known_cones=tuple(cones), pose=PoseEstimate(robot.pose, 0.2, False, robot.t))
        statuses.append(tick_behaviour(node, robot, dt=dt))
        if statuses[-1] != Status.RUNNING:
            break
    return statuses


def legs(robot):
    return [(name, args) for name, args, _ in robot.manoeuvres]


def test_a_second_global_attempt_drives_a_leg_along_the_freest_heading():
    robot, events = ScriptedRobot(clearance=2.0, free=free_at(4, 8.0)), []  # k = 4: 90 deg, left
    node = make(robot, events, max_attempts=2, time_limit_s=200.0)
    statuses = run_legs(node, robot)
    assert statuses[-1] == Status.RUNNING and blackboard.read("relocalization_failed") is True
    modes = [e["mode"] for e in events if e["type"] == "relocalize_manoeuvre"]
    assert modes == ["circle", "leg"], "the first attempt circles, the next one drives a leg"
    (spin, spin_args), (drive, drive_args) = legs(robot)
    assert spin == "spin" and spin_args[0] == pytest.approx(math.pi / 2)
    assert drive == "drive_on_heading" and drive_args[:2] == (pytest.approx(3.0), pytest.approx(0.2))
    # the robot went 3 m to its left (the scripted base integrates the manoeuvres)
    assert robot.pose.y == pytest.approx(3.0, abs=0.1) and abs(robot.pose.x) < 0.1


def test_the_leg_ends_short_of_the_scans_hits_and_of_a_cone_it_would_pass():
    # 2.4 m free ahead: 2.4 - 0.175 (radius) - 0.4 (wall margin) = 1.825 m
    robot = ScriptedRobot(clearance=2.0, free=free_at(0, 2.4))
    node = make(robot, max_attempts=2, time_limit_s=200.0, cone_clear_m=0.0)
    run_legs(node, robot)
    drive = [args for name, args in legs(robot) if name == "drive_on_heading"]
    assert drive[0][0] == pytest.approx(1.825)
    # a cone 2.0 m ahead of where the leg starts and 1 m aside would be passed: stop 0.3 m before it
    robot = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0))
    node = make(robot, max_attempts=2, time_limit_s=200.0, cone_clear_m=0.0)
    run_legs(node, robot, cones=[Cone(2.0, 1.0, "red")])
    drive = [args for name, args in legs(robot) if name == "drive_on_heading"]
    assert drive[0][0] == pytest.approx(1.7, abs=0.02)


def test_no_leg_without_room_or_without_a_behavior_server():
    robot, events = ScriptedRobot(clearance=2.0, free=free_at(0, 1.2)), []  # 0.625 m of room
    node = make(robot, events, max_attempts=2, time_limit_s=200.0)
    run_legs(node, robot)
    assert [e["mode"] for e in events if e["type"] == "relocalize_manoeuvre"] == ["circle", "circle"]
    assert legs(robot) == []
    robot, events = DriveOnlyRobot(clearance=2.0, free=free_at(0, 8.0)), []
    node = make(robot, events, max_attempts=2, time_limit_s=200.0)
    run_legs(node, robot)
    assert [e["mode"] for e in events if e["type"] == "relocalize_manoeuvre"] == ["circle", "circle"]


def test_after_a_leg_the_next_one_goes_on_rather_than_back():
    free = tuple(6.0 if k == 8 else 2.5 if k == 0 else 0.6 for k in range(16))  # behind 6 m, ahead 2.5 m
    robot, events = ScriptedRobot(clearance=2.0, free=free), []
    node = make(robot, events, max_attempts=3, time_limit_s=200.0)
    run_legs(node, robot, seconds=90.0)
    turns = [abs(args[0]) for name, args in legs(robot) if name == "spin"]
    drives = [name for name, _ in legs(robot) if name == "drive_on_heading"]
    assert turns == [pytest.approx(math.pi)], "first leg: the freest (behind); second: straight on, no turn"
    assert len(drives) == 2


def test_a_leg_that_the_behavior_server_stops_ends_the_manoeuvre_and_the_attempt_goes_on():
    robot, events = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0), manoeuvre_mode="fail"), []
    node = make(robot, events, max_attempts=2, time_limit_s=200.0)
    statuses = run_legs(node, robot)
    assert blackboard.read("relocalization_failed") is True and statuses[-1] == Status.RUNNING
    stopped = [e for e in events if e["type"] == "relocalize_leg_stopped"]
    assert stopped and stopped[0]["step"] == "drive"


def test_preempting_a_leg_ends_the_running_manoeuvre():
    robot = ScriptedRobot(clearance=2.0, free=free_at(4, 8.0))
    node = make(robot, max_attempts=3, time_limit_s=200.0)
    run_legs(node, robot, seconds=CIRCLE_S * 4 / 3 + 4.0)  # into the second attempt's leg
    running = [call for _, _, call in robot.manoeuvres if not call.done]
    assert running, "a leg manoeuvre is under way"
    node.stop(Status.INVALID)
    assert all(call.done for _, _, call in robot.manoeuvres)
    assert robot.last_command() == (0.0, 0.0)


def _sighting_ahead(x: float, stamp: float):
    from perception.observation import ConeSighting, GateObservation
    from planning.geometry import Point2D

    left, right = ConeSighting(x, 0.6, "red"), ConeSighting(x, 0.6, "yellow", virtual=True)
    return GateObservation(stamp, Point2D(x, 0.0), 0.0, left, right, distance=x)


def test_a_cone_the_camera_sees_shortens_the_leg_and_one_seen_while_driving_stops_it():
    # a pending observation of a red cone 2.5 m ahead: the leg is planned to stop 0.3 m before it
    robot = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0))
    node = make(robot, max_attempts=2, time_limit_s=200.0, cone_clear_m=0.0)
    statuses = []
    for _ in range(600):
        set_bb(lost=True, clearance_m=2.0, free_m=robot.free, kidnap_sensed=True,
               observations=(_sighting_ahead(2.5, 0.0),), pose=PoseEstimate(robot.pose, 0.2, False, robot.t))
        statuses.append(tick_behaviour(node, robot))
        if statuses[-1] != Status.RUNNING:
            break
    drive = [args for name, args in legs(robot) if name == "drive_on_heading"]
    assert drive[0][0] == pytest.approx(2.2, abs=0.02)
    # nothing seen when the leg is planned; a cone turns up ahead (1.2 m) while it drives: it stops
    robot, events = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0)), []
    node = make(robot, events, max_attempts=2, time_limit_s=200.0, cone_clear_m=0.0)
    seen = ()
    for _ in range(600):
        driving = any(name == "drive_on_heading" and not call.done for name, _, call in robot.manoeuvres)
        if driving and not seen and robot.pose.x > 0.5:
            seen = (_sighting_ahead(robot.pose.x + 1.2, robot.t),)
        set_bb(lost=True, clearance_m=2.0, free_m=robot.free, kidnap_sensed=True, observations=seen,
               pose=PoseEstimate(robot.pose, 0.2, False, robot.t))
        if tick_behaviour(node, robot) != Status.RUNNING:
            break
    stopped = [e for e in events if e["type"] == "relocalize_leg_stopped"]
    assert stopped and stopped[0]["error"] == "a cone ahead"
    assert 0.5 < robot.pose.x < 1.0, "stopped at once, well before the cone"


def test_the_leg_ends_once_localization_has_been_back_for_settle_s():
    robot, events = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0)), []
    node = make(robot, events, max_attempts=3, time_limit_s=200.0, cone_clear_m=0.0)
    back_at = None
    statuses = []
    for _ in range(900):
        driving = any(name == "drive_on_heading" and not call.done for name, _, call in robot.manoeuvres)
        if driving and back_at is None and robot.pose.x > 0.4:
            back_at = robot.t  # the filter converges 0.4 m into the leg
        lost = back_at is None
        set_bb(lost=lost, clearance_m=2.0, free_m=robot.free, kidnap_sensed=True,
               pose=PoseEstimate(robot.pose, 0.2 if lost else 0.9, not lost, robot.t))
        statuses.append(tick_behaviour(node, robot))
        if statuses[-1] != Status.RUNNING:
            break
    assert statuses[-1] == Status.SUCCESS
    stopped = [e for e in events if e["type"] == "relocalize_leg_stopped"]
    assert stopped and stopped[0]["error"] == "localized"
    assert stopped[0]["t"] == pytest.approx(back_at + 1.0, abs=0.15), "after settle_s (1 s) of good health"
    assert robot.pose.x == pytest.approx(0.4 + 0.2, abs=0.05), "0.2 m further at 0.2 m/s, not the whole 3 m"


def test_gather_scan_writes_free_distances_only_while_a_relocalization_is_needed():
    from behaviours.gather import GatherScan

    robot = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0))
    node = GatherScan(context(robot))
    tick_behaviour(node, robot)
    assert blackboard.read("free_m") == () and blackboard.read("clearance_m") == 2.0
    set_bb(relocalization_needed=True)
    tick_behaviour(node, robot)
    assert blackboard.read("free_m") == free_at(0, 8.0)


# -- back to where the relocalization began once legs moved the robot off it ---------------

from behaviours.navigate import ReturnToLanding  # noqa: E402
from behaviours.robot import GoalStatus  # noqa: E402
from localization.se2 import between  # noqa: E402

#: the odom frame in the map: odometry reads differently from the map pose, as on a robot
MAP_FROM_ODOM = Pose2D(5.0, -2.0, 0.7)


def localized_after(robot, node, converge_x, events):
    """Lost until the leg has taken the robot ``converge_x`` along +x; the estimate carries
    the odometry (the true pose seen from MAP_FROM_ODOM)."""
    back_at, statuses = None, []
    for _ in range(900):
        driving = any(name == "drive_on_heading" and not call.done for name, _, call in robot.manoeuvres)
        if driving and back_at is None and robot.pose.x > converge_x:
            back_at = robot.t
        lost = back_at is None
        set_bb(lost=lost, clearance_m=2.0, free_m=robot.free, kidnap_sensed=True,
               pose=PoseEstimate(robot.pose, 0.2 if lost else 0.9, not lost, robot.t,
                                 odom=between(MAP_FROM_ODOM, robot.pose)))
        statuses.append(tick_behaviour(node, robot))
        if statuses[-1] != Status.RUNNING:
            break
    return statuses


def test_legs_that_moved_the_robot_leave_where_the_relocalization_began_as_return_pose():
    robot, events = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0)), []
    robot.pose = Pose2D(1.0, 2.0, 0.0)   # the landing pose
    node = make(robot, events, max_attempts=3, time_limit_s=200.0, cone_clear_m=0.0)
    statuses = localized_after(robot, node, 2.5, events)
    assert statuses[-1] == Status.SUCCESS and robot.pose.x > 2.5
    t, back = blackboard.read("return_pose")
    assert t == blackboard.read("relocalization_done")
    assert (back.x, back.y) == (pytest.approx(1.0, abs=0.02), pytest.approx(2.0, abs=0.02))
    assert back.yaw == pytest.approx(0.0, abs=1e-6)
    assert [e["type"] for e in events].count("return_pose") == 1


def test_no_return_pose_after_a_short_leg_or_without_odometry():
    robot = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0))
    node = make(robot, max_attempts=3, time_limit_s=200.0, cone_clear_m=0.0)
    assert localized_after(robot, node, 0.4, [])[-1] == Status.SUCCESS   # 0.6 m: within return_min_m
    assert blackboard.read("return_pose") is None
    robot = ScriptedRobot(clearance=2.0, free=free_at(0, 8.0))
    node = make(robot, max_attempts=3, time_limit_s=200.0, cone_clear_m=0.0)
    assert run_legs(node, robot, seconds=30.0)[-1] == Status.RUNNING       # estimates without odometry
    set_bb(lost=False)
    assert blackboard.read("return_pose") is None


def test_return_to_landing_drives_back_and_ends_on_the_goals_result():
    robot, events = ScriptedRobot(), []
    node = ReturnToLanding(context(robot, events=events))
    landing = Pose2D(1.0, 2.0, 0.5)
    set_bb(return_pose=(5.0, landing), relocalization_done=5.0)
    assert tick_behaviour(node, robot) == Status.RUNNING
    record = robot.active_goal()
    assert record is not None and record.goal == landing
    robot.finish_active(GoalStatus.SUCCEEDED)
    assert tick_behaviour(node, robot) == Status.SUCCESS
    assert events[-1]["type"] == "returned_to_landing"
    # a failed goal: the mission goes on from here
    set_bb(return_pose=(6.0, landing), relocalization_done=6.0)
    assert tick_behaviour(node, robot) == Status.RUNNING
    robot.finish_active(GoalStatus.FAILED)
    assert tick_behaviour(node, robot) == Status.SUCCESS
    assert events[-1]["type"] == "return_to_landing_failed"
    # a pose of an older relocalization, or none: nothing to do
    set_bb(relocalization_done=7.0)
    n_goals = len(robot.goals)
    assert tick_behaviour(node, robot) == Status.SUCCESS and len(robot.goals) == n_goals
    set_bb(return_pose=None)
    assert tick_behaviour(node, robot) == Status.SUCCESS


def test_return_to_landing_preempted_cancels_its_goal():
    robot = ScriptedRobot()
    node = ReturnToLanding(context(robot))
    set_bb(return_pose=(5.0, Pose2D(1.0, 2.0, 0.0)), relocalization_done=5.0)
    assert tick_behaviour(node, robot) == Status.RUNNING
    goal_id = node.goal_id
    node.stop(Status.INVALID)
    assert goal_id in robot.canceled


class BlockedAhead(ScriptedRobot):
    """The behavior server stops every drive at once: something is coming the other way."""

    def drive_on_heading(self, distance_m, speed_m_s=0.1, time_allowance_s=10.0):
        from behaviours.robot import ServiceCall
        call = ServiceCall("drive_on_heading", self.t)
        self.manoeuvres.append(("drive_on_heading", (distance_m, speed_m_s, time_allowance_s), call))
        call.fail("collision ahead")
        return call


def test_a_leg_stopped_for_a_collision_ahead_backs_off_passing_no_cone():
    robot, events = BlockedAhead(clearance=2.0, free=free_at(0, 8.0)), []
    node = make(robot, events, max_attempts=2, time_limit_s=200.0)
    run_legs(node, robot, seconds=CIRCLE_S * 4 / 3 + 6.0)
    backs = [args for name, args in legs(robot) if name == "back_up"]
    assert backs and backs[0][0] == pytest.approx(0.4) and backs[0][1] == pytest.approx(0.15)
    assert robot.pose.x == pytest.approx(-0.4, abs=0.05), "backed off 0.4 m"
    assert any(e["type"] == "relocalize_back_off" for e in events)
    # a known cone behind: the back-off stops 0.3 m before passing it (SPEC 1: reversing passes)
    robot = BlockedAhead(clearance=2.0, free=free_at(0, 8.0))
    node = make(robot, max_attempts=2, time_limit_s=200.0)
    run_legs(node, robot, seconds=CIRCLE_S * 4 / 3 + 6.0, cones=[Cone(-0.5, 0.6, "red")])
    backs = [args for name, args in legs(robot) if name == "back_up"]
    assert backs and backs[0][0] == pytest.approx(0.2, abs=0.02)
    robot = BlockedAhead(clearance=2.0, free=free_at(0, 8.0))
    node = make(robot, max_attempts=2, time_limit_s=200.0)
    run_legs(node, robot, seconds=CIRCLE_S * 4 / 3 + 6.0, cones=[Cone(-0.2, 0.6, "red")])
    assert [name for name, _ in legs(robot)].count("back_up") == 0, "no room: no back-off"


def test_after_a_back_off_the_next_leg_goes_another_way():
    free = tuple(8.0 if k == 0 else (6.0 if k == 8 else 0.6) for k in range(16))
    robot, events = BlockedAhead(clearance=2.0, free=free), []
    node = make(robot, events, max_attempts=3, time_limit_s=200.0)
    run_legs(node, robot, seconds=60.0)
    turns = [e["turn_rad"] for e in events if e["type"] == "relocalize_manoeuvre" and e["mode"] == "leg"]
    assert len(turns) == 2 and turns[0] == pytest.approx(0.0)
    assert abs(turns[1]) == pytest.approx(math.pi, abs=1e-3), "not again into what stopped the first leg"


def _gather_and_relocalize(robot, **reloc):
    from behaviours.gather import GatherObservations

    ctx = context(robot, config(relocalize=reloc) if reloc else None)
    return GatherObservations(ctx), Relocalize(ctx)


def test_a_false_silent_kidnap_in_a_gate_turns_in_place_though_the_gate_was_forgotten():
    """The robot stands in a gate it was about to pass (cones 0.7 m left and right) when a
    silent kidnap is (wrongly) suspected: the request empties the observation queue and the
    gate's track, and the global re-initialisation throws the estimate elsewhere. The cones seen
    just before are still beside the robot (odometry): a circle would pass one on its wrong side
    (it did, in a sim-ros run), so it turns in place."""
    from behaviours.robot import PoseEstimate
    from planning.geometry import Pose2D

    robot = ScriptedRobot(clearance=2.0)  # cones are below the lidar: room by the scan
    gather, node = _gather_and_relocalize(robot)
    here = Pose2D(0.0, 0.0, 0.0)
    set_bb(pose=PoseEstimate(here, 1.0, True, 0.0, odom=here))
    robot.see_gate(0.0, 0.0, direction=0.0, width=1.4)
    tick_behaviour(gather, robot)
    assert len(blackboard.read("observations")) == 1
    assert {(c.colour, c.x, c.y) for c in blackboard.read("recent_cones")} == {("red", 0.0, 0.7),
                                                                                ("yellow", 0.0, -0.7)}
    set_bb(observation_clear_request=robot.t)  # HandleKidnap: a silent kidnap suspected
    tick_behaviour(gather, robot, n=3)
    assert blackboard.read("observations") == () and len(blackboard.read("recent_cones")) == 2
    # re-initialised far away: the map position means nothing, the odometry still does
    set_bb(pose=PoseEstimate(Pose2D(12.0, 4.0, 2.0), 0.2, False, robot.t, odom=here))
    run(node, robot)
    drives = {(v, w) for _, v, w in robot.commands if (v, w) != (0.0, 0.0)}
    assert drives and all(v == 0.0 and w > 0 for v, w in drives), "a circle would pass a cone"
    assert math.hypot(robot.pose.x, robot.pose.y) == 0.0


def test_recent_cones_expire_and_a_lift_forgets_them_then_the_circle():
    from behaviours.robot import PoseEstimate
    from planning.geometry import Pose2D

    for case in ("expired", "lifted"):
        robot = ScriptedRobot(clearance=2.0)
        gather, node = _gather_and_relocalize(robot, recent_cones_s=5.0)
        here = Pose2D(0.0, 0.0, 0.0)
        set_bb(pose=PoseEstimate(here, 1.0, True, 0.0, odom=here))
        robot.see_gate(0.0, 0.0, direction=0.0, width=1.4)
        tick_behaviour(gather, robot)
        assert len(blackboard.read("recent_cones")) == 2
        if case == "lifted":  # carried away: what was beside the robot is not any more
            set_bb(kidnapped=True)
            tick_behaviour(gather, robot)
            assert blackboard.read("recent_cones") == ()
            set_bb(kidnapped=False)
        else:
            robot.advance(5.5)
        set_bb(pose=PoseEstimate(here, 0.2, False, robot.t, odom=here))
        run(node, robot)
        drives = {(round(v, 3), round(w, 3)) for _, v, w in robot.commands if (v, w) != (0.0, 0.0)}
        assert drives == {(0.2, 1.0)}, case


def test_recent_cones_merge_a_cone_seen_again_and_need_odometry():
    from behaviours.robot import PoseEstimate
    from planning.geometry import Pose2D

    robot = ScriptedRobot(clearance=2.0)
    gather, _ = _gather_and_relocalize(robot)
    # map and odom differ: the cone lands in the odometry frame
    set_bb(pose=PoseEstimate(Pose2D(5.0, 0.0, math.pi / 2), 1.0, True, 0.0, odom=Pose2D(0.0, 0.0, 0.0)))
    robot.see_gate(5.0, 2.0, direction=math.pi / 2, width=1.0)  # 2 m ahead in the map
    tick_behaviour(gather, robot)
    robot.see_gate(5.05, 2.0, direction=math.pi / 2, width=1.0)
    tick_behaviour(gather, robot)
    cones = sorted((c.colour, round(c.x, 3), round(c.y, 3)) for c in blackboard.read("recent_cones"))
    assert cones == [("red", 2.0, 0.45), ("yellow", 2.0, -0.55)], "seen again: one cone each, the latest place"
    set_bb(pose=PoseEstimate(Pose2D(5.0, 0.0, 0.0), 1.0, True, robot.t))  # no odometry: nothing new kept
    robot.see_gate(9.0, 0.0)
    tick_behaviour(gather, robot)
    assert len(blackboard.read("recent_cones")) == 2

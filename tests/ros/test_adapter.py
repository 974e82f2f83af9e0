"""The ROS 2 adapter (mission/ros/adapter.py) against fake Nav2/AMCL/Create3 nodes, through real
rclpy and DDS on loopback (two contexts = two DDS participants)."""
from __future__ import annotations

import math
import time

import pytest

from tests.ros.support import require_ros

require_ros()

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from behaviours.robot import CallStatus, GoalStatus, Manoeuvres, PlanningConstraints, Robot  # noqa: E402
from mission.ros.adapter import RosRobot  # noqa: E402
from planning.geometry import Pose2D  # noqa: E402
from planning.rules import Cone, make_gate  # noqa: E402
from tests.ros.fakes import FakeNav2  # noqa: E402
from tests.ros.support import SpunContext, wait_until  # noqa: E402


class Stack:
    def __init__(self, fake_kwargs=None, overrides=None, sim_time=False):
        self.fake_ctx = SpunContext()
        self.fake = FakeNav2(self.fake_ctx.context, **(fake_kwargs or {}))
        self.fake_ctx.add(self.fake.node)
        self.fake_ctx.start()
        self.ctx = SpunContext()
        params = [Parameter("use_sim_time", value=True)] if sim_time else []
        node = rclpy.create_node("cone_mission", context=self.ctx.context, parameter_overrides=params)
        self.robot = RosRobot(node=node, parameter_overrides=overrides)
        self.ctx.add(node)
        self.ctx.start()

    def connected(self, timeout=20.0) -> bool:
        r = self.robot
        ok = wait_until(lambda: r.navigation.server_is_ready() and r._cmd_pub.get_subscription_count() > 0,
                        timeout)
        if not ok:  # say what was missing
            print("DISCOVERY", r.navigation.server_is_ready(), r._cmd_pub.get_subscription_count(),
                  r.node.get_node_names(), self.fake.node.get_node_names())
        return ok

    def close(self):
        self.robot.close()
        time.sleep(0.05)  # let a last cancel / zero command leave before the executors stop
        self.fake.stop()
        self.ctx.close()
        self.fake_ctx.close()
        if not (self.ctx.closed_cleanly and self.fake_ctx.closed_cleanly):
            print("UNCLEAN CLOSE", self.ctx.closed_cleanly, self.fake_ctx.closed_cleanly)


@pytest.fixture
def make_stack():
    stacks = []

    def make(**kw) -> Stack:
        s = Stack(**kw)
        stacks.append(s)
        return s

    yield make
    for s in stacks:
        s.close()


def test_adapter_implements_the_port(make_stack):
    s = make_stack()
    assert isinstance(s.robot, Robot)


def test_goal_sent_feedback_then_success(make_stack):
    s = make_stack()
    assert s.connected(), "adapter never discovered the fake Nav2"
    r, fake = s.robot, s.fake
    gid = r.navigate_to(Pose2D(1.5, -2.0, math.pi / 2))
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.ACTIVE)
    goal = fake.goals[-1]
    assert goal.pose.header.frame_id == "map"
    assert goal.pose.pose.position.x == pytest.approx(1.5)
    assert goal.pose.pose.position.y == pytest.approx(-2.0)
    q = goal.pose.pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(math.pi / 2)
    assert wait_until(lambda: r.goal_state(gid).distance_remaining == pytest.approx(3.0))
    fake.mode = "succeed"
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.SUCCEEDED)
    assert r.goal_state(999).status is GoalStatus.UNKNOWN


def test_abort_is_reported_failed(make_stack):
    s = make_stack()
    assert s.connected()
    r, fake = s.robot, s.fake
    gid = r.navigate_to(Pose2D(1.0, 0.0, 0.0))
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.ACTIVE)
    fake.mode = "abort"
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.FAILED)
    assert fake.outcomes == ["aborted"]


def test_cancel_reaches_the_server_and_zeroes_cmd_vel(make_stack):
    s = make_stack()
    assert s.connected()
    r, fake = s.robot, s.fake
    gid = r.navigate_to(Pose2D(1.0, 0.0, 0.0))
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.ACTIVE)
    r.cancel_goal(gid)
    assert r.goal_state(gid).status is GoalStatus.CANCELED  # at once, never waits
    assert wait_until(lambda: fake.outcomes == ["canceled"])
    assert fake.cancel_requests == 1
    assert wait_until(lambda: fake.cmd_vel and fake.cmd_vel[-1][:2] == (0.0, 0.0))
    r.cancel_goal(gid)  # a goal already done is left alone
    time.sleep(0.2)
    assert fake.cancel_requests == 1


def test_preempted_goal_result_is_ignored(make_stack):
    s = make_stack()
    assert s.connected()
    r, fake = s.robot, s.fake
    g1 = r.navigate_to(Pose2D(1.0, 0.0, 0.0))
    assert wait_until(lambda: r.goal_state(g1).status is GoalStatus.ACTIVE)
    g2 = r.navigate_to(Pose2D(2.0, 0.0, 0.0))
    assert g2 != g1
    assert r.goal_state(g1).status is GoalStatus.CANCELED
    assert wait_until(lambda: r.goal_state(g2).status is GoalStatus.ACTIVE)
    # the server aborted the preempted goal (Nav2 semantics): that result must not leak
    assert wait_until(lambda: "preempted" in fake.outcomes)
    time.sleep(0.2)
    assert r.goal_state(g1).status is GoalStatus.CANCELED
    assert r.goal_state(g2).status is GoalStatus.ACTIVE
    assert fake.cancel_requests == 0  # no explicit cancel: it would end the new goal in Nav2
    fake.mode = "succeed"
    assert wait_until(lambda: r.goal_state(g2).status is GoalStatus.SUCCEEDED)
    assert r.goal_state(g1).status is GoalStatus.CANCELED


def test_goal_without_server_fails_after_accept_timeout(make_stack):
    s = make_stack(overrides={"navigate_action": "no_such_server", "goal_accept_timeout_s": 0.5})
    r = s.robot
    gid = r.navigate_to(Pose2D(1.0, 0.0, 0.0))
    assert r.goal_state(gid).status is GoalStatus.PENDING
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.FAILED, 5.0)


def test_kidnap_status_is_reported(make_stack):
    s = make_stack()
    r, fake = s.robot, s.fake
    assert not r.kidnapped()
    # best effort, as the Create3 publishes it: a message sent before both sides matched may be
    # lost, so publish at a rate as the robot does
    assert wait_until(lambda: (fake.publish_kidnap(True), r.kidnapped())[1], period=0.05)
    assert wait_until(lambda: (fake.publish_kidnap(False), not r.kidnapped())[1], period=0.05)
    assert r.kidnap_msgs >= 2


def test_reinitialize_and_initialpose(make_stack):
    s = make_stack()
    assert s.connected()
    r, fake = s.robot, s.fake
    call = r.request_relocalization()
    assert call.name == "reinitialize_global_localization"
    assert wait_until(lambda: call.status is CallStatus.SUCCEEDED)
    assert fake.reinit_calls == 1
    call = r.request_relocalization(Pose2D(3.0, 4.0, math.pi), std_xy=0.4, std_yaw=0.3)
    assert wait_until(lambda: call.done)
    assert call.status is CallStatus.SUCCEEDED
    assert wait_until(lambda: len(fake.initialposes) == 1)
    msg = fake.initialposes[0]
    assert msg.header.frame_id == "map"
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == pytest.approx((3.0, 4.0))
    assert msg.pose.covariance[0] == pytest.approx(0.16)
    assert msg.pose.covariance[35] == pytest.approx(0.09)


def test_clear_costmap_success_absent_and_timeout(make_stack):
    s = make_stack(overrides={"service_timeout_s": 0.6})
    assert s.connected()
    r, fake = s.robot, s.fake
    assert wait_until(r._clear_cli.service_is_ready)
    ok = r.clear_local_costmap()
    assert wait_until(lambda: ok.done)
    assert ok.status is CallStatus.SUCCEEDED and fake.clear_calls == 1
    # a server that answers too late: failed by the adapter's own deadline, the late answer ignored
    fake.clear_delay_s = 1.5
    slow = r.clear_local_costmap()
    assert not slow.done
    assert wait_until(lambda: slow.done, 3.0)
    assert slow.status is CallStatus.FAILED and slow.error == "timeout"
    time.sleep(1.2)
    assert slow.status is CallStatus.FAILED


def test_clear_costmap_service_absent(make_stack):
    s = make_stack(fake_kwargs={"with_clear_service": False}, overrides={"service_timeout_s": 0.5})
    assert s.connected()
    call = s.robot.clear_local_costmap()
    assert call.status is CallStatus.PENDING  # returned at once
    assert wait_until(lambda: call.done, 3.0)
    assert call.status is CallStatus.FAILED and call.error == "not available"


def test_sim_time_clock_drives_now_and_timeouts(make_stack):
    s = make_stack(sim_time=True, fake_kwargs={"with_clear_service": False},
                   overrides={"service_timeout_s": 2.0})
    r, fake = s.robot, s.fake

    def clock_at(t: float) -> bool:  # /clock is best effort: publish until the adapter has it
        return wait_until(lambda: (fake.publish_clock(t), r.now() == pytest.approx(t))[1], period=0.05)

    assert clock_at(100.0)
    call = r.clear_local_costmap()
    assert call.started == pytest.approx(100.0)
    time.sleep(0.5)  # wall time passes, sim time does not: still pending
    assert call.status is CallStatus.PENDING
    assert clock_at(101.0)
    time.sleep(0.3)
    assert call.status is CallStatus.PENDING
    assert clock_at(102.5)  # past the 2 s deadline on the ROS clock
    assert wait_until(lambda: call.done)
    assert call.status is CallStatus.FAILED and call.error == "not available"


def test_drive_then_zero_on_close(make_stack):
    s = make_stack()
    assert s.connected()
    r, fake = s.robot, s.fake
    r.drive(0.2, -0.5)
    assert wait_until(lambda: fake.cmd_vel and fake.cmd_vel[-1][:2] == pytest.approx((0.2, -0.5)))
    assert fake.cmd_vel[-1][2] == "TwistStamped"  # into the velocity smoother, stamped (Jazzy TB4)
    assert fake.raw_cmd_vel == []  # never straight to the collision monitor's output
    r.close()
    assert wait_until(lambda: fake.cmd_vel[-1][:2] == (0.0, 0.0))
    n = len(fake.cmd_vel)
    r.drive(0.3, 0.0)  # after close: nothing more is sent
    time.sleep(0.2)
    assert len(fake.cmd_vel) == n


def test_drive_refused_while_goal_active(make_stack):
    s = make_stack()
    assert s.connected()
    r, fake = s.robot, s.fake
    gid = r.navigate_to(Pose2D(1.0, 0.0, 0.0))
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.ACTIVE)
    r.drive(0.2, 0.0)
    time.sleep(0.2)
    assert all(v == 0.0 for v, _, _ in fake.cmd_vel)
    assert r.drive_refused == 1


def test_plain_twist_selectable(make_stack):
    s = make_stack(fake_kwargs={"stamped_cmd_vel": False}, overrides={"cmd_vel_stamped": False})
    assert s.connected()
    s.robot.drive(0.1, 0.2)
    assert wait_until(lambda: bool(s.fake.cmd_vel))
    v, w, kind = s.fake.cmd_vel[-1]
    assert (v, w) == pytest.approx((0.1, 0.2)) and kind == "Twist"


def test_pose_from_tf_with_amcl_covariance(make_stack):
    s = make_stack()
    r, fake = s.robot, s.fake
    assert r.pose_estimate() is None
    assert wait_until(lambda: fake.tf_pub.get_subscription_count() > 0)
    t = 5.0
    fake.publish_tf("map", "odom", t, 1.0, 0.0, math.pi / 2)
    fake.publish_tf("odom", "base_link", t, 1.0, 0.0, 0.0)
    assert wait_until(lambda: r.pose_estimate() is not None)
    est = r.pose_estimate()
    assert (est.pose.x, est.pose.y, est.pose.yaw) == pytest.approx((1.0, 1.0, math.pi / 2))
    assert est.stamp == pytest.approx(5.0)
    assert est.health == 1.0 and est.localized  # no covariance yet: TF trusted
    assert (est.odom.x, est.odom.y, est.odom.yaw) == pytest.approx((1.0, 0.0, 0.0))  # odom -> base_link
    fake.publish_amcl(t, 1.0, 1.0, math.pi / 2, std_xy=0.4, std_yaw=0.05)
    assert wait_until(lambda: r.pose_estimate().health < 1.0)
    est = r.pose_estimate()
    assert est.health == pytest.approx(0.2) and not est.localized


def test_scan_clearance_from_robot_centre(make_stack):
    s = make_stack()
    r, fake = s.robot, s.fake
    assert wait_until(lambda: fake.tf_static_pub.get_subscription_count() > 0)
    fake.publish_tf("base_link", "rplidar_link", 0.0, -0.1, 0.0, math.pi / 2, static=True)
    ranges = [5.0] * 360
    ranges[180] = 1.0   # angle 0 of the lidar = +y of base_link (yawed +90 deg)
    ranges[10] = float("inf")
    ranges[20] = 0.05   # below range_min: invalid
    assert wait_until(lambda: fake.scan_pub.get_subscription_count() > 0)
    assert wait_until(lambda: r.lookup_transform("base_link", "rplidar_link") is not None)
    fake.publish_scan(ranges)
    assert wait_until(lambda: r.scan_summary() is not None)
    assert r.scan_summary().clearance == pytest.approx(math.hypot(0.1, 1.0), abs=1e-3)
    # free strips along 16 headings from base_link +x: the near hit lies 1.0 m along +y (0.1 m
    # aside), the others on a 5 m ring around the lidar, which sits 0.1 m off the centre along x
    free = r.scan_summary().free_distances()
    assert len(free) == 16 and free[4] == pytest.approx(1.0, abs=1e-3)
    assert free[0] + free[8] == pytest.approx(10.0, abs=0.02) and abs(free[0] - free[8]) == pytest.approx(0.2, abs=0.02)


def test_constraints_published_as_cloud(make_stack):
    s = make_stack(overrides={"constraints_rate_hz": 0.0})
    r, fake = s.robot, s.fake
    assert wait_until(lambda: r._cloud_pub.get_subscription_count() > 0)
    gate = make_gate(Cone(2.0, 0.5, "red"), Cone(2.0, -0.5, "yellow"))
    r.set_planning_constraints(PlanningConstraints(cones=[Cone(5.0, 5.0, "green")], gates=[gate]))
    assert wait_until(lambda: len(fake.clouds) >= 1)
    cloud = fake.clouds[-1]
    assert cloud.header.frame_id == "map" and cloud.point_step == 12
    pts = np.frombuffer(bytes(cloud.data), dtype="<f4").reshape(-1, 3)
    assert pts.shape[0] == cloud.width == r.constraint_cloud_points().shape[0]
    assert np.allclose(pts[:, 2], 0.19)
    # points on the cones, on both flanks, none across the gate's opening (no pose: open door)
    assert np.min(np.hypot(pts[:, 0] - 5.0, pts[:, 1] - 5.0)) < 1e-3
    opening = (np.abs(pts[:, 0] - 2.0) < 1e-3) & (np.abs(pts[:, 1]) < 0.3)
    assert not opening.any()
    assert (pts[:, 1] > 2.0).any() and (pts[:, 1] < -2.0).any()


def test_manoeuvres_run_as_behavior_server_actions(make_stack):
    s = make_stack(fake_kwargs={"with_behaviors": True})
    r, fake = s.robot, s.fake
    assert isinstance(r, Manoeuvres)
    assert wait_until(lambda: r.behaviors.server_is_ready("spin") and r.behaviors.server_is_ready("wait"))
    calls = [r.spin(math.pi / 2, 8.0), r.back_up(0.3, 0.1, 6.0), r.drive_on_heading(-0.2, 0.1, 5.0),
             r.wait(1.5)]
    assert wait_until(lambda: all(c.done for c in calls))
    assert [c.status for c in calls] == [CallStatus.SUCCEEDED] * 4, [c.error for c in calls]
    goals = dict(fake.behavior_goals)
    assert goals["spin"].target_yaw == pytest.approx(math.pi / 2)
    assert goals["spin"].time_allowance.sec == 8
    assert goals["backup"].target.x == pytest.approx(-0.3) and goals["backup"].speed == pytest.approx(-0.1)
    assert goals["drive_on_heading"].target.x == pytest.approx(-0.2)
    assert goals["drive_on_heading"].speed == pytest.approx(-0.1)
    assert goals["wait"].time.sec == 1 and goals["wait"].time.nanosec == 500_000_000
    assert fake.raw_cmd_vel == []  # nothing straight on the collision monitor's output


def test_manoeuvre_failure_and_stop_cancels(make_stack):
    s = make_stack(fake_kwargs={"with_behaviors": True})
    r, fake = s.robot, s.fake
    assert wait_until(lambda: r.behaviors.server_is_ready("backup"))
    fake.behavior_mode = "abort"
    failed = r.back_up(0.3)
    assert wait_until(lambda: failed.done)
    assert failed.status is CallStatus.FAILED and "714" in failed.error
    fake.behavior_mode = "run"
    running = r.spin(1.0)
    assert wait_until(lambda: len(fake.behavior_goals) == 2)
    assert wait_until(r.behaviors.running)
    refused = r.drive_refused
    r.drive(0.1, 0.0)  # the behaviour server drives now
    assert r.drive_refused == refused + 1
    r.stop()
    assert wait_until(lambda: running.done)
    assert running.status is CallStatus.FAILED and "canceled" in running.error
    assert "spin:canceled" in fake.behavior_outcomes


def test_manoeuvre_refused_during_a_goal_and_without_server(make_stack):
    s = make_stack(fake_kwargs={"with_behaviors": True},
                   overrides={"wait_action": "no_such_wait", "service_timeout_s": 0.5})
    r, fake = s.robot, s.fake
    assert s.connected()
    call = r.wait(0.2)  # no server under that name: fails after the allowance + margin
    gid = r.navigate_to(Pose2D(1.0, 0.0, 0.0))
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.ACTIVE)
    refused = r.spin(1.0)
    assert refused.status is CallStatus.FAILED and "goal" in refused.error
    assert wait_until(lambda: call.done, timeout=15.0)
    assert call.status is CallStatus.FAILED and call.error == "not available"


def test_active_goal_fails_once_its_server_is_gone(make_stack):
    s = make_stack(overrides={"goal_lost_timeout_s": 1.0})
    r, fake = s.robot, s.fake
    assert s.connected()
    gid = r.navigate_to(Pose2D(2.0, 0.0, 0.0))
    assert wait_until(lambda: r.goal_state(gid).status is GoalStatus.ACTIVE)
    # bt_navigator dies mid-goal: no result will ever come. (The graph's view of the server is
    # replaced here: how fast DDS notices a vanished participant depends on the machine's load.)
    r.navigation.action.server_is_ready = lambda: False
    time.sleep(0.5)
    assert not r.goal_state(gid).status.done  # not at once: a short discovery hiccup is no failure
    assert wait_until(lambda: r.goal_state(gid).status.done, 10.0)
    assert r.goal_state(gid).status is GoalStatus.FAILED


def test_world_wait_resends_the_initial_pose_until_amcl_agrees(make_stack):
    from mission.ros.readiness import WaitSettings, WorldWait

    s = make_stack(fake_kwargs={"with_lifecycle": True})
    r, fake = s.robot, s.fake
    lines = []
    start = Pose2D(0.0, 0.0, 0.5)  # the centre of the fake's round room: the scan fits there
    wait = WorldWait(r, WaitSettings(timeout_s=30.0, log_period_s=0.5, initialpose_resend_s=0.3,
                                     need_camera=False), initial_pose=start, log=lines.append)
    clock = [0.0]

    def step():
        clock[0] += 0.05
        fake.publish_scan([5.0] * 90, frame="base_link")  # the lidar keeps publishing (best effort)
        time.sleep(0.01)
        return wait.step(clock[0])

    assert s.connected()
    assert not step()
    assert any("the map (map)" in m for m in wait.missing())
    fake.active_lifecycle["bt_navigator"] = False
    fake.publish_map()
    fake.publish_tf("map", "base_link", 0.0, 0.0, 0.0, 0.5, static=True)
    fake.publish_amcl(time.time(), 2.0, 0.0, 0.0, 0.1, 0.1)  # AMCL elsewhere: not taken yet
    assert wait_until(lambda: (step(), wait.initialposes_sent >= 3)[1], 10.0)
    assert "AMCL at the initial pose" in "; ".join(wait.missing())
    assert "lifecycle active: bt_navigator" in "; ".join(wait.missing())
    sent = fake.initialposes[-1].pose.pose.position
    assert (sent.x, sent.y) == pytest.approx((0.0, 0.0))
    assert fake.initialposes[-1].pose.covariance[0] == pytest.approx(0.01)  # std 0.1 m
    fake.active_lifecycle["bt_navigator"] = True
    fake.publish_amcl(time.time(), 0.05, 0.0, 0.45, 0.1, 0.1)  # now it agrees
    assert wait_until(step, 10.0), wait.missing()
    assert any(line.startswith("waiting") and "AMCL" in line for line in lines)
    n = wait.initialposes_sent
    assert step() and wait.initialposes_sent == n  # no more re-sends once it agrees


def test_manoeuvre_past_its_allowance_fails_and_is_canceled_on_the_server(make_stack):
    s = make_stack(fake_kwargs={"with_behaviors": True})
    r, fake = s.robot, s.fake
    assert wait_until(lambda: r.behaviors.server_is_ready("spin"))
    fake.behavior_mode = "run"  # the server never ends it
    call = r.spin(1.0, time_allowance_s=0.5)
    assert wait_until(lambda: call.done, 15.0)
    assert call.status is CallStatus.FAILED and call.error == "timeout"
    assert wait_until(lambda: "spin:canceled" in fake.behavior_outcomes, 10.0)


def test_health_judges_a_scan_at_its_own_stamp_and_waits_for_tf(make_stack):
    """A scan that arrives before TF reaches its stamp (a busy node) is not judged at an older
    pose: the health keeps the last placed scan until TF catches up, then judges the new scan
    at its stamp; after pose_max_age_s without TF it is judged at the latest pose."""
    seen = []

    def health_fn(pose, cov, scan, grid):
        seen.append(None if scan is None else (scan.stamp, scan.pose))
        return 1.0, True

    s = make_stack()
    r, fake = s.robot, s.fake
    r.health_fn = health_fn
    assert wait_until(lambda: fake.tf_pub.get_subscription_count() > 0
                      and fake.scan_pub.get_subscription_count() > 0)
    fake.publish_tf("base_link", "rplidar_link", 0.0, 0.0, 0.0, 0.0, static=True)
    fake.publish_tf("map", "odom", 5.0, 0.0, 0.0, 0.0)
    fake.publish_tf("odom", "base_link", 5.0, 1.0, 0.0, 0.0)
    assert wait_until(lambda: r.pose_estimate() is not None)
    fake.publish_scan([3.0] * 360, t=5.0)
    assert wait_until(lambda: r.scan_summary() is not None and r.scan_summary().stamp == 5.0)
    r.pose_estimate()
    stamp, pose = seen[-1]
    assert stamp == 5.0 and (pose.x, pose.yaw) == pytest.approx((1.0, 0.0))

    fake.publish_scan([3.0] * 360, t=5.8)  # taken while turning; TF still at 5.0
    assert wait_until(lambda: r.scan_summary().stamp == 5.8)
    r.pose_estimate()
    assert seen[-1][0] == 5.0  # held: the t = 5.8 scan is not judged at the t = 5.0 pose
    assert r.scans_without_tf >= 1

    fake.publish_tf("map", "odom", 5.8, 0.0, 0.0, 0.0)
    fake.publish_tf("odom", "base_link", 5.8, 1.0, 0.0, 1.0)
    assert wait_until(lambda: r.pose_estimate().stamp == pytest.approx(5.8))
    stamp, pose = seen[-1]
    assert stamp == 5.8 and pose.yaw == pytest.approx(1.0)  # placed at its own stamp

    fake.publish_scan([3.0] * 360, t=7.5)  # TF stopped for longer than pose_max_age_s (1 s)
    assert wait_until(lambda: r.scan_summary().stamp == 7.5)
    r.pose_estimate()
    assert seen[-1] == (7.5, None)  # judged at the latest pose, as before

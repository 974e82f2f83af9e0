"""Fake Nav2 / AMCL / Create3 for the adapter tests: one rclpy node, scripted by the test.

- ``navigate_to_pose`` action server with Nav2's preemption semantics: a newly accepted goal
  aborts the running one; cancel requests are accepted; feedback carries
  ``distance_remaining``; the outcome of the running goal is set by the test (:attr:`mode`).
- ``local_costmap/clear_entirely_local_costmap`` (optional, with an answer delay) and
  ``reinitialize_global_localization`` services, counting calls.
- with ``with_behaviors``: the behavior server's ``spin``, ``backup``, ``drive_on_heading``,
  ``wait`` actions, scripted by :attr:`behavior_mode`, recording their goals; with
  ``with_lifecycle``: ``bt_navigator/get_state`` and ``amcl/get_state`` (lifecycle_msgs/GetState,
  per :attr:`active_lifecycle`). (Off by default: fewer endpoints, faster discovery.)
- records the velocity smoother's input ``cmd_vel_nav`` (TwistStamped, or Twist), and
  ``cmd_vel`` (the collision monitor's output, which the mission must never use), ``initialpose``
  and the constraint cloud; publishes ``/clock``, ``/tf``, ``/tf_static``, ``amcl_pose``,
  ``kidnap_status``, ``scan``.
"""
from __future__ import annotations

import threading
import time
from typing import List, Optional

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup

from geometry_msgs.msg import PoseWithCovarianceStamped, Twist, TwistStamped
from irobot_create_msgs.msg import KidnapStatus
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
from nav2_msgs.action import BackUp, DriveOnHeading, NavigateToPose, Spin, Wait
from nav2_msgs.srv import ClearEntireCostmap
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan, PointCloud2
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage

from mission.ros import qos
from mission.ros.messages import (clock_msg, kidnap_status, laser_scan, pose_with_covariance,
                                  time_msg, transform_stamped, twist_of)
from planning.geometry import Pose2D


class FakeNav2:
    """mode: 'run' (keep executing), 'succeed' or 'abort' (ends the running goal)."""

    def __init__(self, context, with_clear_service: bool = True, clear_delay_s: float = 0.0,
                 stamped_cmd_vel: bool = True, action_name: str = "navigate_to_pose",
                 with_behaviors: bool = False, with_lifecycle: bool = False):
        self.node = rclpy.create_node("fake_nav2", context=context)
        n = self.node
        group = ReentrantCallbackGroup()
        self._lock = threading.Lock()
        self.mode = "run"
        self.stopping = False  # set by stop(): running goals end, so the executor can shut down
        self.distance = 3.0
        self.goals: List = []            # goal requests received (NavigateToPose.Goal)
        self.outcomes: List[str] = []    # server-side end of each goal: succeeded|aborted|canceled|preempted
        self.cancel_requests = 0
        self._active = None
        self._server = ActionServer(
            n, NavigateToPose, action_name, execute_callback=self._execute,
            goal_callback=self._on_goal, handle_accepted_callback=self._on_accepted,
            cancel_callback=self._on_cancel, callback_group=group)
        self.clear_calls = 0
        self.clear_delay_s = clear_delay_s
        if with_clear_service:
            n.create_service(ClearEntireCostmap, "local_costmap/clear_entirely_local_costmap",
                             self._on_clear, callback_group=group)
        self.reinit_calls = 0
        n.create_service(Empty, "reinitialize_global_localization", self._on_reinit,
                         callback_group=group)
        self.cmd_vel: List[tuple] = []          # on cmd_vel_nav: (v, w, type name)
        twist_type = TwistStamped if stamped_cmd_vel else Twist
        n.create_subscription(twist_type, "cmd_vel_nav", self._on_cmd, qos.COMMAND, callback_group=group)
        self.raw_cmd_vel: List[tuple] = []      # on cmd_vel (must stay empty)
        n.create_subscription(twist_type, "cmd_vel",
                              lambda m: self.raw_cmd_vel.append((twist_of(m).linear.x, twist_of(m).angular.z)),
                              qos.COMMAND, callback_group=group)
        self.behavior_mode = "succeed"          # succeed | abort | run (until canceled)
        self.behavior_goals: List[tuple] = []   # (action name, goal)
        self.behavior_outcomes: List[str] = []
        self._behavior_servers = [] if not with_behaviors else [
            ActionServer(n, kind, name, execute_callback=lambda h, name=name: self._execute_behavior(name, h),
                         cancel_callback=lambda h: CancelResponse.ACCEPT, callback_group=group)
            for kind, name in ((Spin, "spin"), (BackUp, "backup"), (DriveOnHeading, "drive_on_heading"),
                               (Wait, "wait"))]
        self.active_lifecycle = {"bt_navigator": True, "amcl": True}
        for name in (self.active_lifecycle if with_lifecycle else ()):
            n.create_service(GetState, f"{name}/get_state",
                             lambda req, res, name=name: self._on_get_state(name, res),
                             callback_group=group)
        self.initialposes: List[PoseWithCovarianceStamped] = []
        n.create_subscription(PoseWithCovarianceStamped, "initialpose",
                              lambda m: self.initialposes.append(m), qos.COMMAND,
                              callback_group=group)
        self.clouds: List[PointCloud2] = []
        n.create_subscription(PointCloud2, "cone_mission/constraints",
                              lambda m: self.clouds.append(m), qos.COMMAND, callback_group=group)
        self.clock_pub = n.create_publisher(Clock, "/clock", qos.COMMAND)
        self.tf_pub = n.create_publisher(TFMessage, "/tf", qos.TF)
        self.tf_static_pub = n.create_publisher(TFMessage, "/tf_static", qos.TF_STATIC)
        self.amcl_pub = n.create_publisher(PoseWithCovarianceStamped, "amcl_pose", qos.LATCHED)
        self.kidnap_pub = n.create_publisher(KidnapStatus, "kidnap_status", qos.SENSOR)
        self.scan_pub = n.create_publisher(LaserScan, "scan", qos.SENSOR)
        self.map_pub = n.create_publisher(OccupancyGrid, "map", qos.LATCHED)

    # -- action server -------------------------------------------------------------
    def _on_goal(self, request) -> GoalResponse:
        self.goals.append(request)
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle) -> None:
        with self._lock:
            self._active = handle  # the running goal (if any) sees this and ends: preempted
        handle.execute()

    def _on_cancel(self, handle) -> CancelResponse:
        self.cancel_requests += 1
        return CancelResponse.ACCEPT

    def _execute(self, handle):
        result = NavigateToPose.Result()
        while True:
            with self._lock:
                preempted = self._active is not handle
                mode = self.mode
            if self.stopping:
                handle.abort()
                return result
            if preempted:
                handle.abort()  # Nav2 aborts the preempted goal
                self.outcomes.append("preempted")
                return result
            if handle.is_cancel_requested:
                handle.canceled()
                self.outcomes.append("canceled")
                return result
            if mode == "succeed":
                handle.succeed()
                self.outcomes.append("succeeded")
                return result
            if mode == "abort":
                result.error_code = 9000
                result.error_msg = "scripted abort"
                handle.abort()
                self.outcomes.append("aborted")
                return result
            fb = NavigateToPose.Feedback()
            fb.distance_remaining = float(self.distance)
            handle.publish_feedback(fb)
            time.sleep(0.02)

    def _execute_behavior(self, name: str, handle):
        self.behavior_goals.append((name, handle.request))
        kind = {"spin": Spin, "backup": BackUp, "drive_on_heading": DriveOnHeading, "wait": Wait}[name]
        result = kind.Result()
        while True:
            if self.stopping:
                handle.abort()
                return result
            if handle.is_cancel_requested:
                handle.canceled()
                self.behavior_outcomes.append(f"{name}:canceled")
                return result
            if self.behavior_mode == "succeed":
                handle.succeed()
                self.behavior_outcomes.append(f"{name}:succeeded")
                return result
            if self.behavior_mode == "abort":
                result.error_code = 703 if name == "spin" else 714 if name == "backup" else 0
                result.error_msg = "scripted collision ahead"
                handle.abort()
                self.behavior_outcomes.append(f"{name}:aborted")
                return result
            time.sleep(0.02)

    def _on_get_state(self, name: str, response):
        active = self.active_lifecycle.get(name, False)
        response.current_state.id = State.PRIMARY_STATE_ACTIVE if active else State.PRIMARY_STATE_INACTIVE
        response.current_state.label = "active" if active else "inactive"
        return response

    # -- services / topics -----------------------------------------------------------
    def _on_clear(self, request, response):
        self.clear_calls += 1
        if self.clear_delay_s > 0:
            time.sleep(self.clear_delay_s)
        return response

    def _on_reinit(self, request, response):
        self.reinit_calls += 1
        return response

    def _on_cmd(self, msg) -> None:
        twist = twist_of(msg)
        self.cmd_vel.append((twist.linear.x, twist.angular.z, type(msg).__name__))

    def publish_clock(self, t: float) -> None:
        self.clock_pub.publish(clock_msg(t))

    def publish_tf(self, parent: str, child: str, t: float, x: float, y: float, yaw: float,
                   static: bool = False) -> None:
        ts = transform_stamped(parent, child, t, Pose2D(x, y, yaw))
        (self.tf_static_pub if static else self.tf_pub).publish(TFMessage(transforms=[ts]))

    def publish_amcl(self, t: float, x: float, y: float, yaw: float, std_xy: float,
                     std_yaw: float) -> None:
        self.amcl_pub.publish(pose_with_covariance("map", time_msg(t), Pose2D(x, y, yaw), std_xy, std_yaw))

    def publish_map(self, ring_radius: float = 5.0, resolution: float = 0.05) -> None:
        """A free map centred on the origin with a round wall of ``ring_radius`` (m) -- what a
        scan of constant range ``ring_radius`` sees from the origin -- latched as map_server
        publishes it."""
        import numpy as np

        half = ring_radius + 1.0
        n = int(round(2 * half / resolution))
        c = (np.arange(n) + 0.5) * resolution - half
        r = np.hypot(*np.meshgrid(c, c))
        grid = np.where(np.abs(r - ring_radius) <= resolution, 100, 0).astype(np.int8)
        msg = OccupancyGrid()
        msg.header.frame_id = "map"
        msg.info.width = msg.info.height = n
        msg.info.resolution = float(resolution)
        msg.info.origin.position.x = msg.info.origin.position.y = -half
        msg.info.origin.orientation.w = 1.0
        msg.data = grid.reshape(-1).tolist()
        self.map_pub.publish(msg)

    def publish_kidnap(self, lifted: bool, t: float = 0.0) -> None:
        self.kidnap_pub.publish(kidnap_status(lifted, t))

    def publish_scan(self, ranges, frame: str = "rplidar_link", t: float = 0.0,
                     range_min: float = 0.15, range_max: float = 12.0) -> None:
        import math

        step = 2 * math.pi / len(ranges)
        self.scan_pub.publish(laser_scan(frame, t, ranges, -math.pi, step, range_min, range_max))

    def stop(self) -> None:
        """End running goals (before the executor and node are shut down)."""
        self.stopping = True
        time.sleep(0.06)

    @property
    def active_goal(self) -> Optional[object]:
        with self._lock:
            return self._active

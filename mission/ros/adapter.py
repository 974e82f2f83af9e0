"""The ROS 2 backend: :class:`RosRobot` implements the robot port (:class:`behaviours.robot.Robot`)
over rclpy, Nav2, AMCL, TF and the TurtleBot4 / Create3 interfaces.

Owns, all on one rclpy node (topic names relative, so a robot namespace applies):

- ``navigate_to_pose`` (nav2_msgs/action/NavigateToPose) client
  (:mod:`mission.ros.navigation`): goals get the port's integer ids, results come from the goal
  status, a new goal preempts the running one. Nothing ever blocks: goals, cancels and service
  calls (:mod:`mission.ros.calls`) are asynchronous, finished by done-callbacks and a pump timer
  that applies timeouts on the ROS clock.
- the mission's own motions through Nav2's safety chain, never straight to ``cmd_vel``:
  :meth:`drive` on ``cmd_vel_nav`` (the velocity smoother's input; TwistStamped, or Twist with
  ``cmd_vel_stamped: false``) only while no goal is active, a zero command on cancel, on
  :meth:`close` and via :meth:`emergency_stop`; and the :class:`behaviours.robot.Manoeuvres`
  (spin, back up, drive on heading, wait) as the behavior server's actions
  (:mod:`mission.ros.behaviors`).
- ``local_costmap/clear_entirely_local_costmap`` (nav2_msgs/srv/ClearEntireCostmap),
  ``reinitialize_global_localization`` (std_srvs/Empty) and ``initialpose``
  (geometry_msgs/PoseWithCovarianceStamped), returning :class:`behaviours.robot.ServiceCall`.
- the pose from TF ``map -> base_link`` (tf2_ros when installed, else
  :class:`mission.ros.tf_buffer.SimpleTfBuffer` over ``/tf`` + ``/tf_static``), with
  ``amcl_pose`` (transient local) for the covariance and as fallback; health by a pluggable
  function (default: :class:`mission.ros.health.ScanMapHealth`, the scan against the map).
- ``kidnap_status`` (irobot_create_msgs/KidnapStatus, best effort), or std_msgs/Bool on the
  same topic where irobot_create_msgs is absent; ``dock_status`` + ``undock`` when present.
- ``scan`` (clearance for the manoeuvres) and ``map`` (flank search of the constraints); what
  arrived is what :mod:`mission.ros.readiness` waits for at start.
- ``cone_mission/constraints`` (sensor_msgs/PointCloud2, map frame): the planning constraints
  as points for Nav2's obstacle/voxel layer (see :mod:`mission.ros.constraints`), republished
  at ``constraints_rate_hz`` because the door closure depends on the robot's side.
- gate observations from in-process sources (:class:`GateSource`, e.g. the perception node of
  :mod:`mission.ros.perception`), drained by :meth:`take_gate_observations`, and their
  cones with no side rule (green), drained by :meth:`take_cone_observations`.

Built from: :mod:`mission.ros.parameters` (the ROS parameters), :mod:`mission.ros.qos` (the
named QoS profiles), :mod:`mission.ros.messages` (message building), :mod:`mission.ros.observations`
(TF, pose, scan, map). Time is the node's ROS clock (``use_sim_time`` honoured). Frames: REP-105, map frame for all
poses, base_link for velocities. Thread-safe: the mission tick may run in its own callback
group of a multi-threaded executor while the I/O callbacks run in another.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from typing import Any, Callable, Dict, List, Optional, Protocol, Tuple

import numpy as np

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time

from geometry_msgs.msg import PoseWithCovarianceStamped, Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid as RosOccupancyGrid
from sensor_msgs.msg import LaserScan, PointCloud2
from std_srvs.srv import Empty

from behaviours.robot import (GoalState, PlanningConstraints, PoseEstimate, ScanSummary,
                              ServiceCall)
from mission.ros.action_client import LockedActionClient
from mission.ros import behaviors, qos
from mission.ros.calls import CallQueue
from mission.ros.constraints import ConstraintParams, DoorState, GridView, constraint_points
from mission.ros.health import ScanMapHealth, ScanView, covariance_only, scan_map_available
from mission.ros.messages import (is_kidnapped, kidnap_type, point_cloud_xyz, pose_with_covariance,
                                  velocity_command)
from mission.ros.navigation import NavigateToPose, NavigationClient
from mission.ros.observations import TfListener, covariance_of, grid_of, pose_of, scan_view_of
from mission.ros.parameters import DEFAULT_PARAMETERS, declare_parameters
from mission.ros.tf_buffer import Transform
from perception.observation import ConeObservation, GateObservation
from planning.geometry import Pose2D

try:  # nav2_msgs: the robot's Nav2, or the project's test-only copy (scripts/ros_build_interfaces.sh)
    from nav2_msgs.srv import ClearEntireCostmap
except ImportError:  # pragma: no cover - reported by RosRobot.__init__
    ClearEntireCostmap = None
try:
    from irobot_create_msgs.msg import DockStatus
    from irobot_create_msgs.action import Undock
except ImportError:
    DockStatus = None
    Undock = None

__all__ = ["DEFAULT_PARAMETERS", "GateSource", "HealthFn", "RosRobot", "RosSetupError",
           "covariance_health"]


class RosSetupError(RuntimeError):
    """A ROS package the adapter cannot do without is missing."""


class GateSource(Protocol):
    """An in-process producer of gate observations (map frame), e.g. the perception node."""

    def drain(self) -> List[GateObservation]:
        """Observations produced since the last call, oldest first."""

    def drain_cones(self) -> List[ConeObservation]:
        """Cones with no side rule (green) seen since the last call, oldest first (optional:
        a source without it reports none)."""


#: health_fn(pose, covariance 6x6 or None, scan or None, grid or None) -> (health 0..1, localized)
HealthFn = Callable[[Pose2D, Optional[np.ndarray], Optional[ScanView], Optional[GridView]],
                    Tuple[float, bool]]


def covariance_health(pose: Pose2D, cov: Optional[np.ndarray], scan: Any = None, grid: Any = None,
                      xy_std_bad: float = 0.5, yaw_std_bad: float = 0.5,
                      threshold: float = 0.5) -> Tuple[float, bool]:
    """Localization health from the AMCL covariance alone (where localization/health.py is
    missing): 1 with a tight spread, 0 when the x/y standard deviation reaches ``xy_std_bad``
    (m) or the yaw's ``yaw_std_bad`` (rad). Without a covariance the TF pose is trusted (1.0)."""
    return covariance_only(cov, xy_std_bad, yaw_std_bad, threshold)


class RosRobot:
    """The robot port on ROS 2. Build it after ``rclpy.init`` and spin :attr:`node` in an
    executor; every port method returns at once.

    node: an existing node to use (its parameters are declared here), else one is created
          with ``node_name`` in ``context``.
    health_fn: localization health (see :data:`HealthFn`); default :class:`ScanMapHealth`
               (the localization package's definition) where available, else
               :func:`covariance_health`.
    """

    def __init__(self, node: Optional[Node] = None, node_name: str = "cone_mission",
                 context: Any = None, parameter_overrides: Optional[Dict[str, Any]] = None,
                 health_fn: Optional[HealthFn] = None):
        if NavigateToPose is None:
            raise RosSetupError("nav2_msgs is not importable: install Nav2 (robot) or build the "
                                "test interfaces (scripts/ros_build_interfaces.sh)")
        self.node = node or rclpy.create_node(node_name, context=context)
        self._p = declare_parameters(self.node, DEFAULT_PARAMETERS, parameter_overrides)
        self.health_fn = health_fn or self._default_health()
        self._lock = threading.RLock()
        self._health_lock = threading.Lock()  # health_fn keeps state: one caller at a time
        self._closed = False
        self.io_group = ReentrantCallbackGroup()
        self.pump_group = MutuallyExclusiveCallbackGroup()
        self._setup_navigation()
        self._setup_velocity()
        self._setup_services()
        self._setup_behaviors()
        self._setup_pose()
        self._setup_create3()
        self._setup_scan_and_map()
        self._setup_constraints()
        self._gate_sources: List[GateSource] = []
        self.node.create_timer(1.0 / float(self._p["pump_rate_hz"]), self._pump,
                               callback_group=self.pump_group)

    # ================================================================== set-up
    def _default_health(self) -> HealthFn:
        use_scan = self._p["health"] == "scan_map" and scan_map_available()
        return ScanMapHealth() if use_scan else covariance_health

    def _setup_navigation(self) -> None:
        self.navigation = NavigationClient(
            self.node, self._p["navigate_action"], self._p["map_frame"], self.io_group,
            self.now, self._stamp, accept_timeout_s=float(self._p["goal_accept_timeout_s"]),
            lost_timeout_s=float(self._p["goal_lost_timeout_s"]))

    def _setup_velocity(self) -> None:
        self._stamped = bool(self._p["cmd_vel_stamped"])
        self._cmd_pub = self.node.create_publisher(TwistStamped if self._stamped else Twist,
                                                   self._p["cmd_vel_topic"], qos.COMMAND)
        self.drive_refused = 0

    def _setup_services(self) -> None:
        n = self.node
        self._clear_cli = n.create_client(ClearEntireCostmap, self._p["clear_costmap_service"],
                                          callback_group=self.io_group)
        self._reinit_cli = n.create_client(Empty, self._p["reinitialize_service"],
                                           callback_group=self.io_group)
        self._initialpose_pub = n.create_publisher(PoseWithCovarianceStamped,
                                                   self._p["initialpose_topic"], qos.COMMAND)
        self.calls = CallQueue(self.now, float(self._p["service_timeout_s"]))

    def _setup_behaviors(self) -> None:
        self.behaviors = None
        if behaviors.available():
            names = {k: self._p[f"{k}_action"] for k in ("spin", "backup", "drive_on_heading", "wait")}
            self.behaviors = behaviors.BehaviorClient(self.node, names, self.io_group, self.calls)

    def _setup_pose(self) -> None:
        self.tf = TfListener(self.node, self.io_group)
        self._amcl: Optional[PoseWithCovarianceStamped] = None
        self.node.create_subscription(PoseWithCovarianceStamped, self._p["amcl_pose_topic"],
                                      self._on_amcl, qos.LATCHED, callback_group=self.io_group)

    def _setup_create3(self) -> None:
        n = self.node
        self._kidnapped = False
        self.kidnap_msgs = 0
        n.create_subscription(kidnap_type(), self._p["kidnap_topic"], self._on_kidnap, qos.SENSOR,
                              callback_group=self.io_group)
        self._docked: Optional[bool] = None
        self._undock = None
        if DockStatus is not None:
            n.create_subscription(DockStatus, self._p["dock_status_topic"], self._on_dock,
                                  qos.SENSOR, callback_group=self.io_group)
            self._undock = LockedActionClient(n, Undock, self._p["undock_action"],
                                              callback_group=self.io_group)

    def _setup_scan_and_map(self) -> None:
        self._scan: Optional[ScanView] = None
        self._health_scan: Optional[ScanView] = None  # the last scan TF could place (health)
        self.scans_without_tf = 0  # health evaluations that waited for TF at a scan's stamp
        self._scan_summary: Optional[ScanSummary] = None
        self.node.create_subscription(LaserScan, self._p["scan_topic"], self._on_scan, qos.SENSOR,
                                      callback_group=self.io_group)
        self._grid: Optional[GridView] = None
        self.node.create_subscription(RosOccupancyGrid, self._p["map_topic"], self._on_map,
                                      qos.LATCHED, callback_group=self.io_group)

    def _setup_constraints(self) -> None:
        self._constraints = PlanningConstraints()
        self._cparams = ConstraintParams(spacing_m=float(self._p["constraint_spacing"]),
                                         flank_max_m=float(self._p["flank_max_m"]),
                                         door_margin_m=float(self._p["door_margin_m"]))
        self._doors = DoorState(self._cparams.door_margin_m)
        self._cloud_pub = self.node.create_publisher(PointCloud2, self._p["constraints_topic"],
                                                     qos.COMMAND)
        rate = float(self._p["constraints_rate_hz"])
        if rate > 0:
            self.node.create_timer(1.0 / rate, self.publish_constraints,
                                   callback_group=self.pump_group)

    @property
    def params(self) -> Dict[str, Any]:
        """The adapter's parameter values (see :data:`DEFAULT_PARAMETERS`); read only."""
        return dict(self._p)

    # ================================================================== clock
    def now(self) -> float:
        """ROS time (s) of the node's clock; /clock when use_sim_time is set."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _stamp(self, t: Optional[float] = None):
        if t is None:
            return self.node.get_clock().now().to_msg()
        return Time(nanoseconds=int(t * 1e9)).to_msg()

    # ================================================================== navigation
    def navigate_to(self, goal: Pose2D) -> int:
        """Send a NavigateToPose goal (map frame); preempts the running goal. Returns its id."""
        return self.navigation.navigate_to(goal)

    def goal_state(self, goal_id: int) -> GoalState:
        return self.navigation.goal_state(goal_id)

    def cancel_goal(self, goal_id: int) -> None:
        """Cancel a goal; reported CANCELED at once, and a zero cmd_vel is sent."""
        if self.navigation.cancel(goal_id):
            self._publish_velocity(0.0, 0.0)

    # ================================================================== velocity
    def drive(self, v: float, w: float) -> None:
        """Velocity (m/s, rad/s in base_link) on cmd_vel_nav; refused (counted, logged) while a
        goal or a manoeuvre is active."""
        if not (math.isfinite(v) and math.isfinite(w)):
            self.drive_refused += 1
            self.node.get_logger().warning(f"drive({v}, {w}) refused: not finite")
            self._publish_velocity(0.0, 0.0)
            return
        if self.navigation.any_open() or (self.behaviors is not None and self.behaviors.running()):
            self.drive_refused += 1
            self.node.get_logger().warning("drive refused while a Nav2 goal or manoeuvre is active",
                                           throttle_duration_sec=5.0)
            return
        self._publish_velocity(v, w)

    def stop(self) -> None:
        """Zero velocity; a running manoeuvre (behavior server action) is canceled."""
        if self.behaviors is not None:
            self.behaviors.cancel_all()
        self._publish_velocity(0.0, 0.0)

    def emergency_stop(self) -> None:
        """Zero velocity, cancel every goal not done and every manoeuvre (on an exception in
        the mission, on SIGINT/SIGTERM)."""
        for gid in self.navigation.open_goals():
            self.navigation.cancel(gid)
        self.stop()

    # ================================================================== manoeuvres
    def spin(self, angle_rad: float, time_allowance_s: float = 10.0) -> ServiceCall:
        """Turn in place by ``angle_rad`` (behavior server Spin)."""
        return self._manoeuvre("spin", lambda b: b.spin(angle_rad, time_allowance_s))

    def back_up(self, distance_m: float, speed_m_s: float = 0.1,
                time_allowance_s: float = 10.0) -> ServiceCall:
        """Straight backwards by ``distance_m`` (behavior server BackUp)."""
        return self._manoeuvre("backup", lambda b: b.back_up(distance_m, speed_m_s, time_allowance_s))

    def drive_on_heading(self, distance_m: float, speed_m_s: float = 0.1,
                         time_allowance_s: float = 10.0) -> ServiceCall:
        """Straight on by ``distance_m`` (behavior server DriveOnHeading)."""
        return self._manoeuvre("drive_on_heading",
                               lambda b: b.drive_on_heading(distance_m, speed_m_s, time_allowance_s))

    def wait(self, duration_s: float) -> ServiceCall:
        """Stand still for ``duration_s`` (behavior server Wait)."""
        return self._manoeuvre("wait", lambda b: b.wait(duration_s))

    def _manoeuvre(self, name: str, start: Callable[[Any], ServiceCall]) -> ServiceCall:
        if self.behaviors is None:
            call = ServiceCall(name, started=self.now())
            call.fail("nav2_msgs has no behavior actions")
            return call
        if self.navigation.any_open():
            call = ServiceCall(name, started=self.now())
            call.fail("refused while a Nav2 goal is active")
            return call
        return start(self.behaviors)

    def _publish_velocity(self, v: float, w: float) -> None:
        if self._closed:
            return
        self._cmd_pub.publish(velocity_command(v, w, self._stamped, self._p["base_frame"],
                                               self._stamp()))

    # ================================================================== services
    def clear_local_costmap(self) -> ServiceCall:
        cli = self._clear_cli
        return self.calls.queue("clear_local_costmap", cli.service_is_ready,
                                lambda: cli.call_async(ClearEntireCostmap.Request()))

    def request_relocalization(self, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                               std_yaw: float = 0.5) -> ServiceCall:
        """Global: AMCL's reinitialize_global_localization; around a pose: /initialpose."""
        if around is None:
            cli = self._reinit_cli
            return self.calls.queue("reinitialize_global_localization", cli.service_is_ready,
                                    lambda: cli.call_async(Empty.Request()))
        return self.set_initial_pose(around, std_xy, std_yaw)

    def set_initial_pose(self, pose: Pose2D, std_xy: float = 0.25, std_yaw: float = 0.25) -> ServiceCall:
        """Publish ``initialpose`` (map frame, given standard deviations) once AMCL listens."""
        pub = self._initialpose_pub

        def send():
            pub.publish(pose_with_covariance(self._p["map_frame"], self._stamp(), pose, std_xy, std_yaw))
            return None

        return self.calls.queue("initialpose", lambda: pub.get_subscription_count() > 0, send)

    def undock_if_docked(self, wait_dock_status_s: float = 2.0,
                         timeout_s: float = 60.0) -> ServiceCall:
        """Undock (irobot_create_msgs Undock action) when dock_status says docked.

        Succeeds at once without the Create3 interfaces; waits up to ``wait_dock_status_s``
        for a dock_status message (none: assumed undocked), then up to ``timeout_s`` for the
        undock to finish."""
        if self._undock is None:
            call = ServiceCall("undock", started=self.now())
            call.succeed()
            return call
        started = self.now()
        client = self._undock

        def ready() -> bool:
            with self._lock:
                known = self._docked is not None
            if not known and self.now() - started < wait_dock_status_s:
                return False
            if not self._docked:
                return True
            return client.server_is_ready()

        def start():
            if not self._docked:
                return None
            outer = Future()

            def on_accept(f):
                try:
                    h = f.result()
                except Exception as err:  # noqa: BLE001
                    outer.set_exception(err)
                    return
                if h is None or not h.accepted:
                    outer.set_exception(RuntimeError("undock rejected"))
                    return
                h.get_result_async().add_done_callback(lambda r: outer.set_result(r.result()))

            client.send_goal_async(Undock.Goal()).add_done_callback(on_accept)
            return outer

        return self.calls.queue("undock", ready, start, timeout=timeout_s + wait_dock_status_s)

    def _pump(self) -> None:
        """Periodic: send goals waiting for the server, fail stale goals, advance the calls."""
        self.navigation.pump()
        self.calls.pump()

    # ================================================================== observations
    def lookup_transform(self, target: str, source: str,
                         stamp: Optional[float] = None) -> Optional[Transform]:
        """Pose of frame ``source`` in ``target`` at ROS time ``stamp`` (None: latest)."""
        return self.tf.lookup(target, source, stamp)

    def _on_amcl(self, msg: PoseWithCovarianceStamped) -> None:
        with self._lock:
            self._amcl = msg

    def pose_estimate(self) -> Optional[PoseEstimate]:
        """TF map -> base_link (latest); amcl_pose when TF has none. None while neither."""
        tf = self.lookup_transform(self._p["map_frame"], self._p["base_frame"])
        with self._lock:
            amcl, scan, grid = self._amcl, self._scan, self._grid
        found = pose_of(tf, amcl)
        if found is None:
            return None
        pose, stamp = found
        with self._health_lock:
            scan = self._placed_scan(scan, tf is not None)
            health, localized = self.health_fn(pose, covariance_of(amcl), scan, grid)
        if tf is None and self.now() - stamp > float(self._p["pose_max_age_s"]):
            localized = False  # a stale amcl_pose without TF: not to be trusted
        odom_tf = self.lookup_transform(self._p["odom_frame"], self._p["base_frame"])
        odom = None if odom_tf is None else odom_tf.pose2d()
        return PoseEstimate(pose, float(health), bool(localized), float(stamp), odom)

    def _placed_scan(self, scan: Optional[ScanView], have_tf: bool) -> Optional[ScanView]:
        """The scan the health judges: the latest one, placed at the robot's pose at its stamp.

        A scan that came before TF reached its stamp (a busy node, a slow TF publisher) is looked
        up again now. Until TF has it, the health keeps judging the last scan that had a pose (so
        no new value: judging a new scan at an older pose reads a turn as a kidnap), as tf2's
        message filter holds a scan until its transform is there. After ``pose_max_age_s`` with
        no placeable scan, or without TF at all, the scan is judged at the latest pose."""
        if scan is None or scan.pose is not None or not have_tf:
            if scan is not None and scan.pose is not None:
                self._health_scan = scan
            return scan
        at = self.lookup_transform(self._p["map_frame"], self._p["base_frame"], scan.stamp)
        if at is not None:
            placed = dataclasses.replace(scan, pose=at.pose2d())
            with self._lock:
                if self._scan is scan:
                    self._scan = placed
            self._health_scan = placed
            return placed
        held = self._health_scan
        if held is not None and scan.stamp - held.stamp <= float(self._p["pose_max_age_s"]):
            self.scans_without_tf += 1
            self.node.get_logger().info(
                f"health: TF has not reached the scan's stamp yet ({self.scans_without_tf} times so "
                "far); judging the last placed scan", throttle_duration_sec=10.0)
            return held
        return scan

    def has_map(self) -> bool:
        with self._lock:
            return self._grid is not None

    def amcl_pose(self) -> Optional[Pose2D]:
        """The latest amcl_pose (map frame), None before AMCL published one."""
        with self._lock:
            amcl = self._amcl
        found = pose_of(None, amcl)
        return None if found is None else found[0]

    def _on_kidnap(self, msg) -> None:
        with self._lock:
            self._kidnapped = is_kidnapped(msg)
            self.kidnap_msgs += 1

    def kidnapped(self) -> bool:
        with self._lock:
            return self._kidnapped

    def _on_dock(self, msg) -> None:
        with self._lock:
            self._docked = bool(msg.is_docked)

    def docked(self) -> Optional[bool]:
        """Latest dock_status (None: no message or no Create3 interfaces)."""
        with self._lock:
            return self._docked

    def _on_scan(self, msg: LaserScan) -> None:
        view, summary = scan_view_of(msg, self.lookup_transform, self._p["base_frame"],
                                     self._p["map_frame"])
        with self._lock:
            self._scan = view
            self._scan_summary = summary

    def scan_summary(self) -> Optional[ScanSummary]:
        with self._lock:
            return self._scan_summary

    def _on_map(self, msg: RosOccupancyGrid) -> None:
        try:
            grid = grid_of(msg)
        except ValueError:
            self.node.get_logger().warning("bad /map ignored")
            return
        with self._lock:
            self._grid = grid

    def add_gate_source(self, source: GateSource) -> None:
        """Register an in-process producer of gate observations."""
        self._gate_sources.append(source)

    def take_gate_observations(self) -> List[GateObservation]:
        out: List[GateObservation] = []
        for src in self._gate_sources:
            out.extend(src.drain())
        out.sort(key=lambda o: o.stamp)
        return out

    def take_cone_observations(self) -> List[ConeObservation]:
        out: List[ConeObservation] = []
        for src in self._gate_sources:
            drain = getattr(src, "drain_cones", None)
            if drain is not None:
                out.extend(drain())
        out.sort(key=lambda o: o.stamp)
        return out

    # ================================================================== planning input
    def set_planning_constraints(self, constraints: PlanningConstraints) -> None:
        with self._lock:
            self._constraints = constraints
        self.publish_constraints()

    def constraint_cloud_points(self) -> np.ndarray:
        """The constraint points (N, 2) for the current robot pose (map frame, m)."""
        est = self.pose_estimate()
        with self._lock:
            c, grid = self._constraints, self._grid
            robot = (est.pose.x, est.pose.y) if est is not None else None
            return constraint_points(c, robot, grid, self._cparams, self._doors)

    def publish_constraints(self) -> None:
        """Publish the constraints as a PointCloud2 (map frame, z = constraint_z)."""
        if self._closed:
            return
        pts = self.constraint_cloud_points()
        xyz = np.zeros((pts.shape[0], 3), dtype=np.float32)
        if pts.size:
            xyz[:, :2] = pts
            xyz[:, 2] = float(self._p["constraint_z"])
        self._cloud_pub.publish(point_cloud_xyz(self._p["map_frame"], self._stamp(), xyz))

    # ================================================================== lifetime
    def close(self) -> None:
        """Cancel goals not done and send a zero cmd_vel; pending calls fail. Idempotent.
        The node itself is destroyed by its owner (after removing it from the executor)."""
        if self._closed:
            return
        try:
            self.emergency_stop()
        finally:
            self._closed = True
            self.calls.fail_all("shutdown")

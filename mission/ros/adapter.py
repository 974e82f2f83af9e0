"""The ROS 2 backend: :class:`RosRobot` implements the robot port (:class:`behaviours.robot.Robot`)
over rclpy, Nav2, AMCL, TF and the TurtleBot4 / Create3 interfaces.

Owns, all on one rclpy node (topic names relative, so a robot namespace applies):

- ``navigate_to_pose`` (nav2_msgs/action/NavigateToPose) client. Goals get the port's integer
  ids; results are read from the goal *status* (SUCCEEDED / ABORTED / CANCELED), never from
  result fields (they differ between Humble and Jazzy). A new goal preempts the running one,
  which the port reports CANCELED at once; its late result is ignored. Nothing ever blocks:
  goals, cancels and service calls are asynchronous, finished by done-callbacks and a
  pump timer that applies timeouts on the ROS clock.
- ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with ``cmd_vel_stamped``): only while no
  goal is active; a zero command on cancel, on :meth:`close` and via :meth:`emergency_stop`.
- ``local_costmap/clear_entirely_local_costmap`` (nav2_msgs/srv/ClearEntireCostmap),
  ``reinitialize_global_localization`` (std_srvs/Empty) and ``initialpose``
  (geometry_msgs/PoseWithCovarianceStamped), returning :class:`behaviours.robot.ServiceCall`.
- the pose from TF ``map -> base_link`` (tf2_ros when installed, else
  :class:`mission.ros.tf_buffer.SimpleTfBuffer` over ``/tf`` + ``/tf_static``), with
  ``amcl_pose`` (transient local) for the covariance and as fallback; health by a pluggable
  function (default: from the covariance).
- ``kidnap_status`` (irobot_create_msgs/KidnapStatus, best effort), or std_msgs/Bool on the
  same topic where irobot_create_msgs is absent; ``dock_status`` + ``undock`` when present.
- ``scan`` (clearance for the manoeuvres) and ``map`` (flank search of the constraints).
- ``cone_mission/constraints`` (sensor_msgs/PointCloud2, map frame): the planning constraints
  as points for Nav2's obstacle/voxel layer (see :mod:`mission.ros.constraints`), republished
  at ``constraints_rate_hz`` because the door closure depends on the robot's side.
- gate observations from in-process sources (:class:`GateSource`, e.g. the perception node of
  :mod:`mission.ros.perception`), drained by :meth:`take_gate_observations`.

Time is the node's ROS clock (``use_sim_time`` honoured). Frames: REP-105, map frame for all
poses, base_link for velocities. Thread-safe: the mission tick may run in its own callback
group of a multi-threaded executor while the I/O callbacks run in another.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Protocol, Tuple

import numpy as np

import rclpy
from rclpy.action import ActionClient
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.task import Future
from rclpy.time import Time

from action_msgs.msg import GoalStatus as RosGoalStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid as RosOccupancyGrid
from sensor_msgs.msg import LaserScan, PointCloud2, PointField
from std_msgs.msg import Bool
from std_srvs.srv import Empty

from behaviours.robot import (GoalState, GoalStatus, PlanningConstraints, PoseEstimate,
                           ScanSummary, ServiceCall)
from localization.scan import valid_beams
from mission.ros.constraints import ConstraintParams, DoorState, GridView, constraint_points
from mission.ros.health import ScanMapHealth, ScanView, covariance_only, scan_map_available
from mission.ros.tf_buffer import SimpleTfBuffer, Transform, quaternion_of_yaw, yaw_of_quaternion
from perception.observation import GateObservation
from planning.geometry import Pose2D

try:  # nav2_msgs: the robot's Nav2, or the project's test-only copy (scripts/ros_build_interfaces.sh)
    from nav2_msgs.action import NavigateToPose
    from nav2_msgs.srv import ClearEntireCostmap
except ImportError:  # pragma: no cover - reported by RosRobot.__init__
    NavigateToPose = None
    ClearEntireCostmap = None

try:
    from irobot_create_msgs.msg import KidnapStatus
except ImportError:
    KidnapStatus = None
try:
    from irobot_create_msgs.msg import DockStatus
    from irobot_create_msgs.action import Undock
except ImportError:
    DockStatus = None
    Undock = None

try:
    import tf2_ros  # type: ignore
except ImportError:
    tf2_ros = None
try:
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None


class RosSetupError(RuntimeError):
    """A ROS package the adapter cannot do without is missing."""


class GateSource(Protocol):
    """An in-process producer of gate observations (map frame), e.g. the perception node."""

    def drain(self) -> List[GateObservation]:
        """Observations produced since the last call, oldest first."""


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


@dataclass
class _Goal:
    goal_id: int
    pose: Pose2D
    status: GoalStatus = GoalStatus.PENDING
    distance_remaining: Optional[float] = None
    handle: Any = None
    sent_at: float = 0.0
    sent: bool = False
    cancel_requested: bool = False


@dataclass
class _Pending:
    """A service call or topic publication waiting for its server / subscriber or its answer."""

    call: ServiceCall
    start: Callable[[], Any]          # fires the request once ready; returns a future or None
    ready: Callable[[], bool]
    deadline: float
    future: Any = None
    on_done: Optional[Callable[[Any], None]] = None


#: Parameters of the adapter (ROS parameters of the node, ``ros/params/mission.yaml``).
DEFAULT_PARAMETERS: Dict[str, Any] = {
    "map_frame": "map",
    "base_frame": "base_link",
    "navigate_action": "navigate_to_pose",
    "cmd_vel_topic": "cmd_vel",
    "cmd_vel_stamped": False,
    "clear_costmap_service": "local_costmap/clear_entirely_local_costmap",
    "reinitialize_service": "reinitialize_global_localization",
    "initialpose_topic": "initialpose",
    "amcl_pose_topic": "amcl_pose",
    "kidnap_topic": "kidnap_status",
    "dock_status_topic": "dock_status",
    "undock_action": "undock",
    "scan_topic": "scan",
    "map_topic": "map",
    "constraints_topic": "cone_mission/constraints",
    "constraints_rate_hz": 2.0,
    "constraint_z": 0.19,             # m: in the lidar's voxel row, so scan raytracing clears stale points
    "constraint_spacing": 0.05,       # m
    "flank_max_m": 3.0,
    "door_margin_m": 0.4,             # m: a passed gate closes this far beyond its line (hysteresis)
    "service_timeout_s": 5.0,         # ROS-clock s to wait for a server and its answer
    "goal_accept_timeout_s": 5.0,     # ROS-clock s for Nav2 to accept a goal
    "pose_max_age_s": 1.0,            # s: without TF, an older amcl_pose counts as not localized
    "pump_rate_hz": 20.0,
    "health": "scan_map",             # scan_map (localization/health.py: /scan vs /map) | covariance
}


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
        self._p = {}
        for name, default in DEFAULT_PARAMETERS.items():
            if not self.node.has_parameter(name):
                self.node.declare_parameter(name, default)
            self._p[name] = self.node.get_parameter(name).value
        for name, value in (parameter_overrides or {}).items():
            if name not in DEFAULT_PARAMETERS:
                raise ValueError(f"unknown adapter parameter {name!r}")
            self._p[name] = value
        if health_fn is None:
            use_scan = self._p["health"] == "scan_map" and scan_map_available()
            health_fn = ScanMapHealth() if use_scan else covariance_health
        self.health_fn = health_fn
        self._lock = threading.RLock()
        self.io_group = ReentrantCallbackGroup()
        self.pump_group = MutuallyExclusiveCallbackGroup()
        n = self.node

        # -- navigation ------------------------------------------------------------------
        self._nav = ActionClient(n, NavigateToPose, self._p["navigate_action"],
                                 callback_group=self.io_group)
        self._goals: Dict[int, _Goal] = {}
        self._next_goal_id = 1
        self._current: Optional[int] = None

        # -- velocity --------------------------------------------------------------------
        self._stamped = bool(self._p["cmd_vel_stamped"])
        self._cmd_pub = n.create_publisher(TwistStamped if self._stamped else Twist,
                                           self._p["cmd_vel_topic"], 10)
        self.drive_refused = 0

        # -- services --------------------------------------------------------------------
        self._clear_cli = n.create_client(ClearEntireCostmap, self._p["clear_costmap_service"],
                                          callback_group=self.io_group)
        self._reinit_cli = n.create_client(Empty, self._p["reinitialize_service"],
                                           callback_group=self.io_group)
        self._initialpose_pub = n.create_publisher(PoseWithCovarianceStamped,
                                                   self._p["initialpose_topic"], 10)
        self._pending: List[_Pending] = []

        # -- pose ------------------------------------------------------------------------
        self._tf_own: Optional[SimpleTfBuffer] = None
        self._tf2_buffer = None
        if tf2_ros is not None:
            self._tf2_buffer = tf2_ros.Buffer()
            self._tf2_listener = tf2_ros.TransformListener(self._tf2_buffer, n, spin_thread=False)
        elif TFMessage is not None:
            self._tf_own = SimpleTfBuffer(cache_s=10.0)
            tf_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
            static_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
            n.create_subscription(TFMessage, "/tf", lambda m: self._on_tf(m, False), tf_qos,
                                  callback_group=self.io_group)
            n.create_subscription(TFMessage, "/tf_static", lambda m: self._on_tf(m, True),
                                  static_qos, callback_group=self.io_group)
        else:
            n.get_logger().warning("neither tf2_ros nor tf2_msgs: pose from amcl_pose only")
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             history=HistoryPolicy.KEEP_LAST)
        self._amcl: Optional[PoseWithCovarianceStamped] = None
        n.create_subscription(PoseWithCovarianceStamped, self._p["amcl_pose_topic"],
                              self._on_amcl, latched, callback_group=self.io_group)

        # -- kidnap / dock -----------------------------------------------------------------
        self._kidnapped = False
        self.kidnap_msgs = 0
        kidnap_type = KidnapStatus if KidnapStatus is not None else Bool
        n.create_subscription(kidnap_type, self._p["kidnap_topic"], self._on_kidnap,
                              qos_profile_sensor_data, callback_group=self.io_group)
        self._docked: Optional[bool] = None
        self._undock = None
        if DockStatus is not None:
            n.create_subscription(DockStatus, self._p["dock_status_topic"], self._on_dock,
                                  qos_profile_sensor_data, callback_group=self.io_group)
            self._undock = ActionClient(n, Undock, self._p["undock_action"],
                                        callback_group=self.io_group)

        # -- scan / map --------------------------------------------------------------------
        self._scan: Optional[ScanView] = None
        self._scan_summary: Optional[ScanSummary] = None
        n.create_subscription(LaserScan, self._p["scan_topic"], self._on_scan,
                              qos_profile_sensor_data, callback_group=self.io_group)
        self._grid: Optional[GridView] = None
        map_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n.create_subscription(RosOccupancyGrid, self._p["map_topic"], self._on_map, map_qos,
                              callback_group=self.io_group)

        # -- constraints -------------------------------------------------------------------
        self._constraints = PlanningConstraints()
        self._cparams = ConstraintParams(spacing_m=float(self._p["constraint_spacing"]),
                                         flank_max_m=float(self._p["flank_max_m"]),
                                         door_margin_m=float(self._p["door_margin_m"]))
        self._doors = DoorState(self._cparams.door_margin_m)
        self._cloud_pub = n.create_publisher(PointCloud2, self._p["constraints_topic"], 10)
        rate = float(self._p["constraints_rate_hz"])
        if rate > 0:
            n.create_timer(1.0 / rate, self.publish_constraints, callback_group=self.pump_group)

        # -- gate observations -----------------------------------------------------------
        self._gate_sources: List[GateSource] = []

        n.create_timer(1.0 / float(self._p["pump_rate_hz"]), self._pump,
                       callback_group=self.pump_group)
        self._closed = False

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
        with self._lock:
            gid = self._next_goal_id
            self._next_goal_id += 1
            if self._current is not None:
                old = self._goals.get(self._current)
                if old is not None and not old.status.done:
                    old.status = GoalStatus.CANCELED  # preempted: Nav2 ends it without success
            rec = _Goal(gid, goal, sent_at=self.now())
            self._goals[gid] = rec
            self._current = gid
            if self._nav.server_is_ready():
                self._send_goal(rec)
        return gid

    def _send_goal(self, rec: _Goal) -> None:
        msg = NavigateToPose.Goal()
        msg.pose = PoseStamped()
        msg.pose.header.frame_id = self._p["map_frame"]
        msg.pose.header.stamp = self._stamp()
        msg.pose.pose.position.x = float(rec.pose.x)
        msg.pose.pose.position.y = float(rec.pose.y)
        q = quaternion_of_yaw(rec.pose.yaw)
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        rec.sent = True
        rec.sent_at = self.now()
        gid = rec.goal_id
        fut = self._nav.send_goal_async(msg, feedback_callback=lambda fb: self._on_feedback(gid, fb))
        fut.add_done_callback(lambda f: self._on_goal_response(gid, f))

    def _on_goal_response(self, gid: int, fut) -> None:
        with self._lock:
            rec = self._goals.get(gid)
            try:
                handle = fut.result()
            except Exception as err:  # noqa: BLE001
                if rec is not None and not rec.status.done:
                    rec.status = GoalStatus.FAILED
                self.node.get_logger().warning(f"goal {gid}: send failed: {err}")
                return
            if rec is None:
                return
            if handle is None or not handle.accepted:
                if not rec.status.done:
                    rec.status = GoalStatus.FAILED
                return
            rec.handle = handle
            superseded = rec.status.done  # preempted or canceled before the server accepted it
            if not superseded:
                rec.status = GoalStatus.ACTIVE
        if superseded and rec.cancel_requested:
            handle.cancel_goal_async()
        handle.get_result_async().add_done_callback(lambda f: self._on_result(gid, f))

    def _on_feedback(self, gid: int, fb) -> None:
        with self._lock:
            rec = self._goals.get(gid)
            if rec is not None and not rec.status.done:
                d = float(fb.feedback.distance_remaining)
                rec.distance_remaining = d if math.isfinite(d) else None

    def _on_result(self, gid: int, fut) -> None:
        try:
            status = fut.result().status
        except Exception:  # noqa: BLE001
            status = RosGoalStatus.STATUS_ABORTED
        with self._lock:
            rec = self._goals.get(gid)
            if rec is None or rec.status.done:
                return  # superseded or canceled here: its result is ignored
            if status == RosGoalStatus.STATUS_SUCCEEDED:
                rec.status = GoalStatus.SUCCEEDED
            elif status == RosGoalStatus.STATUS_CANCELED:
                rec.status = GoalStatus.CANCELED
            else:
                rec.status = GoalStatus.FAILED

    def goal_state(self, goal_id: int) -> GoalState:
        with self._lock:
            rec = self._goals.get(goal_id)
            if rec is None:
                return GoalState(goal_id, GoalStatus.UNKNOWN)
            return GoalState(goal_id, rec.status, rec.distance_remaining)

    def cancel_goal(self, goal_id: int) -> None:
        """Cancel a goal; reported CANCELED at once, and a zero cmd_vel is sent."""
        with self._lock:
            rec = self._goals.get(goal_id)
            if rec is None or rec.status.done:
                return
            rec.status = GoalStatus.CANCELED
            rec.cancel_requested = True
            handle = rec.handle
        if handle is not None:
            handle.cancel_goal_async()
        self._publish_velocity(0.0, 0.0)

    def _goal_active(self) -> bool:
        with self._lock:
            return any(not g.status.done for g in self._goals.values())

    # ================================================================== velocity
    def drive(self, v: float, w: float) -> None:
        """cmd_vel (m/s, rad/s in base_link); refused (counted, logged) while a goal is active."""
        if not (math.isfinite(v) and math.isfinite(w)):
            self.drive_refused += 1
            self.node.get_logger().warning(f"drive({v}, {w}) refused: not finite")
            self._publish_velocity(0.0, 0.0)
            return
        if self._goal_active():
            self.drive_refused += 1
            self.node.get_logger().warning("drive refused while a Nav2 goal is active",
                                           throttle_duration_sec=5.0)
            return
        self._publish_velocity(v, w)

    def stop(self) -> None:
        self._publish_velocity(0.0, 0.0)

    def emergency_stop(self) -> None:
        """Zero velocity and cancel every goal not done (on an exception in the mission)."""
        with self._lock:
            ids = [g.goal_id for g in self._goals.values() if not g.status.done]
        for gid in ids:
            self.cancel_goal(gid)
        self._publish_velocity(0.0, 0.0)

    def _publish_velocity(self, v: float, w: float) -> None:
        if self._closed:
            return
        if self._stamped:
            msg = TwistStamped()
            msg.header.stamp = self._stamp()
            msg.header.frame_id = self._p["base_frame"]
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x = float(v)
        twist.angular.z = float(w)
        self._cmd_pub.publish(msg)

    # ================================================================== services
    def _queue(self, name: str, ready: Callable[[], bool], start: Callable[[], Any],
               timeout: Optional[float] = None,
               on_done: Optional[Callable[[Any], None]] = None) -> ServiceCall:
        now = self.now()
        call = ServiceCall(name, started=now)
        p = _Pending(call, start, ready,
                     now + float(self._p["service_timeout_s"] if timeout is None else timeout),
                     on_done=on_done)
        with self._lock:
            self._pending.append(p)
        self._advance(p)
        return call

    def _advance(self, p: _Pending) -> None:
        """Start a pending request once its server is there; finish it on answer or timeout."""
        if p.call.done:
            return
        if p.future is None:
            if p.ready():
                p.future = p.start()
                if p.future is None:  # a topic publication: done once sent
                    p.call.succeed()
                    return
                p.future.add_done_callback(lambda f, p=p: self._on_call_done(p, f))
            elif self.now() >= p.deadline:
                p.call.fail("not available")
                return
        if not p.call.done and p.future is not None and self.now() >= p.deadline:
            p.future.cancel()
            p.call.fail("timeout")

    def _on_call_done(self, p: _Pending, fut) -> None:
        if p.call.done:
            return
        try:
            res = fut.result()
        except Exception as err:  # noqa: BLE001
            p.call.fail(str(err) or type(err).__name__)
            return
        if fut.cancelled():
            p.call.fail("canceled")
            return
        if p.on_done is not None:
            p.on_done(res)
            if p.call.done:
                return
        p.call.succeed()

    def clear_local_costmap(self) -> ServiceCall:
        cli = self._clear_cli
        return self._queue("clear_local_costmap", cli.service_is_ready,
                           lambda: cli.call_async(ClearEntireCostmap.Request()))

    def request_relocalization(self, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                               std_yaw: float = 0.5) -> ServiceCall:
        """Global: AMCL's reinitialize_global_localization; around a pose: /initialpose."""
        if around is None:
            cli = self._reinit_cli
            return self._queue("reinitialize_global_localization", cli.service_is_ready,
                               lambda: cli.call_async(Empty.Request()))
        return self.set_initial_pose(around, std_xy, std_yaw)

    def set_initial_pose(self, pose: Pose2D, std_xy: float = 0.25, std_yaw: float = 0.25) -> ServiceCall:
        """Publish ``initialpose`` (map frame, given standard deviations) once AMCL listens."""
        pub = self._initialpose_pub

        def send():
            msg = PoseWithCovarianceStamped()
            msg.header.frame_id = self._p["map_frame"]
            msg.header.stamp = self._stamp()
            msg.pose.pose.position.x = float(pose.x)
            msg.pose.pose.position.y = float(pose.y)
            o = msg.pose.pose.orientation
            o.x, o.y, o.z, o.w = quaternion_of_yaw(pose.yaw)
            cov = [0.0] * 36
            cov[0] = cov[7] = float(std_xy) ** 2
            cov[35] = float(std_yaw) ** 2
            msg.pose.covariance = cov
            pub.publish(msg)
            return None

        return self._queue("initialpose", lambda: pub.get_subscription_count() > 0, send)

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

        return self._queue("undock", ready, start, timeout=timeout_s + wait_dock_status_s)

    def _pump(self) -> None:
        """Periodic: send goals waiting for the server, fail stale goals, advance service calls."""
        now = self.now()
        with self._lock:
            waiting = [g for g in self._goals.values()
                       if not g.sent and not g.status.done]
            stale = [g for g in self._goals.values()
                     if g.status is GoalStatus.PENDING and
                     now - g.sent_at > float(self._p["goal_accept_timeout_s"])]
            pending = list(self._pending)
        if waiting and self._nav.server_is_ready():
            with self._lock:  # re-checked under the lock: a goal preempted meanwhile is never sent
                for g in waiting:
                    if not g.sent and not g.status.done:
                        self._send_goal(g)
        for g in stale:
            with self._lock:
                if g.status is GoalStatus.PENDING:
                    g.status = GoalStatus.FAILED
                    self.node.get_logger().warning(
                        f"goal {g.goal_id}: {'not accepted' if g.sent else 'no Nav2 server'} in time")
        for p in pending:
            self._advance(p)
        with self._lock:
            self._pending = [p for p in self._pending if not p.call.done]

    # ================================================================== observations
    def _on_tf(self, msg, static: bool) -> None:
        buf = self._tf_own
        for t in msg.transforms:
            try:
                stamp = t.header.stamp.sec + t.header.stamp.nanosec * 1e-9
                tr, r = t.transform.translation, t.transform.rotation
                buf.set_transform(t.header.frame_id, t.child_frame_id, stamp,
                                  (tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w), static=static)
            except ValueError:
                self.node.get_logger().warning("bad transform ignored", throttle_duration_sec=5.0)

    def lookup_transform(self, target: str, source: str,
                         stamp: Optional[float] = None) -> Optional[Transform]:
        """Pose of frame ``source`` in ``target`` at ROS time ``stamp`` (None: latest)."""
        if self._tf2_buffer is not None:
            try:
                when = Time() if stamp is None else Time(nanoseconds=int(stamp * 1e9))
                ts = self._tf2_buffer.lookup_transform(target, source, when)
            except Exception:  # noqa: BLE001 - tf2 lookup/extrapolation errors
                return None
            tr, r = ts.transform.translation, ts.transform.rotation
            st = ts.header.stamp.sec + ts.header.stamp.nanosec * 1e-9
            return Transform((tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w), st)
        if self._tf_own is not None:
            return self._tf_own.lookup(target, source, stamp)
        return None

    def _on_amcl(self, msg: PoseWithCovarianceStamped) -> None:
        with self._lock:
            self._amcl = msg

    def pose_estimate(self) -> Optional[PoseEstimate]:
        """TF map -> base_link (latest); amcl_pose when TF has none. None while neither."""
        tf = self.lookup_transform(self._p["map_frame"], self._p["base_frame"])
        with self._lock:
            amcl = self._amcl
            scan, grid = self._scan, self._grid
        cov = None
        if amcl is not None:
            cov = np.asarray(amcl.pose.covariance, dtype=float).reshape(6, 6)
        if tf is not None:
            pose = Pose2D(tf.translation[0], tf.translation[1], tf.yaw)
            stamp = tf.stamp
        elif amcl is not None:
            stamp = amcl.header.stamp.sec + amcl.header.stamp.nanosec * 1e-9
            p, o = amcl.pose.pose.position, amcl.pose.pose.orientation
            pose = Pose2D(p.x, p.y, yaw_of_quaternion((o.x, o.y, o.z, o.w)))
        else:
            return None
        health, localized = self.health_fn(pose, cov, scan, grid)
        if tf is None and self.now() - stamp > float(self._p["pose_max_age_s"]):
            localized = False  # a stale amcl_pose without TF: not to be trusted
        return PoseEstimate(pose, float(health), bool(localized), float(stamp))

    def _on_kidnap(self, msg) -> None:
        value = bool(msg.is_kidnapped) if hasattr(msg, "is_kidnapped") else bool(msg.data)
        with self._lock:
            self._kidnapped = value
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
        r = np.asarray(msg.ranges, dtype=float)
        valid = valid_beams(r, msg.range_min, msg.range_max)
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        clearance = float("inf")
        off = self.lookup_transform(self._p["base_frame"], msg.header.frame_id) \
            if msg.header.frame_id else None
        if valid.any():
            ang = msg.angle_min + msg.angle_increment * np.arange(r.size)
            if off is not None:  # clearance from the robot centre, not the lidar
                yaw = off.yaw
                a = ang[valid] + yaw
                x = off.translation[0] + r[valid] * np.cos(a)
                y = off.translation[1] + r[valid] * np.sin(a)
                clearance = float(np.min(np.hypot(x, y)))
            else:
                clearance = float(np.min(r[valid]))
        sensor = Pose2D(off.translation[0], off.translation[1], off.yaw) if off is not None else Pose2D(0.0, 0.0, 0.0)
        at = self.lookup_transform(self._p["map_frame"], self._p["base_frame"], stamp)
        view = ScanView(r, float(msg.angle_min), float(msg.angle_increment), float(msg.range_min),
                        float(msg.range_max), sensor, stamp,
                        None if at is None else Pose2D(at.translation[0], at.translation[1], at.yaw))
        with self._lock:
            self._scan = view
            self._scan_summary = ScanSummary(clearance, stamp)

    def scan_summary(self) -> Optional[ScanSummary]:
        with self._lock:
            return self._scan_summary

    def _on_map(self, msg: RosOccupancyGrid) -> None:
        info = msg.info
        try:
            grid = GridView.from_data(msg.data, info.width, info.height, info.resolution,
                                      (info.origin.position.x, info.origin.position.y))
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
        msg = PointCloud2()
        msg.header.frame_id = self._p["map_frame"]
        msg.header.stamp = self._stamp()
        msg.height = 1
        msg.width = int(xyz.shape[0])
        msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                      for i, n in enumerate("xyz")]
        msg.is_bigendian = False
        msg.point_step = 12
        msg.row_step = 12 * msg.width
        msg.is_dense = True
        msg.data = xyz.astype("<f4").tobytes()
        self._cloud_pub.publish(msg)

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
            with self._lock:
                for p in self._pending:
                    if not p.call.done:
                        p.call.fail("shutdown")
                self._pending = []

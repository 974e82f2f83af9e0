"""The simulator served over ROS 2: a lightweight stand-in for Nav2 + AMCL + the TurtleBot4.

Owns :class:`SimRosServer`: one rclpy node over a :class:`mission.sim.backend.SimBackend` that
behaves like a stock TurtleBot4 with Nav2 and AMCL for the adapter
(:class:`mission.ros.adapter.RosRobot`), paced on ``/clock``. Names are relative (``/clock``
aside), so a namespace (and the ``/tf`` remaps) applies as on a namespaced robot.

- ``/clock`` (rosgraph_msgs/Clock): the sim time, advanced in steps of ``SimParams.dt`` at a
  real-time factor ``rtf`` (1 = real time; the sim waits, paused at t = 0, until a node
  subscribes to ``/clock``, i.e. a ``use_sim_time`` mission is up);
- Nav2 (:mod:`mission.ros.sim_nav2`): ``navigate_to_pose``, the behaviour servers, the costmap /
  AMCL services and the lifecycle states, the navigation part optionally late
  (``nav2_delay_s`` of sim time, as a Nav2 still coming up);
- ``cmd_vel_nav`` (the velocity smoother's input, TwistStamped or Twist) drives the base: it
  stands for the smoother and the collision monitor (contact is judged on the true trajectory);
- AMCL: ``initialpose`` relocalizes around the pose; like a stock AMCL with
  ``set_initial_pose: false``, no ``amcl_pose`` and no map -> odom until an initial pose came
  (unless ``amcl_needs_initial_pose`` is off); ``amcl_pose`` is transient local with covariance
  std = (1 - health) x 0.5 m / rad, so the adapter's covariance health reads the sim's back;
- ``tf`` (map -> odom from the estimate, odom -> base_link from the odometry), ``tf_static``
  (base_link -> rplidar_link as on the robot, base_link -> the camera's x-forward frame), ``map`` (transient local),
  ``scan`` (best effort), ``dock_status`` (never docked); ``kidnap_status`` only with
  ``kidnap_status=True`` (the stock TurtleBot4 republisher does not relay it);
- the camera, only with ``camera="rendered"``: RGB preview + aligned depth on
  ``oakd/rgb/preview/image_raw`` and ``oakd/stereo/image_raw`` (+ camera_info), stamped at
  capture and published after the sim camera's latency, rendered by
  ``mission.sim.render.render_rgbd`` where present, else by ``perception.synthetic.render_scene``
  (cones only); the mission's own perception turns them into gate observations (the sim's
  internal geometric camera is off);
- ``cone_mission/constraints``: the mission's constraint cloud becomes the simulated
  navigation server's obstacles (each point a small cone of no rule), as Nav2's obstacle
  layer marks it.

It writes the same run folder as ``cone-mission sim`` (mission.runfolder.RunRecorder, judged
by mission.judge): the true trajectory, obstacles, events, summary; the tree's ticks come
from the mission process (``cone-mission robot --out``).
"""
from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from rclpy.callback_groups import ReentrantCallbackGroup

from geometry_msgs.msg import PoseWithCovarianceStamped, Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid as RosOccupancyGrid
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, LaserScan, PointCloud2

from behaviours.robot import PlanningConstraints
from localization import se2
from mission.mcap.topics import CAMERA_FRAME, LASER_FRAME
from mission.ros import qos
from mission.ros.messages import (clock_msg, cloud_xy, covariance_std, kidnap_status, kidnap_type,
                                  laser_scan, pose2d_of, pose_with_covariance, time_msg,
                                  transform_stamped, twist_of)
from mission.ros.perception import array_to_image
from mission.ros.sim_nav2 import SimNav2
from planning.geometry import Pose2D
from planning.rules import Cone

from tf2_msgs.msg import TFMessage

try:
    from irobot_create_msgs.msg import DockStatus
except ImportError:
    DockStatus = None

log = logging.getLogger("cone_mission.sim_ros")

MAX_CATCH_UP_S = 0.1  # wall s the loop may fall behind its real-time factor and still catch up


def pace(start_wall: float, t: float, rtf: float, now: float) -> tuple[float, float]:
    """The sim loop's pacing: (start_wall, wall s to sleep) after a step to sim time ``t`` (s)
    at ``now`` (wall s), where the loop began at ``start_wall`` and runs ``rtf`` sim s a wall s.

    Ahead: sleep until ``t`` is due. Behind by up to MAX_CATCH_UP_S: no sleep (it catches up).
    Further behind (a stall): ``start_wall`` moves on so that it is that far behind, and the
    loop goes on at ``rtf`` from there. Catching up a stall step by step would run sim time
    many times faster than asked and pass clients' ROS-time deadlines before their answers
    arrive (locally a Wait's 6 s of ROS-time deadline went by in 0.4 s of wall time)."""
    ahead = start_wall + t / rtf - now
    if ahead < -MAX_CATCH_UP_S:
        start_wall -= ahead + MAX_CATCH_UP_S
    return start_wall, max(ahead, 0.0)


class SimRosServer:
    """The simulator as ROS 2 nodes. Call :meth:`run` (blocking) or :meth:`start` (a thread).

    rtf: real-time factor of the sim loop (sim seconds per wall second), at most: after a
         stall of more than MAX_CATCH_UP_S it goes on at the factor, not faster.
    camera: "rendered" (images) or "none".
    wait_for_clock_s: how long to stay paused at t = 0 for a /clock subscriber (wall s).
    stop_on_goal: end once a NavigateToPose goal at the scenario's goal succeeded.
    lockstep: never run more than ``max_lead_s`` of sim time ahead of the mission's last tick
              (its ``/cone_mission/tree`` message), so a slow or starved mission process sees
              the world as often as in real time (waits at most ``lockstep_wait_s`` wall s).
    """

    def __init__(self, backend, scenario, grid, node, out_dir: Optional[Path] = None,
                 rtf: float = 1.0, camera: str = "rendered", wait_for_clock_s: float = 60.0,
                 stop_on_goal: bool = True, wall_limit_s: Optional[float] = None,
                 render_rng_seed: int = 0, lockstep: bool = False, max_lead_s: float = 0.25,
                 lockstep_wait_s: float = 5.0, nav2_delay_s: float = 0.0,
                 amcl_needs_initial_pose: bool = True, kidnap_status: bool = False,
                 stamped_cmd_vel: bool = True):
        self.backend, self.scenario, self.grid, self.node = backend, scenario, grid, node
        self.rtf = float(rtf)
        self.camera_mode = camera
        self.wait_for_clock_s = wait_for_clock_s
        self.stop_on_goal = stop_on_goal
        self.linger_s = 2.0  # sim s of /clock after the goal is reached
        self.lockstep, self.max_lead_s, self.lockstep_wait_s = lockstep, max_lead_s, lockstep_wait_s
        self._last_tick_t: Optional[float] = None
        self.nav2_delay_s = float(nav2_delay_s)
        self.amcl_initialized = not amcl_needs_initial_pose  # stock AMCL: set_initial_pose false
        self.publish_kidnap = kidnap_status  # stock TB4 republisher: kidnap_status not relayed
        self.lockstep_waits = 0
        self.wall_limit_s = wall_limit_s
        self.lock = threading.RLock()
        self.stop_event = threading.Event()
        self.reason = ""
        self.events: List[dict] = []
        self.trajectory: List[Tuple[float, float, float, float]] = []
        self.obstacle_rows: List[Tuple[float, int, float, float, float]] = []
        self.recorder = None
        if out_dir is not None:
            from mission.runfolder import RunRecorder

            self.recorder = RunRecorder(Path(out_dir), scenario, grid)
        self._rng = np.random.default_rng(render_rng_seed)
        group = ReentrantCallbackGroup()
        n = node
        self.clock_pub = n.create_publisher(Clock, "/clock", qos.COMMAND)  # global, as in a TB4 sim
        self.tf_pub = n.create_publisher(TFMessage, "/tf", qos.TF)
        self.tf_static_pub = n.create_publisher(TFMessage, "/tf_static", qos.TF_STATIC)
        self.amcl_pub = n.create_publisher(PoseWithCovarianceStamped, "amcl_pose", qos.LATCHED)
        self.map_pub = n.create_publisher(RosOccupancyGrid, "map", qos.LATCHED)
        self.scan_pub = n.create_publisher(LaserScan, "scan", qos.SENSOR)
        self.kidnap_pub = n.create_publisher(kidnap_type(), "kidnap_status", qos.SENSOR)
        self.dock_pub = n.create_publisher(DockStatus, "dock_status", qos.SENSOR) \
            if DockStatus is not None else None
        if camera == "rendered":
            self.rgb_pub = n.create_publisher(Image, "oakd/rgb/preview/image_raw", qos.SENSOR)
            self.depth_pub = n.create_publisher(Image, "oakd/stereo/image_raw", qos.SENSOR)
            self.info_pub = n.create_publisher(CameraInfo, "oakd/rgb/preview/camera_info", qos.SENSOR)
        # the velocity smoother's input stands for the whole chain (smoother, collision monitor)
        n.create_subscription(TwistStamped if stamped_cmd_vel else Twist, "cmd_vel_nav",
                              self._on_cmd_vel, qos.COMMAND, callback_group=group)
        n.create_subscription(PoseWithCovarianceStamped, "initialpose", self._on_initialpose,
                              qos.COMMAND, callback_group=group)
        n.create_subscription(PointCloud2, "cone_mission/constraints", self._on_constraints,
                              qos.COMMAND, callback_group=group)
        from std_msgs.msg import String

        n.create_subscription(String, "cone_mission/tree", self._on_tick, qos.STATE, callback_group=group)
        self.goal_results: List[Tuple[float, str, Pose2D]] = []
        self.nav2 = SimNav2(self, n, group)
        if self.nav2_delay_s <= 0:
            self.nav2.bring_up()
        self._camera_queue: List[Tuple[float, Image, Image, CameraInfo]] = []
        self._constraint_key: Optional[bytes] = None
        p = backend.params
        self.dt = p.dt
        self._next = {"tf": 0.0, "amcl": 0.0, "kidnap": 0.0, "camera": 0.0, "scan": 0.0}
        self._last_scan_stamp = -1.0
        self._renderer = self._pick_renderer() if camera == "rendered" else None
        self._publish_static()
        self._thread: Optional[threading.Thread] = None

    # ------------------------------------------------------------------ ROS inputs
    def _on_cmd_vel(self, msg) -> None:
        twist = twist_of(msg)
        with self.lock:
            self.backend.drive(float(twist.linear.x), float(twist.angular.z))

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        std_xy, std_yaw = covariance_std(msg)
        with self.lock:
            self.amcl_initialized = True
            self.backend.request_relocalization(pose2d_of(msg.pose.pose), max(std_xy, 1e-3),
                                                max(std_yaw, 1e-3))

    def _on_tick(self, msg) -> None:
        """The mission ticked (it publishes its tree each tick): remember the sim time."""
        with self.lock:
            self._last_tick_t = self.backend.time

    def _wait_for_mission(self, t: float) -> None:
        """Lock-step: hold the world while the mission's last tick is more than max_lead_s behind."""
        if not self.lockstep or self.reason:
            return  # (after the goal the mission stops ticking: the world only lingers)
        end = time.monotonic() + self.lockstep_wait_s
        waited = False
        while not self.stop_event.is_set() and time.monotonic() < end:
            with self.lock:
                last = self._last_tick_t
            if last is None or t - last <= self.max_lead_s:
                break  # (before its first tick the mission runs its start sequence: no waiting)
            if self.node.count_publishers("cone_mission/tree") == 0:
                break  # the mission is gone
            waited = True
            time.sleep(0.002)
        self.lockstep_waits += waited

    def _on_constraints(self, msg: PointCloud2) -> None:
        """The mission's constraint cloud -> the simulated Nav2's obstacles (as Nav2 marks it)."""
        pts = cloud_xy(msg)
        key = np.round(pts, 3).tobytes()
        if key == self._constraint_key:
            return
        self._constraint_key = key
        cones = tuple(Cone(float(x), float(y), "green") for x, y in pts)
        with self.lock:
            self.backend.set_planning_constraints(PlanningConstraints(cones=cones))

    # ------------------------------------------------------------------ outputs
    def _camera_model(self):
        cam = getattr(self.backend.camera, "model", None)
        if cam is None:
            from perception.camera import CameraModel

            cam = CameraModel()
        return cam

    def _publish_static(self) -> None:
        cam = self._camera_model()
        scan_mount = getattr(self.backend.params.lidar, "mount_x", 0.0)
        self.tf_static_pub.publish(TFMessage(transforms=[
            transform_stamped("base_link", LASER_FRAME, 0.0, Pose2D(scan_mount, 0.0, 0.0), 0.19),
            transform_stamped("base_link", CAMERA_FRAME, 0.0, Pose2D(cam.mount_x, cam.mount_y, 0.0), cam.mount_z),
        ]))
        g = self.grid
        msg = RosOccupancyGrid()
        msg.header.frame_id = "map"
        msg.info.resolution = float(g.resolution)
        msg.info.width, msg.info.height = int(g.width), int(g.height)
        msg.info.origin.position.x, msg.info.origin.position.y = float(g.origin[0]), float(g.origin[1])
        msg.info.origin.orientation.w = 1.0
        data = np.where(g.occupied, 100, np.where(g.free, 0, -1)).astype(np.int8)
        msg.data = data.reshape(-1).tolist()
        self.map_pub.publish(msg)

    def _publish(self, t: float) -> None:
        b = self.backend
        self.clock_pub.publish(clock_msg(t))
        est = b.pose_estimate()
        if t >= self._next["tf"] - 1e-9:
            self._next["tf"] = t + 0.05
            odom = b.odom_pose() if callable(b.odom_pose) else b.odom_pose
            tfs = [transform_stamped("odom", "base_link", t, odom)]
            if est is not None and self.amcl_initialized:
                tfs.append(transform_stamped("map", "odom", t, se2.compose(est.pose, se2.inverse(odom))))
            self.tf_pub.publish(TFMessage(transforms=tfs))
        if est is not None and self.amcl_initialized and t >= self._next["amcl"] - 1e-9:
            self._next["amcl"] = t + 0.5
            std = max(0.02, (1.0 - float(est.health)) * 0.5)
            self.amcl_pub.publish(pose_with_covariance(
                "map", time_msg(est.stamp if est.stamp > 0 else t), est.pose, std, std))
        if t >= self._next["kidnap"] - 1e-9:
            self._next["kidnap"] = t + 0.1
            if self.publish_kidnap:
                self.kidnap_pub.publish(kidnap_status(b.kidnapped(), t))
            if self.dock_pub is not None:
                d = DockStatus()
                d.header.stamp = time_msg(t)
                d.is_docked = False
                self.dock_pub.publish(d)
        scan = getattr(b, "last_scan", None)
        if scan is not None and scan.stamp != self._last_scan_stamp:
            self._last_scan_stamp = scan.stamp
            self.scan_pub.publish(laser_scan(LASER_FRAME, scan.stamp, scan.ranges, scan.angle_min,
                                             scan.angle_increment, scan.range_min, scan.range_max))
        if self._renderer is not None:
            rate = float(getattr(b.params.camera, "rate_hz", 10.0))
            if t >= self._next["camera"] - 1e-9:
                self._next["camera"] = t + 1.0 / rate
                self._capture(t)
            latency = float(getattr(b.params.camera, "latency_s", 0.0))
            due = [c for c in self._camera_queue if c[0] + latency <= t + 1e-9]
            self._camera_queue = [c for c in self._camera_queue if c[0] + latency > t + 1e-9]
            for _, rgb, depth, info in due:
                self.info_pub.publish(info)
                self.depth_pub.publish(depth)
                self.rgb_pub.publish(rgb)

    # ------------------------------------------------------------------ camera
    def _pick_renderer(self):
        try:
            from mission.sim.render import render_rgbd  # the sim world's OAK-D renderer
        except ImportError:
            render_rgbd = None
        if render_rgbd is not None:
            try:
                from mission.sim.render import obstacle_shapes
            except ImportError:
                obstacle_shapes = None

            def render(true_pose: Pose2D, t: float):
                obstacles = obstacle_shapes(self.scenario.obstacles, t) if obstacle_shapes else []
                return render_rgbd(self.grid, self.scenario.cones, obstacles, true_pose,
                                   self._camera_model(), self._rng)
            return render

        from perception.synthetic import SceneCone, render_scene

        def render_cones_only(true_pose: Pose2D, t: float):
            cam = self._camera_model()
            base = true_pose
            cones = []
            for c in self.scenario.cones:
                q = base.inverse_transform_point(c.x, c.y)
                x, y = q.x - cam.mount_x, q.y - cam.mount_y
                if 0.3 < x < 8.0 and abs(math.atan2(y, x)) < math.radians(40):
                    cones.append(SceneCone(x, y, c.colour))
            rgb, depth, _ = render_scene(cones, cam, rng=self._rng)
            return rgb, depth
        return render_cones_only

    def _capture(self, t: float) -> None:
        true_pose = self.backend.true_pose
        try:
            rgb, depth = self._renderer(true_pose, t)
        except Exception as err:  # noqa: BLE001 - a bad frame is skipped, not fatal
            log.warning("render failed: %s", err)
            return
        stamp = time_msg(t)
        rgb_msg = array_to_image(rgb, "bgr8")
        rgb_msg.header.stamp, rgb_msg.header.frame_id = stamp, CAMERA_FRAME
        depth_msg = array_to_image(np.ascontiguousarray(depth.astype(np.uint16)), "16UC1")
        depth_msg.header.stamp, depth_msg.header.frame_id = stamp, CAMERA_FRAME
        cam = self._camera_model()
        info = CameraInfo()
        info.header.stamp, info.header.frame_id = stamp, CAMERA_FRAME
        info.width, info.height = int(cam.width), int(cam.height)
        info.k = [float(cam.fx), 0.0, float(cam.cx), 0.0, float(cam.fy), float(cam.cy), 0.0, 0.0, 1.0]
        self._camera_queue.append((t, rgb_msg, depth_msg, info))

    # ------------------------------------------------------------------ the loop
    def _record(self) -> None:
        b = self.backend
        t, p = b.time, b.true_pose
        self.trajectory.append((t, p.x, p.y, p.yaw))
        states = b.obstacle_states()
        for oid, ox, oy, r in states:
            self.obstacle_rows.append((t, oid, ox, oy, r))
        if self.recorder is not None:
            est = b.pose_estimate()
            self.recorder.record_step(t, p, None if est is None else est.pose, states)

    def _emit(self, event: dict) -> None:
        self.events.append(event)
        if self.recorder is not None:
            self.recorder.record_event(event)

    def run(self) -> dict:
        """Step the world until the goal is reached, the time limit, a collision or :meth:`stop`."""
        b = self.backend
        wall0 = time.monotonic()
        with self.lock:
            self._publish(b.time)
        # paused at t = 0 until a use_sim_time node listens on /clock
        while (self.clock_pub.get_subscription_count() == 0 and not self.stop_event.is_set()
               and time.monotonic() - wall0 < self.wait_for_clock_s):
            with self.lock:
                self._publish(b.time)
            time.sleep(0.05)
        time.sleep(0.5)
        with self.lock:
            self._record()
        start_wall = time.monotonic()
        collisions = 0
        goal_t: Optional[float] = None
        while not self.stop_event.is_set():
            with self.lock:
                self.nav2.control_manoeuvres()
                b.step()
                t = b.time
                self._record()
                for event in b.drain_events():
                    if event.get("type") == "collision":
                        collisions += 1
                    self._emit(event)
                self.nav2.resolve_calls()
                if not self.nav2.up and t >= self.nav2_delay_s:
                    self.nav2.bring_up()
                self._publish(t)
            if self.reason == "goal_reached":
                # keep /clock running a little: the mission's tree ticks on sim time and must
                # see the result to end
                if goal_t is None:
                    goal_t = t
                elif t - goal_t >= self.linger_s:
                    break
            if collisions:
                self.reason = "collision_stop"
                break
            if t >= self.scenario.time_limit:
                self.reason = "time_limit"
                break
            if self.wall_limit_s is not None and time.monotonic() - wall0 > self.wall_limit_s:
                self.reason = "wall_limit"
                break
            start_wall, pause = pace(start_wall, t, self.rtf, time.monotonic())
            time.sleep(pause)  # 0 when behind: still lets the servers' and DDS threads run
            self._wait_for_mission(t)
        self.reason = self.reason or "stopped"
        self.wall_time_s = time.monotonic() - start_wall
        return self.summary()

    def start(self) -> "SimRosServer":
        self._thread = threading.Thread(target=self.run, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self.stop_event.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)

    def summary(self) -> dict:
        """SPEC section 3 summary, judged on the true trajectory; written to the run folder."""
        from mission.judge import judge_run

        b = self.backend
        traj = np.asarray(self.trajectory, dtype=float).reshape(-1, 4)
        obstacles = np.asarray(self.obstacle_rows, dtype=float).reshape(-1, 5)
        verdict = judge_run(traj, self.scenario, self.grid, obstacles)
        steps = np.hypot(np.diff(traj[:, 1]), np.diff(traj[:, 2])) if len(traj) > 1 else np.zeros(0)
        kidnaps = sum(1 for e in self.events if e.get("type") == "kidnap")
        goal_reached = self.reason == "goal_reached"
        summary = {
            "success": bool(goal_reached and verdict.collisions == 0 and verdict.cone_violations == 0),
            "reason": self.reason,
            "sim_time_s": round(b.time, 3),
            "wall_time_s": round(getattr(self, "wall_time_s", 0.0), 3),
            "path_length_m": round(float(steps[steps < 0.5].sum()), 3),
            "collisions": int(verdict.collisions),
            "cone_violations": int(verdict.cone_violations),
            "gates_passed": int(verdict.gates_passed),
            "kidnaps": kidnaps,
            "ticks": 0,  # the tree ticks in the mission process (its --out folder)
            "seed": int(getattr(b, "seed", 0)),
            "realtime_factor": self.rtf,
            "final_distance_to_goal_m": round(b.true_pose.distance_to(self.scenario.goal), 3),
            "backend": "sim-ros",
            "lockstep_waits": int(self.lockstep_waits),
        }
        if self.recorder is not None:
            for event in verdict.events:
                self.recorder.record_event(event)
            self.recorder.finish(summary)
        return summary

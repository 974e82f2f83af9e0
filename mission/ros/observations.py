"""What the adapter reads from the robot's topics, turned into the port's types: TF lookups
(tf2_ros where installed, else :class:`mission.ros.tf_buffer.SimpleTfBuffer` over ``/tf`` and
``/tf_static``), the pose from TF or ``amcl_pose``, the scan and the map.

Frames: REP-105 (``map``, ``odom``, ``base_link``); poses in the map frame; the scan's
clearance measured from the robot centre (base_link), not from the lidar.
"""
from __future__ import annotations

from typing import Callable, Optional, Tuple

import numpy as np

from rclpy.time import Time

from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import LaserScan

from behaviours.robot import ScanSummary
from localization.scan import STRIP_MARGIN_M, valid_beams
from mission.ros import qos
from mission.ros.constraints import GridView
from mission.ros.health import ScanView
from mission.ros.messages import pose2d_of, seconds
from mission.ros.tf_buffer import SimpleTfBuffer, Transform
from planning.geometry import Pose2D

ROBOT_RADIUS_M = 0.175  # TurtleBot4 (Create3) footprint radius, for the free strips of ScanSummary

try:
    import tf2_ros  # type: ignore
except ImportError:
    tf2_ros = None
try:
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

#: lookup(target, source, stamp or None) -> Transform or None
Lookup = Callable[[str, str, Optional[float]], Optional[Transform]]


class TfListener:
    """TF for the adapter. ``/tf`` and ``/tf_static`` are subscribed by their absolute names, as
    tf2 does; a namespaced robot remaps them (``-r /tf:=tf -r /tf_static:=tf_static``)."""

    def __init__(self, node, callback_group):
        self.node = node
        self._own: Optional[SimpleTfBuffer] = None
        self._tf2 = None
        if tf2_ros is not None:
            self._tf2 = tf2_ros.Buffer()
            self._listener = tf2_ros.TransformListener(self._tf2, node, spin_thread=False)
        elif TFMessage is not None:
            self._own = SimpleTfBuffer(cache_s=10.0)
            node.create_subscription(TFMessage, "/tf", lambda m: self._on_tf(m, False), qos.TF,
                                     callback_group=callback_group)
            node.create_subscription(TFMessage, "/tf_static", lambda m: self._on_tf(m, True),
                                     qos.TF_STATIC, callback_group=callback_group)
        else:
            node.get_logger().warning("neither tf2_ros nor tf2_msgs: pose from amcl_pose only")

    def _on_tf(self, msg, static: bool) -> None:
        for t in msg.transforms:
            try:
                tr, r = t.transform.translation, t.transform.rotation
                self._own.set_transform(t.header.frame_id, t.child_frame_id, seconds(t.header.stamp),
                                        (tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w), static=static)
            except ValueError:
                self.node.get_logger().warning("bad transform ignored", throttle_duration_sec=5.0)

    def lookup(self, target: str, source: str, stamp: Optional[float] = None) -> Optional[Transform]:
        """Pose of frame ``source`` in ``target`` at ROS time ``stamp`` (None: latest)."""
        if self._tf2 is not None:
            try:
                when = Time() if stamp is None else Time(nanoseconds=int(stamp * 1e9))
                ts = self._tf2.lookup_transform(target, source, when)
            except Exception:  # noqa: BLE001 - tf2 lookup/extrapolation errors
                return None
            tr, r = ts.transform.translation, ts.transform.rotation
            return Transform((tr.x, tr.y, tr.z), (r.x, r.y, r.z, r.w), seconds(ts.header.stamp))
        if self._own is not None:
            return self._own.lookup(target, source, stamp)
        return None


def pose_of(tf: Optional[Transform],
            amcl: Optional[PoseWithCovarianceStamped]) -> Optional[Tuple[Pose2D, float]]:
    """(pose in the map, stamp s): TF map -> base_link first, else the amcl_pose; None: neither."""
    if tf is not None:
        return tf.pose2d(), tf.stamp
    if amcl is not None:
        return pose2d_of(amcl.pose.pose), seconds(amcl.header.stamp)
    return None


def covariance_of(amcl: Optional[PoseWithCovarianceStamped]) -> Optional[np.ndarray]:
    """The 6x6 covariance of an amcl_pose (None without one)."""
    if amcl is None:
        return None
    return np.asarray(amcl.pose.covariance, dtype=float).reshape(6, 6)


def scan_view_of(msg: LaserScan, lookup: Lookup, base_frame: str,
                 map_frame: str) -> Tuple[ScanView, ScanSummary]:
    """A LaserScan as the health's :class:`ScanView` (lidar pose in base_link, robot pose at the
    scan's stamp, from TF) and the manoeuvres' :class:`ScanSummary` (clearance from base_link)."""
    r = np.asarray(msg.ranges, dtype=float)
    valid = valid_beams(r, msg.range_min, msg.range_max)
    stamp = seconds(msg.header.stamp)
    off = lookup(base_frame, msg.header.frame_id, None) if msg.header.frame_id else None
    sensor = off.pose2d() if off is not None \
        else Pose2D(0.0, 0.0, 0.0)
    clearance = float("inf")
    hits = np.empty((0, 2))
    if valid.any():
        ang = msg.angle_min + msg.angle_increment * np.arange(r.size)
        a = ang[valid] + sensor.yaw
        x = sensor.x + r[valid] * np.cos(a)
        y = sensor.y + r[valid] * np.sin(a)
        clearance = float(np.min(np.hypot(x, y)))
        hits = np.column_stack([x, y])
    at = lookup(map_frame, base_frame, stamp)
    view = ScanView(r, float(msg.angle_min), float(msg.angle_increment), float(msg.range_min),
                    float(msg.range_max), sensor, stamp,
                    None if at is None else at.pose2d())
    return view, ScanSummary(clearance, stamp, hits=lambda: hits, range_max=float(msg.range_max),
                             strip_half_width_m=ROBOT_RADIUS_M + STRIP_MARGIN_M)


def grid_of(msg) -> GridView:
    """nav_msgs/OccupancyGrid -> GridView (ValueError on inconsistent data)."""
    info = msg.info
    return GridView.from_data(msg.data, info.width, info.height, info.resolution,
                              (info.origin.position.x, info.origin.position.y))

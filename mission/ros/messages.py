"""Building and reading the standard ROS 2 messages the project exchanges, in one place for
the adapter, sim-ros and the test fakes: times, transforms, poses with covariance, velocity
commands, laser scans, point clouds, kidnap status.

Units and frames: seconds, metres, radians; poses (x, y, yaw) in the message's frame.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TransformStamped, Twist, TwistStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan, PointCloud2, PointField
from std_msgs.msg import Bool

from mission.ros.tf_buffer import quaternion_of_yaw, yaw_of_quaternion
from planning.geometry import Pose2D

try:
    from irobot_create_msgs.msg import KidnapStatus
except ImportError:  # std_msgs/Bool on kidnap_status stands in for it
    KidnapStatus = None


def time_msg(t: float) -> TimeMsg:
    """builtin_interfaces/Time of ``t`` seconds (t >= 0)."""
    msg = TimeMsg()
    msg.sec = int(math.floor(t))
    msg.nanosec = min(999_999_999, int(round((t - math.floor(t)) * 1e9)))
    return msg


def seconds(stamp) -> float:
    """A builtin_interfaces/Time (e.g. ``header.stamp``) in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_msg(t: float) -> Clock:
    msg = Clock()
    msg.clock = time_msg(t)
    return msg


def pose2d_of(pose) -> Pose2D:
    """geometry_msgs/Pose -> Pose2D (x, y, yaw about z)."""
    p, o = pose.position, pose.orientation
    return Pose2D(p.x, p.y, yaw_of_quaternion((o.x, o.y, o.z, o.w)))


def _set_pose(target, pose: Pose2D, z: float = 0.0) -> None:
    target.position.x, target.position.y, target.position.z = float(pose.x), float(pose.y), float(z)
    o = target.orientation
    o.x, o.y, o.z, o.w = quaternion_of_yaw(pose.yaw)


def transform_stamped(parent: str, child: str, t: float, pose: Pose2D, z: float = 0.0) -> TransformStamped:
    """The transform of ``child`` in ``parent`` at time ``t``: planar pose at height ``z`` (m)."""
    ts = TransformStamped()
    ts.header.frame_id = parent
    ts.header.stamp = time_msg(t)
    ts.child_frame_id = child
    tr = ts.transform.translation
    tr.x, tr.y, tr.z = float(pose.x), float(pose.y), float(z)
    r = ts.transform.rotation
    r.x, r.y, r.z, r.w = quaternion_of_yaw(pose.yaw)
    return ts


def pose_stamped(frame: str, stamp: TimeMsg, pose: Pose2D) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    _set_pose(msg.pose, pose)
    return msg


def pose_with_covariance(frame: str, stamp: TimeMsg, pose: Pose2D, std_xy: float,
                         std_yaw: float) -> PoseWithCovarianceStamped:
    """A PoseWithCovarianceStamped with variances std_xy^2 (x, y) and std_yaw^2 (yaw)."""
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    _set_pose(msg.pose.pose, pose)
    cov = [0.0] * 36
    cov[0] = cov[7] = float(std_xy) ** 2
    cov[35] = float(std_yaw) ** 2
    msg.pose.covariance = cov
    return msg


def covariance_std(msg: PoseWithCovarianceStamped, default: float = 0.25) -> tuple[float, float]:
    """(std_xy, std_yaw) of a PoseWithCovarianceStamped (the larger of x and y)."""
    cov = list(msg.pose.covariance)
    if len(cov) != 36:
        return default, default
    return math.sqrt(max(cov[0], cov[7], 1e-12)), math.sqrt(max(cov[35], 1e-12))


def velocity_command(v: float, w: float, stamped: bool = False, frame: str = "base_link",
                     stamp: Optional[TimeMsg] = None):
    """geometry_msgs/Twist, or TwistStamped in ``frame``: v forward (m/s), w about z (rad/s)."""
    if stamped:
        msg = TwistStamped()
        if stamp is not None:
            msg.header.stamp = stamp
        msg.header.frame_id = frame
        twist = msg.twist
    else:
        msg = twist = Twist()
    twist.linear.x = float(v)
    twist.angular.z = float(w)
    return msg


def twist_of(msg) -> Twist:
    """The Twist of a Twist or TwistStamped."""
    return msg.twist if isinstance(msg, TwistStamped) else msg


def laser_scan(frame: str, t: float, ranges: Sequence[float], angle_min: float,
               angle_increment: float, range_min: float, range_max: float) -> LaserScan:
    msg = LaserScan()
    msg.header.frame_id = frame
    msg.header.stamp = time_msg(t)
    msg.angle_min = float(angle_min)
    msg.angle_increment = float(angle_increment)
    msg.angle_max = float(angle_min + angle_increment * (len(ranges) - 1))
    msg.range_min, msg.range_max = float(range_min), float(range_max)
    msg.ranges = [float(r) for r in np.asarray(ranges, dtype=float)]
    return msg


def point_cloud_xyz(frame: str, stamp: TimeMsg, xyz: np.ndarray) -> PointCloud2:
    """A dense PointCloud2 of float32 x, y, z (N, 3)."""
    xyz = np.asarray(xyz, dtype="<f4").reshape(-1, 3)
    msg = PointCloud2()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    msg.height = 1
    msg.width = int(xyz.shape[0])
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, n in enumerate("xyz")]
    msg.is_bigendian = False
    msg.point_step = 12
    msg.row_step = 12 * msg.width
    msg.is_dense = True
    msg.data = xyz.tobytes()
    return msg


def cloud_xy(msg: PointCloud2) -> np.ndarray:
    """The (x, y) of a PointCloud2 whose first two fields are float32 x and y: (N, 2)."""
    if msg.point_step < 8 or msg.width * msg.height == 0:
        return np.zeros((0, 2))
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
    return np.ascontiguousarray(raw[:, :8]).view("<f4").reshape(-1, 2).astype(float)


def kidnap_type():
    """The kidnap_status message type: irobot_create_msgs/KidnapStatus, else std_msgs/Bool."""
    return KidnapStatus if KidnapStatus is not None else Bool


def kidnap_status(lifted: bool, t: float = 0.0):
    if KidnapStatus is None:
        return Bool(data=bool(lifted))
    msg = KidnapStatus()
    msg.header.stamp = time_msg(t)
    msg.is_kidnapped = bool(lifted)
    return msg


def is_kidnapped(msg) -> bool:
    """KidnapStatus.is_kidnapped, or std_msgs/Bool.data."""
    return bool(msg.is_kidnapped) if hasattr(msg, "is_kidnapped") else bool(msg.data)

"""The fast CDR packers give the same bytes as mcap-ros2-support's encoder for the same message."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mission.mcap import cdr
from mission.mcap.writer import Encoder, stamp

ENC = Encoder()


def q(yaw):
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def pose(x, y, yaw):
    return {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q(yaw)}


def same(type_name, message, packed):
    assert packed == ENC.encode(type_name, message)


@pytest.mark.parametrize("t", [0.0, 1.5, 12.000000001, 3601.25])
def test_clock_and_string(t):
    same("rosgraph_msgs/msg/Clock", {"clock": stamp(t)}, cdr.clock(t))
    same("std_msgs/msg/String", {"data": f"é {t}"}, cdr.string(f"é {t}"))
    same("std_msgs/msg/String", {"data": ""}, cdr.string(""))


def test_negative_times_clamp_to_zero():
    assert cdr.clock(-1.0) == cdr.clock(0.0)


def test_tf_message():
    tfs = [cdr.planar_transform("map", "odom", 1.25, 1.0, -2.0, 0.4, 0.19),
           ("odom", "base_link_frame", 1.3, 0.5, 0.25, 0.0, 0.1, 0.2, 0.3, 0.9)]
    msg = {"transforms": [
        {"header": {"stamp": stamp(1.25), "frame_id": "map"}, "child_frame_id": "odom",
         "transform": {"translation": {"x": 1.0, "y": -2.0, "z": 0.19}, "rotation": q(0.4)}},
        {"header": {"stamp": stamp(1.3), "frame_id": "odom"}, "child_frame_id": "base_link_frame",
         "transform": {"translation": {"x": 0.5, "y": 0.25, "z": 0.0},
                       "rotation": {"x": 0.1, "y": 0.2, "z": 0.3, "w": 0.9}}}]}
    same("tf2_msgs/msg/TFMessage", msg, cdr.tf_message(tfs))
    same("tf2_msgs/msg/TFMessage", {"transforms": []}, cdr.tf_message([]))


def test_odometry_and_pose_with_covariance():
    cov = list(np.arange(36.0) / 7)
    same("nav_msgs/msg/Odometry",
         {"header": {"stamp": stamp(2.0), "frame_id": "odom"}, "child_frame_id": "base_link",
          "pose": {"pose": pose(1.0, 2.0, -0.3), "covariance": cov},
          "twist": {"twist": {"linear": {"x": 0.25}, "angular": {"z": -0.5}}}},
         cdr.odometry(2.0, "odom", "base_link", 1.0, 2.0, -0.3, 0.25, -0.5, pose_covariance=cov))
    same("geometry_msgs/msg/PoseWithCovarianceStamped",
         {"header": {"stamp": stamp(3.5), "frame_id": "map"}, "pose": {"pose": pose(-1.0, 4.0, 2.0), "covariance": cov}},
         cdr.pose_with_covariance_stamped(3.5, "map", -1.0, 4.0, 2.0, cov))
    with pytest.raises(ValueError, match="36"):
        cdr.pose_with_covariance_stamped(0.0, "map", 0, 0, 0, [1.0, 2.0])


def test_laser_scan():
    ranges = np.linspace(0.2, 11.0, 360)
    ranges[7] = np.inf
    same("sensor_msgs/msg/LaserScan",
         {"header": {"stamp": stamp(0.2), "frame_id": "rplidar_link"}, "angle_min": -math.pi,
          "angle_max": float(np.float32(-math.pi + 359 * (2 * math.pi / 360))),
          "angle_increment": 2 * math.pi / 360, "time_increment": 0.0, "scan_time": 0.2, "range_min": 0.15,
          "range_max": 12.0, "ranges": [float(r) for r in ranges.astype(np.float32)], "intensities": []},
         cdr.laser_scan(0.2, "rplidar_link", -math.pi, 2 * math.pi / 360, ranges, 0.15, 12.0, scan_time=0.2))


@pytest.mark.parametrize("points", [np.zeros((0, 2)), np.array([[1.0, 2.0]]), np.array([[0, 0], [1, 0], [1, 1.0]])])
def test_path(points):
    n = len(points)
    yaws = [0.0] * n
    if n > 1:
        d = np.diff(points, axis=0)
        yaws = list(np.arctan2(d[:, 1], d[:, 0])) + [float(np.arctan2(d[-1, 1], d[-1, 0]))]
    same("nav_msgs/msg/Path",
         {"header": {"stamp": stamp(4.0), "frame_id": "map"},
          "poses": [{"header": {"stamp": stamp(4.0), "frame_id": "map"}, "pose": pose(float(x), float(y), a)}
                    for (x, y), a in zip(points.tolist(), yaws)]},
         cdr.path(4.0, "map", points))


def test_occupancy_grid_image_camera_info():
    cells = np.array([[0, 100, -1], [0, 0, 100]], dtype=np.int8)
    same("nav_msgs/msg/OccupancyGrid",
         {"header": {"stamp": stamp(0.0), "frame_id": "map"},
          "info": {"map_load_time": stamp(0.0), "resolution": 0.05, "width": 3, "height": 2,
                   "origin": pose(-1.0, -2.0, 0.0)}, "data": cells.reshape(-1).tolist()},
         cdr.occupancy_grid(0.0, "map", 0.05, 3, 2, -1.0, -2.0, cells))
    with pytest.raises(ValueError, match="6 cells"):
        cdr.occupancy_grid(0.0, "map", 0.05, 3, 2, 0, 0, np.zeros(5))
    bgr = np.random.default_rng(1).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    same("sensor_msgs/msg/Image", {"header": {"stamp": stamp(1.0), "frame_id": "cam"}, "height": 4, "width": 5,
                                   "encoding": "bgr8", "step": 15, "data": bgr.tobytes()},
         cdr.image(1.0, "cam", bgr, "bgr8"))
    depth = np.arange(12, dtype=">u2").reshape(3, 4)  # big-endian input is written little endian
    same("sensor_msgs/msg/Image", {"header": {"stamp": stamp(1.0), "frame_id": "cam"}, "height": 3, "width": 4,
                                   "encoding": "16UC1", "step": 8, "data": depth.astype("<u2").tobytes()},
         cdr.image(1.0, "cam", depth, "16UC1"))
    same("sensor_msgs/msg/CameraInfo",
         {"header": {"stamp": stamp(1.0), "frame_id": "cam"}, "height": 400, "width": 400,
          "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": [322.0, 0, 200, 0, 429.4, 200, 0, 0, 1],
          "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1], "p": [322.0, 0, 200, 0, 0, 429.4, 200, 0, 0, 0, 1, 0]},
         cdr.camera_info(1.0, "cam", 400, 400, 322.0, 429.4, 200.0, 200.0))


def test_marker_array():
    ms = [{"t": 2.0, "frame_id": "map", "ns": "cones", "id": 3, "type": cdr.CYLINDER, "position": (1.0, 2.0, 0.09),
           "yaw": 0.3, "scale": (0.15, 0.15, 0.18), "color": (1.0, 0.0, 0.0, 0.9), "lifetime": 2.5},
          {"t": 2.5, "ns": "ring", "id": 4, "type": cdr.LINE_STRIP, "points": [(0, 0), (1, 1), (2, 0)],
           "text": "T4", "frame_locked": True},
          {"t": 3.0, "ns": "gone", "id": 5, "action": cdr.DELETE}]

    def as_dict(m):
        x, y, z = m.get("position", (0, 0, 0))
        lt = int(round(m.get("lifetime", 0) * 1e9))
        return {"header": {"stamp": stamp(m["t"]), "frame_id": m.get("frame_id", "map")}, "ns": m["ns"],
                "id": m["id"], "type": m.get("type", cdr.CUBE), "action": m.get("action", cdr.ADD),
                "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": q(m.get("yaw", 0.0))},
                "scale": dict(zip("xyz", m.get("scale", (1, 1, 1)))), "color": dict(zip("rgba", m.get("color", (1, 1, 1, 1)))),
                "lifetime": {"sec": lt // 10**9, "nanosec": lt % 10**9}, "frame_locked": m.get("frame_locked", False),
                "points": [{"x": p[0], "y": p[1], "z": 0.0} for p in m.get("points", [])], "text": m.get("text", "")}
    same("visualization_msgs/msg/MarkerArray", {"markers": [as_dict(m) for m in ms]}, cdr.marker_array(ms))
    same("visualization_msgs/msg/MarkerArray", {"markers": []}, cdr.marker_array([]))

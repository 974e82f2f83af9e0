"""Fast CDR packing of the messages a run writes every sim step or scan.

mcap-ros2-support's encoder (:class:`mission.mcap.writer.Encoder`) handles any shipped type
but walks every field in Python (a 360-beam LaserScan costs about a millisecond); the
messages written tens of times per sim second are packed here with ``struct`` and numpy in
the same layout: XCDR1 little endian as ROS 2 writes it (encapsulation header ``00 01 00
00``, every primitive aligned to its size counted from the end of that header, strings as
uint32 length with the NUL included, sequences as uint32 count then the items). The tests
check each packer byte for byte against mcap-ros2-support's encoder; the ROS CI decodes them
with rclpy. Times in sim seconds, lengths in metres, angles in radians.
"""
from __future__ import annotations

import math
import struct
from typing import Iterable, Optional, Sequence

import numpy as np

HEADER = b"\x00\x01\x00\x00"
_ZERO36 = bytes(36 * 8)
_STAMP = struct.Struct("<iI")
_POSE = struct.Struct("<7d")
_STRINGS: dict[str, bytes] = {}


def _string_bytes(s: str) -> bytes:
    """A CDR string (uint32 length with the NUL, the bytes, the NUL); frame ids are cached."""
    b = _STRINGS.get(s)
    if b is None:
        raw = s.encode("utf-8")
        b = struct.pack("<I", len(raw) + 1) + raw + b"\x00"
        if len(_STRINGS) < 256:
            _STRINGS[s] = b
    return b


def _stamp_bytes(t: float) -> bytes:
    ns = max(0, int(round(t * 1e9)))
    return _STAMP.pack(ns // 1_000_000_000, ns % 1_000_000_000)


class CdrBuffer:
    """An XCDR1 little-endian payload being written (alignment from the end of the header)."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(HEADER)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += bytes(pad)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<i", v)

    def f32(self, v: float) -> None:
        self.align(4)
        self.buf += struct.pack("<f", v)

    def f64s(self, *vs: float) -> None:
        self.align(8)
        self.buf += struct.pack(f"<{len(vs)}d", *vs)

    def raw(self, data: bytes, align: int = 1) -> None:
        self.align(align)
        self.buf += data

    def string(self, s: str) -> None:
        self.align(4)
        self.buf += _string_bytes(s)

    def stamp(self, t: float) -> None:
        self.align(4)
        self.buf += _stamp_bytes(t)

    def header(self, t: float, frame_id: str) -> None:
        self.align(4)
        self.buf += _stamp_bytes(t) + _string_bytes(frame_id)

    def f32_seq(self, values: np.ndarray) -> None:
        a = np.ascontiguousarray(values, dtype="<f4")
        self.u32(a.size)
        self.buf += a.tobytes()  # (after a uint32 the offset is already 4-aligned)

    def bytes(self) -> bytes:
        return bytes(self.buf)


def quaternion_of_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def clock(t: float) -> bytes:
    """rosgraph_msgs/msg/Clock at ``t``."""
    b = CdrBuffer()
    b.stamp(t)
    return b.bytes()


def string(text: str) -> bytes:
    """std_msgs/msg/String."""
    b = CdrBuffer()
    b.string(text)
    return b.bytes()


#: one transform: (parent, child, stamp s, x, y, z, qx, qy, qz, qw)
Transform = tuple


def planar_transform(parent: str, child: str, t: float, x: float, y: float, yaw: float,
                     z: float = 0.0) -> Transform:
    return (parent, child, t, x, y, z, *quaternion_of_yaw(yaw))


def tf_message(transforms: Iterable[Transform]) -> bytes:
    """tf2_msgs/msg/TFMessage of ``(parent, child, t, x, y, z, qx, qy, qz, qw)`` tuples."""
    items = list(transforms)
    b = CdrBuffer()
    b.u32(len(items))
    for parent, child, t, x, y, z, qx, qy, qz, qw in items:
        b.align(4)
        b.buf += _stamp_bytes(t) + _string_bytes(parent)
        b.align(4)
        b.buf += _string_bytes(child)
        b.align(8)
        b.buf += _POSE.pack(x, y, z, qx, qy, qz, qw)
    return b.bytes()


def _covariance(cov: Optional[Sequence[float]]) -> bytes:
    if cov is None:
        return _ZERO36
    a = np.asarray(cov, dtype="<f8").reshape(-1)
    if a.size != 36:
        raise ValueError(f"a covariance has 36 entries, got {a.size}")
    return a.tobytes()


def odometry(t: float, frame_id: str, child_frame_id: str, x: float, y: float, yaw: float,
             v: float = 0.0, w: float = 0.0, pose_covariance=None, twist_covariance=None) -> bytes:
    """nav_msgs/msg/Odometry of a planar pose and body-frame velocity (v m/s along x, w rad/s)."""
    b = CdrBuffer()
    b.header(t, frame_id)
    b.string(child_frame_id)
    b.f64s(x, y, 0.0, *quaternion_of_yaw(yaw))
    b.raw(_covariance(pose_covariance), 8)
    b.f64s(v, 0.0, 0.0, 0.0, 0.0, w)
    b.raw(_covariance(twist_covariance), 8)
    return b.bytes()


def pose_with_covariance_stamped(t: float, frame_id: str, x: float, y: float, yaw: float,
                                 covariance=None) -> bytes:
    """geometry_msgs/msg/PoseWithCovarianceStamped of a planar pose (row-major 6x6 covariance
    over x, y, z, roll, pitch, yaw)."""
    b = CdrBuffer()
    b.header(t, frame_id)
    b.f64s(x, y, 0.0, *quaternion_of_yaw(yaw))
    b.raw(_covariance(covariance), 8)
    return b.bytes()


def laser_scan(t: float, frame_id: str, angle_min: float, angle_increment: float,
               ranges: np.ndarray, range_min: float, range_max: float, scan_time: float = 0.0,
               time_increment: float = 0.0) -> bytes:
    """sensor_msgs/msg/LaserScan (ranges in m, no intensities); angle_max follows the beams."""
    r = np.asarray(ranges, dtype="<f4").reshape(-1)
    b = CdrBuffer()
    b.header(t, frame_id)
    b.align(4)
    b.buf += struct.pack("<7f", angle_min, angle_min + angle_increment * max(r.size - 1, 0),
                         angle_increment, time_increment, scan_time, range_min, range_max)
    b.f32_seq(r)
    b.u32(0)  # intensities
    return b.bytes()


def path(t: float, frame_id: str, points: np.ndarray) -> bytes:
    """nav_msgs/msg/Path through (N, 2) points, each pose facing the next point."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    b = CdrBuffer()
    b.header(t, frame_id)
    b.u32(len(p))
    if len(p):
        d = np.diff(p, axis=0)
        yaw = np.append(np.arctan2(d[:, 1], d[:, 0]), 0.0) if len(p) > 1 else np.zeros(1)
        if len(p) > 1:
            yaw[-1] = yaw[-2]
        for (x, y), a in zip(p.tolist(), yaw.tolist()):
            b.header(t, frame_id)
            b.f64s(x, y, 0.0, 0.0, 0.0, math.sin(0.5 * a), math.cos(0.5 * a))
    return b.bytes()


def occupancy_grid(t: float, frame_id: str, resolution: float, width: int, height: int,
                   origin_x: float, origin_y: float, cells: np.ndarray) -> bytes:
    """nav_msgs/msg/OccupancyGrid: ``cells`` int8 row-major from the origin cell (0 free,
    100 occupied, -1 unknown), origin = the lower-left cell's corner, not rotated."""
    data = np.ascontiguousarray(cells, dtype=np.int8).reshape(-1)
    if data.size != width * height:
        raise ValueError(f"an occupancy grid of {width}x{height} has {width * height} cells, got {data.size}")
    b = CdrBuffer()
    b.header(t, frame_id)
    b.stamp(t)  # map_load_time
    b.align(4)
    b.buf += struct.pack("<fII", resolution, width, height)
    b.f64s(origin_x, origin_y, 0.0, 0.0, 0.0, 0.0, 1.0)
    b.u32(data.size)
    b.buf += data.tobytes()
    return b.bytes()


def image(t: float, frame_id: str, pixels: np.ndarray, encoding: str) -> bytes:
    """sensor_msgs/msg/Image of an (H, W[, C]) array (bgr8 / rgb8 uint8, 16UC1 uint16 ...),
    little endian, rows packed."""
    a = np.ascontiguousarray(pixels)
    if a.dtype.byteorder == ">":
        a = a.astype(a.dtype.newbyteorder("<"))
    h, w = a.shape[:2]
    b = CdrBuffer()
    b.header(t, frame_id)
    b.align(4)
    b.buf += struct.pack("<II", h, w)
    b.string(encoding)
    b.buf += b"\x00"  # is_bigendian
    b.u32(a.strides[0])
    b.u32(a.nbytes)
    b.buf += a.tobytes()
    return b.bytes()


def camera_info(t: float, frame_id: str, width: int, height: int, fx: float, fy: float,
                cx: float, cy: float) -> bytes:
    """sensor_msgs/msg/CameraInfo of a pinhole camera without distortion (plumb_bob, d = 0)."""
    b = CdrBuffer()
    b.header(t, frame_id)
    b.align(4)
    b.buf += struct.pack("<II", height, width)
    b.string("plumb_bob")
    b.u32(5)
    b.f64s(0.0, 0.0, 0.0, 0.0, 0.0)
    b.f64s(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0)
    b.f64s(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    b.f64s(fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0)
    b.align(4)
    b.buf += struct.pack("<6I", 0, 0, 0, 0, 0, 0)  # binning, roi offsets and size
    b.buf += b"\x00"  # roi.do_rectify
    return b.bytes()


# visualization_msgs/Marker types and actions
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP = 0, 1, 2, 3, 4
TEXT_VIEW_FACING = 9
ADD, DELETE, DELETEALL = 0, 2, 3


def _marker(b: CdrBuffer, m: dict) -> None:
    b.header(m.get("t", 0.0), m.get("frame_id", "map"))
    b.string(m.get("ns", ""))
    b.align(4)
    b.buf += struct.pack("<iii", m.get("id", 0), m.get("type", CUBE), m.get("action", ADD))
    x, y, z = m.get("position", (0.0, 0.0, 0.0))
    qx, qy, qz, qw = quaternion_of_yaw(m.get("yaw", 0.0))
    sx, sy, sz = m.get("scale", (1.0, 1.0, 1.0))
    b.f64s(x, y, z, qx, qy, qz, qw, sx, sy, sz)
    r, g, bl, a = m.get("color", (1.0, 1.0, 1.0, 1.0))
    lifetime_ns = max(0, int(round(m.get("lifetime", 0.0) * 1e9)))
    b.buf += struct.pack("<4fiI", r, g, bl, a, lifetime_ns // 1_000_000_000, lifetime_ns % 1_000_000_000)
    b.buf += b"\x01" if m.get("frame_locked", False) else b"\x00"
    points = m.get("points", ())
    b.u32(len(points))
    if len(points):
        b.align(8)
        pts = np.zeros((len(points), 3), dtype="<f8")
        p = np.asarray(points, dtype=float)
        pts[:, : p.shape[1]] = p
        b.buf += pts.tobytes()
    b.u32(0)           # colors
    b.string("")       # texture_resource
    b.header(0.0, "")  # texture: header, format, data
    b.string("")
    b.u32(0)
    b.u32(0)           # uv_coordinates
    b.string(m.get("text", ""))
    b.string("")       # mesh_resource
    b.string("")       # mesh_file: filename, data
    b.u32(0)
    b.buf += b"\x00"   # mesh_use_embedded_materials


def marker_array(markers: Sequence[dict]) -> bytes:
    """visualization_msgs/msg/MarkerArray of simple markers, each a dict with: t (stamp, s),
    frame_id, ns, id, type, action, position (x, y, z), yaw (rad), scale (x, y, z), color
    (r, g, b, a in 0..1), lifetime (s, 0 = forever), frame_locked, points ((x, y[, z]) ...,
    for line strips) and text; missing keys take the message's defaults (scale 1, white)."""
    b = CdrBuffer()
    b.u32(len(markers))
    for m in markers:
        _marker(b, m)
    return b.bytes()

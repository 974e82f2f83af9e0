"""Perception on ROS 2, inside the mission process: OAK-D RGB + depth -> gate observations.

Owns: the subscriptions to ``oakd/rgb/preview/image_raw`` and ``oakd/stereo/image_raw``
(sensor_msgs/Image) and ``oakd/rgb/preview/camera_info`` (relative: the robot's namespace);
what arrived on them (:meth:`RosPerception.camera_problem`, for the start-up check); their
pairing (:class:`ApproxTimePairer`: each image with its nearest partner in time, within a
slop of 0.05 s, not the seed's 0.5 s; the seed's queue 10); the perception library's pipeline
(:class:`perception.manager.PerceptionManager`: detector, colour, gates, drop-when-busy);
the camera -> map transform by TF at the image's stamp (the RGB camera's x-forward frame,
``camera_frame``, not an optical frame); the gate observations handed to the adapter
(:class:`RosPerception` is a :class:`mission.ros.adapter.GateSource`); MarkerArray of cones and
gates and the annotated image for RViz; the delay statistics logged every 10 s.

Why in-process and not a topic: a gate observation carries more than a point (target,
direction, both cones with colour and virtual flag, stamp, distance); standard messages have no
type for it, and users should not need a custom message package. Processing runs in its own
callback group (its timer), so the mission tick never waits for the detector.
"""
from __future__ import annotations

import bisect
import collections
import dataclasses
import logging
import math
import threading
from typing import Any, Callable, Deque, Dict, List, Optional, Tuple

import numpy as np

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from sensor_msgs.msg import CameraInfo, Image
from visualization_msgs.msg import Marker, MarkerArray

from mission.ros import qos
from mission.ros.messages import seconds
from perception.camera import CameraModel
from perception.detectors import DEFAULT_DETECTOR
from perception.observation import ConeObservation, GateObservation

log = logging.getLogger("cone_mission.perception")

DEFAULT_PERCEPTION_PARAMETERS: Dict[str, Any] = {
    "perception.enabled": True,
    "perception.rgb_topic": "oakd/rgb/preview/image_raw",       # relative: the robot's namespace
    "perception.depth_topic": "oakd/stereo/image_raw",
    "perception.camera_info_topic": "oakd/rgb/preview/camera_info",
    "perception.camera_frame": "oakd_rgb_camera_frame",   # x forward, y left, z up (not optical)
    "perception.sync_slop_s": 0.05,                        # s; the seed's 0.5 (see ApproxTimePairer)
    "perception.sync_queue": 10,                           # seed
    "perception.detector": DEFAULT_DETECTOR,               # color | learned | learned-flip | onnx:MODEL.onnx
    "perception.colour_mode": "auto",
    "perception.stats_period_s": 10.0,                     # seed: delay statistics every 10 s
    "perception.publish_markers": True,
    "perception.publish_annotated": True,
    "perception.max_observations": 100,
}


def stamp_seconds(header) -> float:
    return seconds(header.stamp)


class ApproxTimePairer:
    """Pairs the RGB and depth streams by time stamp, each message with its nearest partner.

    Each stream keeps its last ``queue_size`` messages, in stamp order. A pair is handed to
    ``callback(first, second)`` only once it is final: the two messages are each other's nearest
    in time, and no message still to come can be nearer (a stream's stamps only grow, so a
    stream has to show a message at or after its partner's stamp, or an equal stamp, before
    the pair is taken). Two messages further apart than ``slop`` seconds are not paired: a
    message with no partner within the slop is dropped. Paired messages and everything older
    in both queues are dropped.

    Why not message_filters' ApproximateTimeSynchronizer (Python): it pairs as soon as the
    other stream holds any message within the slop, so an RGB image that arrives before its
    depth image (the 1280 x 720 depth is the larger message) is paired with the previous
    depth image, up to the slop (the seed's 0.5 s) older. The robot turned in between, the
    depth at the cone's pixels is the wall behind it, and a phantom cone appears about a
    metre beyond the real one. Seen over ROS (``cone-mission sim-ros`` at twice real time, 10
    fps, equal stamps on both images): RGB-depth gaps of 70 ms mean, 500 ms max, and phantom
    single-cone waypoints that cost a run a minute of failed navigation. With this pairer and
    the 0.5 s slop: 15-23 ms mean, still up to 500 ms where images were lost (best effort; the
    mission node received about 40 % of the RGB and 30 % of the 1.8 MB depth images on two
    busy cores), and such a phantom in one run of six. With the 0.05 s slop: no pair apart,
    no failed waypoint in three runs.

    Hence the slop: 0.05 s by default, not the seed's 0.5 s. The seed chose 0.5 s because the
    robot moves slowly; but it turns at up to 0.5 rad/s, and the depth of a cone 3 m away is
    the median of a ROI a few pixels wide (perception.waypoint.roi_depth), so an image of
    another moment puts the wall behind on the cone. With the OAK-D's streams synchronised
    (ros/params/oakd.yaml: ``i_enable_sync``) an RGB image and its depth image carry the same
    stamp, and two images a frame apart (0.1 s at 10 fps) are not a pair. The price of the
    pairer is latency: a pair may wait for the next message of a stream (one frame).
    """

    def __init__(self, slop: float, queue_size: int, callback: Callable[[Any, Any], None]):
        self.slop, self.queue_size, self.callback = float(slop), max(1, int(queue_size)), callback
        self._queues: Tuple[List, List] = ([], [])
        self._lock = threading.Lock()
        self.pairs = 0

    def add(self, index: int, msg: Any, stamp: float) -> None:
        """Offer a message of stream ``index`` (0 or 1) with its stamp (s); the pairs it makes
        final are handed to the callback, oldest first."""
        with self._lock:
            mine = self._queues[index]
            stamps = [t for t, _ in mine]
            mine.insert(bisect.bisect_right(stamps, stamp), (float(stamp), msg))
            del mine[:max(0, len(mine) - self.queue_size)]
            ready = self._take_final_pairs()
        for first, second in ready:
            self.callback(first, second)

    def _take_final_pairs(self) -> List[Tuple[Any, Any]]:
        """Pop every pair that is final now (under the lock); (stream 0, stream 1) messages."""
        out = []
        q = self._queues
        while q[0] and q[1]:
            x = 0 if q[0][0][0] <= q[1][0][0] else 1      # the stream with the older head
            xs, ys = q[x], q[1 - x]
            tx, ty = xs[0][0], ys[0][0]                     # tx <= ty
            if tx == ty or (len(xs) > 1 and xs[1][0] > ty):
                nearer_next = len(xs) > 1 and xs[1][0] - ty < ty - tx
                if nearer_next:
                    xs.pop(0)                               # ys' head is nearer xs[1]: none for xs' head
                    continue
                mx, my = xs.pop(0), ys.pop(0)
                if ty - tx > self.slop:
                    continue                                # too far apart: both dropped
                self.pairs += 1
                out.append((mx[1], my[1]) if x == 0 else (my[1], mx[1]))
            elif len(xs) > 1:
                xs.pop(0)                                   # xs[1] is nearer to ys' head: drop the older
            elif ty - tx > self.slop:
                xs.pop(0)                                   # nothing within the slop can come for it
            else:
                break                                       # the next message of xs may be nearer
        return out


def image_to_array(msg: Image) -> np.ndarray:
    """sensor_msgs/Image -> numpy: bgr8/rgb8 -> (H, W, 3) uint8 BGR; 16UC1/mono16 -> uint16
    (mm); 32FC1 -> float32 (m); mono8 -> uint8. Raises ValueError on other encodings."""
    enc = msg.encoding.lower()
    kinds = {"bgr8": (np.uint8, 3), "rgb8": (np.uint8, 3), "bgra8": (np.uint8, 4), "rgba8": (np.uint8, 4),
             "mono8": (np.uint8, 1), "8uc1": (np.uint8, 1), "16uc1": (np.uint16, 1), "mono16": (np.uint16, 1),
             "32fc1": (np.float32, 1)}
    if enc not in kinds:
        raise ValueError(f"unsupported image encoding {msg.encoding!r}")
    dtype, ch = kinds[enc]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    row = np.dtype(dtype).itemsize * ch * msg.width
    if msg.step < row or len(msg.data) < msg.step * msg.height:
        raise ValueError("image data shorter than step x height")
    buf = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)[:, :row]
    arr = np.ascontiguousarray(buf).view(dt).reshape(msg.height, msg.width, ch) if ch > 1 else \
        np.ascontiguousarray(buf).view(dt).reshape(msg.height, msg.width)
    arr = arr.astype(dt.newbyteorder("="), copy=False)
    if enc == "rgb8":
        arr = arr[:, :, ::-1]
    elif enc in ("bgra8", "rgba8"):
        arr = arr[:, :, :3] if enc == "bgra8" else arr[:, :, 2::-1]
    return np.ascontiguousarray(arr)


def array_to_image(arr: np.ndarray, encoding: str, header=None) -> Image:
    """numpy -> sensor_msgs/Image (bgr8 from (H, W, 3) uint8; 16UC1; 32FC1)."""
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = int(arr.shape[0]), int(arr.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = False
    a = np.ascontiguousarray(arr)
    msg.step = int(a.strides[0])
    msg.data = a.tobytes()
    return msg


class RosPerception:
    """The perception pipeline on the mission node; a GateSource for :class:`RosRobot`.

    robot: the adapter (its node, ROS clock and TF lookups are used).
    manager: a PerceptionManager (default: from the parameters' detector and colour mode).
    """

    def __init__(self, robot, manager=None, parameters: Optional[Dict[str, Any]] = None):
        from perception.detectors import make_detector
        from perception.manager import PerceptionManager
        from perception.waypoint import DEFAULT_PARAMS, WaypointParams

        self.robot = robot
        node = self.node = robot.node
        p = dict(DEFAULT_PERCEPTION_PARAMETERS)
        for name, default in DEFAULT_PERCEPTION_PARAMETERS.items():
            if not node.has_parameter(name):
                node.declare_parameter(name, default)
            p[name] = node.get_parameter(name).value
        p.update(parameters or {})
        wp = {}
        for f in dataclasses.fields(WaypointParams):
            default = getattr(DEFAULT_PARAMS, f.name)
            if not isinstance(default, (bool, int, float)):
                continue
            name = f"perception.waypoint.{f.name}"
            if not node.has_parameter(name):
                node.declare_parameter(name, default)
            value = node.get_parameter(name).value
            wp[f.name] = type(default)(value) if not isinstance(default, bool) else bool(value)
        self.p = p
        self.camera = CameraModel(mount_x=0.0, mount_y=0.0)  # poses come from TF of the camera frame
        self.manager = manager or PerceptionManager(
            detector=make_detector(p["perception.detector"]), camera=self.camera,
            params=dataclasses.replace(DEFAULT_PARAMS, **wp),
            colour=p["perception.colour_mode"], processing_time_s="measured")
        self.manager.camera = dataclasses.replace(self.manager.camera, mount_x=0.0, mount_y=0.0)
        self.group = MutuallyExclusiveCallbackGroup()
        self._lock = threading.Lock()
        self._latest: Optional[Tuple[Image, Image]] = None
        self._out: Deque[GateObservation] = collections.deque(maxlen=int(p["perception.max_observations"]))
        self._cones_out: Deque[ConeObservation] = collections.deque(maxlen=int(p["perception.max_observations"]))
        self.no_tf = 0
        self.bad_frames = 0
        self.rgb_depth_delay: List[float] = []
        self.sizes: Dict[str, Optional[Tuple[int, int]]] = {"rgb": None, "depth": None, "info": None}
        self.received: Dict[str, int] = {"rgb": 0, "depth": 0, "info": 0}
        self.pairs = 0
        self._sync = ApproxTimePairer(p["perception.sync_slop_s"], p["perception.sync_queue"], self._on_pair)
        node.create_subscription(Image, p["perception.rgb_topic"],
                                 lambda m: self._sync.add(0, self._saw("rgb", m), stamp_seconds(m.header)),
                                 qos.SENSOR, callback_group=robot.io_group)
        node.create_subscription(Image, p["perception.depth_topic"],
                                 lambda m: self._sync.add(1, self._saw("depth", m), stamp_seconds(m.header)),
                                 qos.SENSOR, callback_group=robot.io_group)
        node.create_subscription(CameraInfo, p["perception.camera_info_topic"], self._on_info,
                                 qos.SENSOR, callback_group=robot.io_group)
        self._markers = node.create_publisher(MarkerArray, "cone_mission/gates", qos.STATE) \
            if p["perception.publish_markers"] else None
        self._annotated = node.create_publisher(Image, "cone_mission/annotated_image", qos.STATE) \
            if p["perception.publish_annotated"] else None
        node.create_timer(0.02, self._process_latest, callback_group=self.group)
        period = float(p["perception.stats_period_s"])
        if period > 0:
            node.create_timer(period, self._log_stats, callback_group=self.group)
        robot.add_gate_source(self)

    # -- input -------------------------------------------------------------------------------
    def _saw(self, stream: str, msg):
        self.sizes[stream] = (int(msg.width), int(msg.height))
        self.received[stream] += 1
        return msg

    def topics(self) -> Tuple[str, str, str]:
        """The camera topics: RGB, depth, camera_info (as subscribed, relative or absolute)."""
        p = self.p
        return p["perception.rgb_topic"], p["perception.depth_topic"], p["perception.camera_info_topic"]

    def camera_problem(self) -> str:
        """What is wrong with the camera input ('' once RGB, depth and camera_info arrived, the
        camera_info matches the RGB size and an RGB + depth pair was matched in time)."""
        rgb_t, depth_t, info_t = self.topics()
        missing = [t for t, k in ((rgb_t, "rgb"), (depth_t, "depth"), (info_t, "info")) if self.sizes[k] is None]
        if missing:
            return "no " + ", ".join(missing)
        if self.sizes["info"] != self.sizes["rgb"]:
            return (f"{info_t} is {self.sizes['info'][0]}x{self.sizes['info'][1]} but {rgb_t} is "
                    f"{self.sizes['rgb'][0]}x{self.sizes['rgb'][1]}")
        if self.pairs == 0:
            return f"no RGB + depth pair within {self.p['perception.sync_slop_s']} s of each other"
        return ""

    def _on_info(self, msg: CameraInfo) -> None:
        self._saw("info", msg)
        try:
            cam = CameraModel.from_camera_info(list(msg.k), msg.width, msg.height,
                                               depth_width=self.manager.camera.depth_width,
                                               depth_height=self.manager.camera.depth_height)
        except ValueError:
            self.bad_frames += 1
            return
        if cam.fx > 0 and cam.fy > 0:
            self.manager.camera = cam

    def _on_pair(self, rgb: Image, depth: Image) -> None:
        self.pairs += 1
        now = self.robot.now()
        self.rgb_depth_delay.append(abs(stamp_seconds(rgb.header) - stamp_seconds(depth.header)))
        if len(self.rgb_depth_delay) > 1000:
            del self.rgb_depth_delay[:500]
        if not self.manager.offer(now):  # busy: dropped and counted (the seed manager's rule)
            return
        with self._lock:
            self._latest = (rgb, depth)

    # -- work (own callback group) -------------------------------------------------------------
    def _process_latest(self) -> None:
        with self._lock:
            pair, self._latest = self._latest, None
        if pair is None:
            return
        rgb_msg, depth_msg = pair
        stamp = stamp_seconds(rgb_msg.header)
        cam_tf = self.robot.lookup_transform(self.robot.params["map_frame"], self.p["perception.camera_frame"], stamp)
        base_pose = None if cam_tf is None else cam_tf.pose2d()
        if base_pose is None:
            self.no_tf += 1
        try:
            rgb = image_to_array(rgb_msg)
            depth = image_to_array(depth_msg)
            if depth.shape[:2] != (self.manager.camera.depth_height, self.manager.camera.depth_width):
                self.manager.camera = dataclasses.replace(self.manager.camera, depth_height=depth.shape[0],
                                                          depth_width=depth.shape[1])
        except ValueError as err:
            self.bad_frames += 1
            self.node.get_logger().warning(f"bad camera frame: {err}", throttle_duration_sec=10.0)
            self.manager.run(None, None, stamp, self.robot.now(), None, detections=[])  # release busy
            return
        result = self.manager.run(rgb, depth, stamp, self.robot.now(), base_pose)
        if result is None:
            return
        with self._lock:
            self._out.extend(result.observations)
            self._cones_out.extend(result.obstacles)
        if self._markers is not None and result.observations:
            self._markers.publish(self.markers(result.observations, rgb_msg.header.stamp))
        if self._annotated is not None and self._annotated.get_subscription_count() > 0:
            from perception.overlay import draw_overlay

            img = draw_overlay(rgb, result.detections, result.gates)
            self._annotated.publish(array_to_image(img, "bgr8", rgb_msg.header))

    def drain(self) -> List[GateObservation]:
        with self._lock:
            out = list(self._out)
            self._out.clear()
        return out

    def drain_cones(self) -> List[ConeObservation]:
        """Cones with no side rule (green) seen since the last call, oldest first."""
        with self._lock:
            out = list(self._cones_out)
            self._cones_out.clear()
        return out

    def markers(self, observations, stamp) -> MarkerArray:
        """Cones (cylinders by colour) and gates (arrows along their direction), map frame."""
        colours = {"red": (1.0, 0.0, 0.0), "orange": (1.0, 0.5, 0.0), "yellow": (1.0, 1.0, 0.0),
                   "blue": (0.0, 0.3, 1.0), "green": (0.0, 0.8, 0.0)}
        arr = MarkerArray()
        mid = 0
        frame = self.robot.params["map_frame"]
        for obs in observations:
            for cone in (obs.left, obs.right):
                m = Marker()
                m.header.frame_id, m.header.stamp = frame, stamp
                m.ns, m.id, m.type, m.action = "cones", mid, Marker.CYLINDER, Marker.ADD
                m.pose.position.x, m.pose.position.y, m.pose.position.z = cone.x, cone.y, 0.09
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = 0.15
                m.scale.z = 0.18
                r, g, b = colours.get(cone.colour, (0.6, 0.6, 0.6))
                m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, 0.4 if cone.virtual else 0.9
                m.lifetime.sec = 2
                arr.markers.append(m)
                mid += 1
            m = Marker()
            m.header.frame_id, m.header.stamp = frame, stamp
            m.ns, m.id, m.type, m.action = "gates", mid, Marker.ARROW, Marker.ADD
            m.pose.position.x, m.pose.position.y = obs.target.x, obs.target.y
            m.pose.orientation.z, m.pose.orientation.w = math.sin(obs.direction / 2), math.cos(obs.direction / 2)
            m.scale.x, m.scale.y, m.scale.z = 0.4, 0.05, 0.05
            m.color.r, m.color.g, m.color.b, m.color.a = (1.0, 0.0, 1.0, 0.9) if obs.reversed else (0.0, 1.0, 0.0, 0.9)
            m.lifetime.sec = 2
            arr.markers.append(m)
            mid += 1
        return arr

    def _log_stats(self) -> None:
        d = self.rgb_depth_delay
        pair = (f"RGB vs depth delay mean {1e3 * float(np.mean(d)):.2f} ms (min {1e3 * min(d):.2f}, "
                f"max {1e3 * max(d):.2f})" if d else "no RGB/depth pairs yet")
        got = self.received
        self.node.get_logger().info(f"perception: images in: RGB {got['rgb']}, depth {got['depth']}, "
                                    f"paired {self._sync.pairs}; {pair}; no TF {self.no_tf}; "
                                    f"{self.manager.summary()}")

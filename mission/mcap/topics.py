"""The recorded topics: names, message types and offered QoS as on a stock TurtleBot4 (Jazzy).

One table for run.mcap, the live view, the Foxglove layout (``ros/foxglove_layout.json``) and
the robot's ``ros2 bag record`` list (``ros/record_topics.txt``, the topics with
``on_robot``), so that a simulated run and a robot bag open in the same layout. Frames follow
REP-105 and the TurtleBot4 URDF names (SPEC section 7); the simulator adds ``truth``, the true
pose of the robot (map -> truth), which no robot has.
"""
from __future__ import annotations

from dataclasses import dataclass

from mission.mcap import qos as Q

MAP_FRAME = "map"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
TRUTH_FRAME = "truth"
LASER_FRAME = "rplidar_link"
CAMERA_FRAME = "oakd_rgb_camera_frame"            # x forward (REP-103)
OPTICAL_FRAME = "oakd_rgb_camera_optical_frame"   # z forward, x right: the images' frame


@dataclass(frozen=True)
class Topic:
    """One recorded topic. ``on_robot``: a real TurtleBot4 running the mission publishes it."""

    name: str
    type: str
    qos: Q.OfferedQos
    on_robot: bool = True
    doc: str = ""


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", Q.CLOCK, False, "sim time, every sim step")
TF = Topic("/tf", "tf2_msgs/msg/TFMessage", Q.TF, True,
           "map->odom (estimate), odom->base_link (odometry), map->truth (sim only)")
TF_STATIC = Topic("/tf_static", "tf2_msgs/msg/TFMessage", Q.TF_STATIC, True,
                  "base_link->rplidar_link, base_link->oakd_rgb_camera_frame->optical frame")
MAP = Topic("/map", "nav_msgs/msg/OccupancyGrid", Q.LATCHED, True, "the map, latched as map_server offers it")
SCAN = Topic("/scan", "sensor_msgs/msg/LaserScan", Q.SENSOR_DATA, True, "lidar, 5 Hz")
ODOM = Topic("/odom", "nav_msgs/msg/Odometry", Q.SENSOR_DATA, True, "wheel odometry, every sim step")
AMCL_POSE = Topic("/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped", Q.LATCHED, True,
                  "the pose estimate with covariance, after each scan")
PLAN = Topic("/plan", "nav_msgs/msg/Path", Q.RELIABLE_1, True, "the navigation server's global plan")
TREE = Topic("/cone_mission/tree", "std_msgs/msg/String", Q.RELIABLE_1, True,
             "the behaviour tree with statuses (unicode), every tick")
EVENTS = Topic("/cone_mission/events", "std_msgs/msg/String", Q.RELIABLE_10, True,
               "events.jsonl's records, one JSON object each")
GATE_TRACKS = Topic("/cone_mission/gate_tracks", "visualization_msgs/msg/MarkerArray", Q.RELIABLE_1, False,
                    "the mission's gate tracks (confirmed outlined, passed filled)")
CONES = Topic("/cone_mission/sim/cones", "visualization_msgs/msg/MarkerArray", Q.LATCHED, False,
              "the scenario's cones by colour and its static obstacles (truth)")
OBSTACLES = Topic("/cone_mission/sim/obstacles", "visualization_msgs/msg/MarkerArray", Q.RELIABLE_1, False,
                  "moving obstacles (truth), 10 Hz")
RGB = Topic("/oakd/rgb/preview/image_raw", "sensor_msgs/msg/Image", Q.SENSOR_DATA, True,
            "RGB preview (--camera rendered)")
RGB_INFO = Topic("/oakd/rgb/preview/camera_info", "sensor_msgs/msg/CameraInfo", Q.SENSOR_DATA, True,
                 "RGB intrinsics (--camera rendered)")
DEPTH = Topic("/oakd/stereo/image_raw", "sensor_msgs/msg/Image", Q.SENSOR_DATA, True,
              "depth aligned to RGB, 16UC1 mm (--camera rendered)")

#: every topic a run may record, in the order of the table above
ALL = (CLOCK, TF, TF_STATIC, MAP, SCAN, ODOM, AMCL_POSE, PLAN, TREE, EVENTS, GATE_TRACKS, CONES,
       OBSTACLES, RGB, RGB_INFO, DEPTH)
CAMERA_TOPICS = (RGB, RGB_INFO, DEPTH)


def by_name(name: str) -> Topic:
    for t in ALL:
        if t.name == name:
            return t
    raise KeyError(f"no recorded topic {name!r}")


#: topics only a robot has, recorded beside the shared ones: the mission's perception markers,
#: its planning constraints, its sensor status and the velocity the base gets
ROBOT_ONLY = ("/cone_mission/gates", "/cone_mission/constraints", "/cone_mission/status", "/cmd_vel")


def robot_record_topics() -> list[str]:
    """The topics a robot bag records to compare with a sim run (ros/record_topics.txt)."""
    return [t.name for t in ALL if t.on_robot] + list(ROBOT_ONLY)


def markdown_table() -> str:
    """The README's table of recorded topics (``python -m mission.mcap.topics``)."""
    rows = ["| topic | type | QoS | robot | what |", "|---|---|---|---|---|"]
    for t in ALL:
        q = t.qos
        qos = f"{q.reliability.replace('_', ' ')}, {q.durability.replace('_', ' ')}, depth {q.depth}"
        rows.append(f"| `{t.name}` | `{t.type}` | {qos} | {'yes' if t.on_robot else 'sim only'} | {t.doc} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())

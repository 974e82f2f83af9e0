"""Offered QoS profiles of recorded topics, written into each MCAP channel as rosbag2 does.

rosbag2 stores, per channel, ``offered_qos_profiles``: a YAML list with the profile of every
publisher it recorded (history, depth, reliability, durability, deadline, lifespan, liveliness,
lease duration, namespace flag), the policies as names (Jazzy's bag format 9) and unset
durations as RMW's "infinite" (9223372036 s 854775807 ns). ``ros2 bag play`` offers the
recorded profile again, so a latched topic (``/map``, ``/tf_static``, ``/amcl_pose``) stays
latched on replay. Plain data: nothing here imports ROS.
"""
from __future__ import annotations

from dataclasses import dataclass

#: RMW_DURATION_INFINITE as rosbag2 writes it
INFINITE_S, INFINITE_NS = 9223372036, 854775807


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's QoS profile (rmw policy names)."""

    depth: int = 10
    reliability: str = "reliable"      # reliable | best_effort
    durability: str = "volatile"       # volatile | transient_local
    history: str = "keep_last"

    def __post_init__(self):
        if self.reliability not in ("reliable", "best_effort"):
            raise ValueError(f"reliability must be reliable or best_effort, got {self.reliability!r}")
        if self.durability not in ("volatile", "transient_local"):
            raise ValueError(f"durability must be volatile or transient_local, got {self.durability!r}")
        if self.history not in ("keep_last", "keep_all"):
            raise ValueError(f"history must be keep_last or keep_all, got {self.history!r}")

    @property
    def latched(self) -> bool:
        return self.durability == "transient_local"

    def yaml(self) -> str:
        """The channel's ``offered_qos_profiles`` value (one publisher) as rosbag2 writes it."""
        inf = f"\n    sec: {INFINITE_S}\n    nsec: {INFINITE_NS}"
        return (f"- history: {self.history}\n"
                f"  depth: {int(self.depth)}\n"
                f"  reliability: {self.reliability}\n"
                f"  durability: {self.durability}\n"
                f"  deadline:{inf}\n"
                f"  lifespan:{inf}\n"
                f"  liveliness: automatic\n"
                f"  liveliness_lease_duration:{inf}\n"
                f"  avoid_ros_namespace_conventions: false")


#: rclcpp::SensorDataQoS (scans, odometry, camera streams)
SENSOR_DATA = OfferedQos(depth=5, reliability="best_effort")
#: map_server's map, AMCL's amcl_pose: reliable + transient local, depth 1 (SPEC section 7)
LATCHED = OfferedQos(depth=1, durability="transient_local")
#: tf2_ros static broadcaster
TF_STATIC = OfferedQos(depth=1, durability="transient_local")
#: tf2_ros dynamic broadcaster
TF = OfferedQos(depth=100)
#: rclcpp::ClockQoS (what a /clock publisher offers)
CLOCK = OfferedQos(depth=1, reliability="best_effort")
#: a plain reliable publisher of depth 1 (Nav2's plan, the mission's tree and markers)
RELIABLE_1 = OfferedQos(depth=1)
#: a plain reliable publisher of depth 10 (events)
RELIABLE_10 = OfferedQos(depth=10)

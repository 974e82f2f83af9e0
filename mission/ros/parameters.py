"""The adapter's ROS parameters (``ros/params/mission.yaml``) and their declaration on a node."""
from __future__ import annotations

from typing import Any, Dict, Mapping, Optional

#: Parameters of the adapter (ROS parameters of the node, ``ros/params/mission.yaml``).
DEFAULT_PARAMETERS: Dict[str, Any] = {
    "map_frame": "map",
    "base_frame": "base_link",
    "odom_frame": "odom",             # odometry (dead reckoning): where a relocalization's legs began
    "navigate_action": "navigate_to_pose",
    # the mission's own velocity commands go into Nav2's chain, never straight to cmd_vel: the
    # velocity smoother's input (Jazzy navigation_launch.py), then the collision monitor
    "cmd_vel_topic": "cmd_vel_nav",
    "cmd_vel_stamped": True,          # TwistStamped (TurtleBot4 Jazzy: enable_stamped_cmd_vel)
    "spin_action": "spin",            # behavior server actions (nav2_msgs Spin, BackUp, ...)
    "backup_action": "backup",
    "drive_on_heading_action": "drive_on_heading",
    "wait_action": "wait",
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
    "door_margin_m": 0.25,            # m: a passed gate closes this far beyond its line (the simulator's)
    "service_timeout_s": 5.0,         # ROS-clock s to wait for a server and its answer
    "goal_accept_timeout_s": 5.0,     # ROS-clock s for Nav2 to accept a goal
    "goal_lost_timeout_s": 10.0,      # ROS-clock s: an accepted goal whose server is gone fails
    "pose_max_age_s": 1.0,            # s: without TF, an older amcl_pose counts as not localized
    "pump_rate_hz": 20.0,
    "wait_timeout_s": 120.0,          # wall s: start-up wait for map, AMCL, TF, Nav2, scan, camera
    "wait_log_period_s": 3.0,         # wall s between the "waiting for ..." lines
    "initialpose_resend_s": 2.0,      # wall s: initialpose again until amcl_pose agrees
    "lifecycle_nodes": ["amcl", "bt_navigator"],  # <node>/get_state must say active
    "kidnap_check_s": 5.0,            # ROS s after the first tick: no kidnap_status -> warning
    "health": "scan_map",             # scan_map (localization/health.py: /scan vs /map) | covariance
}


def declare_parameters(node, defaults: Mapping[str, Any],
                       overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """Declare ``defaults`` on ``node`` (where not declared yet) and return their values, with
    ``overrides`` (names must be among ``defaults``: ValueError otherwise) applied on top."""
    values: Dict[str, Any] = {}
    for name, default in defaults.items():
        if not node.has_parameter(name):
            node.declare_parameter(name, default)
        values[name] = node.get_parameter(name).value
    for name, value in (overrides or {}).items():
        if name not in defaults:
            raise ValueError(f"unknown adapter parameter {name!r}")
        values[name] = value
    return values

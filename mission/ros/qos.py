"""The named QoS profiles of every ROS 2 endpoint the project opens (adapter, perception,
sim-ros, the test fakes), matched to what the stock TurtleBot4 / Nav2 publishers offer
(shared/SPEC.md section 7).

- :data:`SENSOR`: best effort, keep last 5 (rclpy's sensor-data profile): scan, images,
  camera_info, kidnap/dock status. A best-effort subscription matches reliable publishers too
  (the TurtleBot4 republisher publishes reliable + transient local).
- :data:`LATCHED`: reliable, transient local, depth 1: ``map`` (map_server), ``amcl_pose``
  (AMCL): a late subscriber still gets the last message.
- :data:`TF` / :data:`TF_STATIC`: tf2's profiles (reliable, depth 100; static transient local).
- :data:`COMMAND`: reliable, volatile, depth 10 (system default): velocity commands,
  ``initialpose``, the constraint cloud, ``/clock``.
- :data:`STATE`: reliable, volatile, depth 1: the mission's own state topics (tree, readiness),
  only the latest matters.
"""
from __future__ import annotations

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

SENSOR: QoSProfile = qos_profile_sensor_data

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

TF = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

TF_STATIC = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

COMMAND = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

STATE = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

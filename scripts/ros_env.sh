# Source me (bash/zsh): keep ROS 2 / Fast DDS on loopback for development, tests and CI.
#   source scripts/ros_env.sh [DOMAIN_ID]
# Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a private ROS_DOMAIN_ID (argument, else the
# current ROS_DOMAIN_ID, else 42), RMW_IMPLEMENTATION=rmw_fastrtps_cpp and the Fast DDS profile
# ros/fastdds_localhost.xml (UDPv4 on 127.0.0.1 only, no multicast) through both
# FASTRTPS_DEFAULT_PROFILES_FILE and FASTDDS_DEFAULT_PROFILES_FILE. When the test-only interface
# packages were built (scripts/ros_build_interfaces.sh; prefix in CONE_MISSION_ROS_IFACES or the
# default /tmp prefix), their env.sh is sourced too. Same values as mission/ros/env.py.
# Not for robots: they use the robot's own DDS set-up.
_cm_here="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
_cm_repo="$(cd "$_cm_here/.." && pwd)"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_STATIC_PEERS=
export ROS_DOMAIN_ID="${1:-${ROS_DOMAIN_ID:-42}}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export FASTRTPS_DEFAULT_PROFILES_FILE="$_cm_repo/ros/fastdds_localhost.xml"
export FASTDDS_DEFAULT_PROFILES_FILE="$_cm_repo/ros/fastdds_localhost.xml"
_cm_ifaces="${CONE_MISSION_ROS_IFACES:-${TMPDIR:-/tmp}/cone_mission_ros_ifaces}"
if [ -f "$_cm_ifaces/env.sh" ]; then
  . "$_cm_ifaces/env.sh"
fi
unset _cm_here _cm_repo _cm_ifaces

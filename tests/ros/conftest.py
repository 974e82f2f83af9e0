"""ROS 2 tests: loopback-only DDS, a private domain, a hard time bound per test.

The loopback environment (mission/ros/env.py) is applied here, at import, before any test
module imports rclpy. The test-only interface packages (nav2_msgs, irobot_create_msgs,
tf2_msgs from scripts/ros_build_interfaces.sh) are found through CONE_MISSION_ROS_IFACES or
the script's default prefix. Without rclpy or those packages every test here skips with the
reason (tests/ros/support.py), and the rest of the suite runs.
"""
from __future__ import annotations

import faulthandler
import os
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from mission.ros import env as ros_env  # noqa: E402  (imports no ROS)

# A private domain per test session (0-101 are valid on Linux; 42 is the CLI default).
DOMAIN_ID = int(os.environ.get("CONE_MISSION_TEST_ROS_DOMAIN_ID", 50 + os.getpid() % 50))
ros_env.apply_localhost(DOMAIN_ID)
_default_prefix = Path(os.environ.get("TMPDIR", tempfile.gettempdir())) / "cone_mission_ros_ifaces"
ros_env.add_interface_prefix(os.environ.get(ros_env.IFACES_ENV) or str(_default_prefix))

#: consecutive domains the tests rotate through (see _fresh_domain)
DOMAIN_ROTATION = 16
_domains_used = [0]


def domain_of_test(n: int) -> int:
    """The ``n``-th test's domain: DOMAIN_ID, DOMAIN_ID + 1, ... wrapping inside 50-101."""
    return 50 + (DOMAIN_ID - 50 + n % DOMAIN_ROTATION) % 52


@pytest.fixture(autouse=True)
def _fresh_domain(monkeypatch):
    """Each test in the next domain of the rotation (ROS_DOMAIN_ID, read by rclpy.init and by
    the CLI processes a test starts). A participant just destroyed can linger in a live
    participant's discovery data until its lease ends (10 s); a test right after would then
    match the previous test's action servers, send its goals to a ghost and wait in vain."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_of_test(_domains_used[0])))
    _domains_used[0] += 1
    yield


#: seconds one ROS test may take before the watchdog dumps the stacks and ends the run
TEST_TIME_LIMIT_S = float(os.environ.get("CONE_MISSION_ROS_TEST_LIMIT_S", 60))


@pytest.fixture(autouse=True)
def _watchdog(request):
    """Hard bound on every ROS test: past the limit (the module's TEST_TIME_LIMIT_S, else the
    default), dump all stacks and exit the process."""
    limit = float(getattr(request.module, "TEST_TIME_LIMIT_S", TEST_TIME_LIMIT_S))
    faulthandler.dump_traceback_later(limit, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()

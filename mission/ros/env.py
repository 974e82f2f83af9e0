"""The loopback-only ROS 2 environment, set in ``os.environ`` before rclpy is initialised.

Owns: the Fast DDS profile that keeps DDS on 127.0.0.1 (``ros/fastdds_localhost.xml``, of
which :data:`PROFILE_XML` is the embedded copy for installs without the ``ros/`` folder), the
variables that select it, and the path set-up for the test-only interface packages built by
``scripts/ros_build_interfaces.sh``.

Used by tests (tests/ros/conftest.py), CI, and ``cone-mission robot|sim-ros --localhost``.
On a robot none of this applies: the robot's own DDS set-up is used.

This module imports nothing from ROS, so it can run before rclpy is imported.
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import MutableMapping, Optional

#: Fast DDS profile: builtin transports off, one UDPv4 transport white-listed on 127.0.0.1,
#: unicast locators and initial peer 127.0.0.1, no multicast, maxInitialPeersRange raised so
#: unicast discovery finds up to 32 participants per host.
PROFILE_XML = """\
<?xml version="1.0" encoding="UTF-8" ?>
<!--
  cone-mission: Fast DDS profile that keeps all DDS traffic on the loopback interface.
  Used by the tests, CI and the localhost option of the cone-mission robot and sim-ros
  commands (mission/ros/env.py and scripts/ros_env.sh point FASTRTPS_DEFAULT_PROFILES_FILE and
  FASTDDS_DEFAULT_PROFILES_FILE here; mission/ros/env.py holds the same text).
  - builtin transports (UDPv4 on every interface, shared memory) are disabled;
  - one UDPv4 transport, allowed on 127.0.0.1 only;
  - unicast user and metatraffic locators and the initial peer are 127.0.0.1: no multicast;
  - maxInitialPeersRange 32: with unicast-only discovery Fast DDS probes only
    maxInitialPeersRange participant ids per peer (default 4), so discovery would silently
    fail once several ROS processes share the domain;
  - participants announce 10 times at 100 ms, then every second (lease 10 s), so that short
    test processes find each other in well under a second even when the first announcements
    are missed.
  Not for robots: there the robot's own DDS set-up is used.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cone_mission_udp_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cone_mission_loopback" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>cone_mission_udp_loopback</transport_id>
      </userTransports>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>10</sec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>1</sec>
          </leaseAnnouncement>
          <initialAnnouncements>
            <count>10</count>
            <period>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
        <avoid_builtin_multicast>true</avoid_builtin_multicast>
        <metatrafficUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""

#: Domain used by ``--localhost`` when neither ``--domain-id`` nor ROS_DOMAIN_ID is given.
DEFAULT_LOCALHOST_DOMAIN_ID = 42

#: Environment variable naming the prefix of the built test-only interface packages.
IFACES_ENV = "CONE_MISSION_ROS_IFACES"

_REPO_PROFILE = Path(__file__).resolve().parents[2] / "ros" / "fastdds_localhost.xml"


class RosEnvError(RuntimeError):
    """The loopback environment cannot be applied (e.g. rclpy already initialised)."""


def profile_path() -> Path:
    """Path of the loopback Fast DDS profile: the repository's ``ros/fastdds_localhost.xml``
    when present, else the embedded copy written once to the temporary directory."""
    if _REPO_PROFILE.is_file():
        return _REPO_PROFILE
    path = Path(tempfile.gettempdir()) / f"cone_mission_fastdds_localhost_{os.getuid()}.xml"
    if not path.is_file() or path.read_text() != PROFILE_XML:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(PROFILE_XML)
        os.replace(tmp, path)
    return path


def localhost_environ(domain_id: Optional[int] = None,
                      base: Optional[MutableMapping[str, str]] = None) -> dict[str, str]:
    """The variables that keep ROS 2 / Fast DDS on loopback.

    domain_id: ROS_DOMAIN_ID to use; None keeps ``base``'s ROS_DOMAIN_ID or falls back to
               :data:`DEFAULT_LOCALHOST_DOMAIN_ID`.
    """
    base = os.environ if base is None else base
    if domain_id is None:
        raw = base.get("ROS_DOMAIN_ID", "")
        domain_id = int(raw) if raw.strip().isdigit() else DEFAULT_LOCALHOST_DOMAIN_ID
    if not (0 <= domain_id <= 101 or 215 <= domain_id <= 232):
        raise RosEnvError(f"ROS_DOMAIN_ID {domain_id} is outside 0-101 and 215-232")
    profile = str(profile_path())
    return {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_STATIC_PEERS": "",
        "ROS_DOMAIN_ID": str(domain_id),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "FASTRTPS_DEFAULT_PROFILES_FILE": profile,
        "FASTDDS_DEFAULT_PROFILES_FILE": profile,
    }


def _rclpy_initialised() -> bool:
    rclpy = sys.modules.get("rclpy")
    if rclpy is None:
        return False
    try:
        return bool(rclpy.ok())
    except Exception:  # noqa: BLE001 - any failure means no usable context
        return False


def apply_localhost(domain_id: Optional[int] = None) -> dict[str, str]:
    """Set :func:`localhost_environ` in ``os.environ`` (and so in every child process).

    Must run before rclpy is imported; raises :class:`RosEnvError` when rclpy is already
    imported and the environment differs from the loopback one.
    """
    values = localhost_environ(domain_id)
    if "rclpy" in sys.modules:
        differs = {k for k, v in values.items() if os.environ.get(k) != v}
        if differs or _rclpy_initialised():
            if differs:
                raise RosEnvError("rclpy was imported before the loopback ROS environment was set "
                                  f"({', '.join(sorted(differs))} differ)")
    os.environ.update(values)
    return values


def add_interface_prefix(prefix: Optional[str] = None) -> Optional[Path]:
    """Put the test-only interface packages (nav2_msgs, irobot_create_msgs, tf2_msgs built by
    ``scripts/ros_build_interfaces.sh``) on ``sys.path`` and AMENT_PREFIX_PATH.

    prefix: the build prefix; None reads CONE_MISSION_ROS_IFACES. Returns the site-packages
    folder added, or None when there is no such prefix.

    The typesupport dispatch of rosidl dlopens the packages' libraries by bare name, which the
    dynamic loader resolves with the LD_LIBRARY_PATH the process started with; so the libraries
    are preloaded here (ctypes, RTLD_GLOBAL), and LD_LIBRARY_PATH is extended for children.
    """
    prefix = prefix or os.environ.get(IFACES_ENV)
    if not prefix:
        return None
    site = Path(prefix) / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    if not site.is_dir():
        return None
    if str(site) not in sys.path:
        sys.path.insert(0, str(site))
    pp = os.environ.get("PYTHONPATH", "")
    if str(site) not in pp.split(os.pathsep):
        os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), pp) if p)
    lib = Path(prefix) / "lib"
    ld = os.environ.get("LD_LIBRARY_PATH", "")
    if str(lib) not in ld.split(os.pathsep):
        os.environ["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(lib), ld) if p)
    _preload(lib)
    ament = os.environ.get("AMENT_PREFIX_PATH", "")
    if str(prefix) not in ament.split(os.pathsep):
        os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (str(prefix), ament) if p)
    return site


_PRELOADED: list = []


def _preload(lib: Path) -> None:
    import ctypes

    for so in sorted(lib.glob("lib*.so")):
        if any(str(so) == getattr(h, "_name", None) for h in _PRELOADED):
            continue
        try:
            _PRELOADED.append(ctypes.CDLL(str(so), mode=ctypes.RTLD_GLOBAL))
        except OSError:  # ROS libraries not loadable here: the import of the packages will say so
            return


def add_environment_arguments(parser, domain_type=int) -> None:
    """The ROS environment options shared by ``cone-mission robot`` and ``sim-ros``;
    ``domain_type`` is the argparse type that checks ``--domain-id``."""
    parser.add_argument("--localhost", action="store_true",
                        help="keep DDS on 127.0.0.1 (development, tests, CI; default when CI is set)")
    parser.add_argument("--domain-id", type=domain_type, metavar="N",
                        help="ROS_DOMAIN_ID with --localhost (default: $ROS_DOMAIN_ID or 42)")


def prepare_environment(args) -> None:
    """The one ROS environment set-up of the ROS commands, before rclpy is imported: with
    ``--localhost`` (or CI set) DDS on loopback in the given domain, and the test-only
    interface packages on the paths (where built)."""
    if getattr(args, "localhost", False) or os.environ.get("CI"):
        apply_localhost(getattr(args, "domain_id", None))
        add_interface_prefix()


def import_ros_entry(command: str, module: str, name: str, hint: str):
    """``module.name`` imported after the ROS environment is set, or None when ROS is not
    importable (the one-line reason printed on stderr, naming ``command`` and ``hint``)."""
    import importlib

    try:
        return getattr(importlib.import_module(module), name)
    except ImportError as err:
        print(f"cone-mission {command}: error: ROS 2 not importable ({err}): {hint}", file=sys.stderr)
        return None


def shell_exports(values: dict[str, str]) -> str:
    """``export K='V'`` lines for a shell."""
    return "\n".join(f"export {k}='{v}'" for k, v in values.items())


def main(argv: Optional[list[str]] = None) -> int:
    """``python -m mission.ros.env [DOMAIN_ID]``: print the loopback exports for a shell."""
    argv = sys.argv[1:] if argv is None else argv
    domain = int(argv[0]) if argv else None
    print(shell_exports(localhost_environ(domain)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

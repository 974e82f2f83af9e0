"""The ``ros2msg`` schemas of the recorded message types, composed as rosbag2 stores them.

The definitions ship in ``msgdefs/<package>/<Type>.msg`` (the field and constant lines of the
ROS 2 Jazzy definitions; see ``msgdefs/SOURCE.md``; regenerate with
``scripts/mcap_msgdefs.py``), with the RIHS01 type hashes in ``msgdefs/types.json``. A full
schema text is laid out as rosbag2's local message definition source does it: the type's own
definition first, then every type it references, depth first in sorted order of the names
as written in the fields, each once, after a line of 80 ``=`` and a ``MSG: <name>`` line.
Type names here are ROS 2 full names (``sensor_msgs/msg/LaserScan``).
"""
from __future__ import annotations

import functools
import json
import re
from pathlib import Path

MSGDEFS_DIR = Path(__file__).resolve().parent / "msgdefs"

#: the message types of the recorded topics (mission.mcap.topics); their references follow
TOP_LEVEL_TYPES = (
    "rosgraph_msgs/msg/Clock",
    "tf2_msgs/msg/TFMessage",
    "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/Path",
    "sensor_msgs/msg/LaserScan",
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CameraInfo",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "visualization_msgs/msg/MarkerArray",
    "std_msgs/msg/String",
)

PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                             "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"})
DELIMITER = "=" * 80
# the field type at the start of a line (``foo_msgs/Bar`` in ``foo_msgs/Bar[] bar``)
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


class UnknownMessageType(KeyError):
    """A message type with no definition in msgdefs/."""


def full_name(name: str, package: str = "") -> str:
    """``pkg/msg/Type`` of ``pkg/Type``, ``pkg/msg/Type`` or (in ``package``) ``Type``."""
    parts = name.split("/")
    if len(parts) == 1:
        return f"{package}/msg/{name}"
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def _dependencies_as_written(text: str, package: str) -> list[str]:
    """Non-primitive field types of a definition, as written (package added where missing),
    sorted and unique (bounded strings such as ``string<=10`` count as primitive)."""
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        typ = m.group(1)
        if typ.split("<")[0] in PRIMITIVE_TYPES:
            continue
        deps.add(typ if "/" in typ else f"{package}/{typ}")
    return sorted(deps)


def field_types(text: str, package: str) -> list[str]:
    """Full names of the non-primitive field types of a definition."""
    return [full_name(d) for d in _dependencies_as_written(text, package)]


@functools.lru_cache(maxsize=None)
def definition(name: str) -> str:
    """The shipped definition text of one type (``pkg/msg/Type``)."""
    pkg, _, typ = full_name(name).split("/")
    path = MSGDEFS_DIR / pkg / f"{typ}.msg"
    if not path.is_file():
        raise UnknownMessageType(f"no definition of {name} in {MSGDEFS_DIR}")
    return path.read_text(encoding="utf-8")


@functools.lru_cache(maxsize=None)
def schema_text(name: str) -> str:
    """The complete ``ros2msg`` definition of ``name`` as rosbag2 writes it into a Schema."""
    seen: set[str] = set()

    def append(type_name: str) -> str:
        text = definition(type_name)
        out = text
        for dep in _dependencies_as_written(text, type_name.split("/")[0]):
            if dep in seen:
                continue
            seen.add(dep)
            out += f"\n{DELIMITER}\nMSG: {dep}\n" + append(full_name(dep))
        return out

    return append(full_name(name))


@functools.lru_cache(maxsize=None)
def _hashes() -> dict:
    return json.loads((MSGDEFS_DIR / "types.json").read_text(encoding="utf-8"))


def type_hash(name: str) -> str:
    """The RIHS01 type hash of ``name`` (as ``ros2 topic info -v`` shows it)."""
    try:
        return _hashes()[full_name(name)]
    except KeyError:
        raise UnknownMessageType(f"no type hash of {name} in {MSGDEFS_DIR / 'types.json'}") from None

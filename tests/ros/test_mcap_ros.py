"""run.mcap against real ROS 2 Jazzy (the ROS CI): rclpy deserializes every recorded message,
the shipped definitions and type hashes are the installed packages' own.

Needs rclpy, the message packages and mcap (a core dependency); skips without them.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.ros.support import require_ros

require_ros()

import importlib  # noqa: E402

from rclpy.serialization import deserialize_message  # noqa: E402

from mission.mcap import schemas  # noqa: E402
from mission.mcap import topics as T  # noqa: E402

SIM_S = 12.0


def get_message(type_name: str):
    """The Python class of ``pkg/msg/Type`` (rosidl_runtime_py's lookup, which the wheels lack)."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from mcap.reader import make_reader

    from mission.scenario import default_scenario
    from mission.sim.run import RunOptions, run_scenario

    out = tmp_path_factory.mktemp("mcap_ros")
    run_scenario(default_scenario(), RunOptions(out_dir=out, stop_when=lambda b: b.time >= SIM_S - 1e-9))
    with open(out / "run.mcap", "rb") as f:
        return [(sch.name, ch.topic, m.log_time, bytes(m.data)) for sch, ch, m in make_reader(f).iter_messages()]


def test_every_message_deserializes_with_rclpy(recorded):
    by_type: dict[str, int] = {}
    for type_name, topic, log_time, data in recorded:
        msg = deserialize_message(data, get_message(type_name))
        by_type[type_name] = by_type.get(type_name, 0) + 1
        if type_name == "rosgraph_msgs/msg/Clock":
            assert msg.clock.sec * 10**9 + msg.clock.nanosec == log_time
        elif type_name == "sensor_msgs/msg/LaserScan":
            assert len(msg.ranges) == 360 and msg.header.frame_id == T.LASER_FRAME
            assert msg.angle_max == pytest.approx(msg.angle_min + 359 * msg.angle_increment, abs=1e-5)
        elif type_name == "tf2_msgs/msg/TFMessage":
            for tf in msg.transforms:
                q = tf.transform.rotation
                assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-9)
        elif type_name == "std_msgs/msg/String" and topic == T.EVENTS.name:
            assert "type" in json.loads(msg.data)
        elif type_name == "visualization_msgs/msg/MarkerArray":
            assert all(m.header.frame_id == "map" for m in msg.markers)
        elif type_name == "nav_msgs/msg/OccupancyGrid":
            assert len(msg.data) == msg.info.width * msg.info.height
    expected = {t.type for t in T.ALL if t not in T.CAMERA_TOPICS}
    assert set(by_type) == expected


def _share(package: str) -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(package))
    except Exception:  # noqa: BLE001 - no ament index here: the test says so
        return None


def test_shipped_definitions_and_hashes_are_the_installed_ones():
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location(
        "mcap_msgdefs", Path(__file__).resolve().parents[2] / "scripts" / "mcap_msgdefs.py")
    gen = importlib.util.module_from_spec(spec)
    sys.modules["mcap_msgdefs"] = gen
    spec.loader.exec_module(gen)
    hashes = json.loads((schemas.MSGDEFS_DIR / "types.json").read_text())
    checked = 0
    for name, shipped_hash in sorted(hashes.items()):
        pkg, _, typ = name.split("/")
        share = _share(pkg)
        if share is None or not (share / "msg" / f"{typ}.msg").is_file():
            continue
        installed = (share / "msg" / f"{typ}.msg").read_text()
        assert gen.strip_msg(installed) == schemas.definition(name), name
        desc = share / "msg" / f"{typ}.json"
        if desc.is_file():
            assert json.loads(desc.read_text())["type_hashes"][0]["hash_string"] == shipped_hash, name
        checked += 1
    if checked == 0:
        pytest.skip("no installed message package found through the ament index")
    assert checked == len(hashes), f"checked {checked} of {len(hashes)}"


def test_camera_messages_deserialize_with_rclpy(tmp_path):
    from mcap.reader import make_reader

    from mission.scenario import default_scenario
    from mission.sim.run import RunOptions, run_scenario

    run_scenario(default_scenario(), RunOptions(out_dir=tmp_path, camera="rendered",
                                                stop_when=lambda b: b.time >= 1.5))
    seen = set()
    with open(tmp_path / "run.mcap", "rb") as f:
        for sch, ch, m in make_reader(f).iter_messages(topics=[t.name for t in T.CAMERA_TOPICS]):
            msg = deserialize_message(bytes(m.data), get_message(sch.name))
            seen.add(ch.topic)
            if sch.name == "sensor_msgs/msg/Image":
                assert len(msg.data) == msg.step * msg.height
                assert msg.encoding in ("bgr8", "16UC1")
            else:
                assert list(msg.k)[8] == 1.0 and msg.header.frame_id == T.OPTICAL_FRAME
    assert seen == {t.name for t in T.CAMERA_TOPICS}

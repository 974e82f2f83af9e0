"""The shipped ros2msg schemas, their layout as rosbag2 writes it, type hashes and QoS metadata."""
from __future__ import annotations

import re

import pytest
import yaml

from mission.mcap import qos as Q
from mission.mcap import schemas
from mission.mcap import topics as T


def test_every_recorded_type_and_its_references_ship_with_hashes():
    for name in schemas.TOP_LEVEL_TYPES:
        text = schemas.schema_text(name)
        for ref in re.findall(r"^MSG: (\S+)$", text, flags=re.M):
            schemas.definition(schemas.full_name(ref))
            assert schemas.type_hash(schemas.full_name(ref)).startswith("RIHS01_")
        assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", schemas.type_hash(name))
    assert {t.type for t in T.ALL} <= set(schemas.TOP_LEVEL_TYPES)


def test_schema_text_is_laid_out_as_rosbag2_does():
    text = schemas.schema_text("sensor_msgs/msg/LaserScan")
    parts = text.split("\n" + "=" * 80 + "\n")
    # the type's own definition first, with no delimiter; then each reference once, depth first
    assert parts[0] == schemas.definition("sensor_msgs/msg/LaserScan")
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    odom = schemas.schema_text("nav_msgs/msg/Odometry")
    names = re.findall(r"^MSG: (\S+)$", odom, flags=re.M)
    assert len(names) == len(set(names))  # each once
    assert names[0] == "geometry_msgs/PoseWithCovariance"  # sorted as written, depth first
    assert names.index("geometry_msgs/Point") < names.index("geometry_msgs/TwistWithCovariance")
    # references inside a package are written with the package added (as rosbag2's parser does)
    assert "MSG: geometry_msgs/Pose\n" in odom


def test_definitions_are_the_fields_without_comments():
    marker = schemas.definition("visualization_msgs/msg/Marker")
    assert "#" not in marker and "\n\n" not in marker
    assert "int32 CYLINDER=3" in marker.splitlines()
    assert marker.splitlines()[-1] == "bool mesh_use_embedded_materials"
    assert schemas.definition("geometry_msgs/msg/Quaternion").splitlines()[-1] == "float64 w 1"


def test_every_schema_parses_with_the_mcap_ros2_decoder():
    from mcap_ros2._dynamic import generate_dynamic

    for name in schemas.TOP_LEVEL_TYPES:
        decoders = generate_dynamic(name, schemas.schema_text(name))
        assert name in decoders


def test_unknown_types_are_named():
    with pytest.raises(schemas.UnknownMessageType, match="no_msgs/msg/Nothing"):
        schemas.schema_text("no_msgs/msg/Nothing")
    with pytest.raises(schemas.UnknownMessageType, match="types.json"):
        schemas.type_hash("no_msgs/msg/Nothing")


def test_offered_qos_yaml_is_rosbag2s_layout():
    profiles = yaml.safe_load(Q.LATCHED.yaml())
    assert isinstance(profiles, list) and len(profiles) == 1
    p = profiles[0]
    assert list(p) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                       "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    assert (p["history"], p["depth"], p["reliability"], p["durability"]) == ("keep_last", 1, "reliable",
                                                                             "transient_local")
    assert p["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert p["avoid_ros_namespace_conventions"] is False
    assert yaml.safe_load(Q.SENSOR_DATA.yaml())[0]["reliability"] == "best_effort"


def test_qos_policies_are_checked():
    with pytest.raises(ValueError, match="reliability"):
        Q.OfferedQos(reliability="sometimes")
    with pytest.raises(ValueError, match="durability"):
        Q.OfferedQos(durability="forever")


def test_latched_topics_as_on_the_robot():
    assert T.MAP.qos.latched and T.AMCL_POSE.qos.latched and T.TF_STATIC.qos.latched
    assert not T.SCAN.qos.latched and T.SCAN.qos.reliability == "best_effort"
    assert not T.CLOCK.on_robot and not T.CONES.on_robot
    with pytest.raises(KeyError, match="/nope"):
        T.by_name("/nope")

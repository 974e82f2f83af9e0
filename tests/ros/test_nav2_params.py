"""The Nav2 parameters and behaviour tree the project ships, against the upstream files of a stock
TurtleBot4 Jazzy (../shared/upstream, SPEC section 7; skipped without them): the layering brings
every managed node up, sets nothing unknown, and the navigate-to-pose tree replans and clears but
never spins or backs up on its own. Also: the test-only nav2_msgs stand-ins have the upstream
definitions field by field (so the same RIHS01 type hashes). No ROS needed."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from mission.ros import nav2_params as np2

ROOT = Path(__file__).resolve().parents[2]
UPSTREAM = ROOT.parent / "shared" / "upstream"
TB4 = UPSTREAM / "turtlebot4_jazzy"
NAV2 = UPSTREAM / "nav2_bringup_1.3.13" / "nav2_params.yaml"

needs_upstream = pytest.mark.skipif(not (TB4 / "nav2.yaml").is_file() or not NAV2.is_file(),
                                    reason="../shared/upstream (stock TurtleBot4 / Nav2 files) not here")


@needs_upstream
def test_stock_tb4_file_alone_lacks_what_the_layering_adds():
    problems = np2.bringup_problems(np2.load_yaml(TB4 / "nav2.yaml"))
    assert "no section for the managed node route_server" in problems
    assert "bt_navigator: default_nav_to_pose_bt_xml not set" in problems


@needs_upstream
@pytest.mark.parametrize("managed", [np2.JAZZY_MANAGED_NODES, np2.HUMBLE_MANAGED_NODES])
def test_layered_params_bring_every_managed_node_up(managed):
    params = np2.layered_params(np2.load_yaml(TB4 / "nav2.yaml"), use_sim_time=True)
    assert np2.bringup_problems(params, managed) == []
    sections = dict(np2.node_sections(params))
    for node in np2.JAZZY_MANAGED_NODES:
        assert sections[node]["use_sim_time"] is True, node
    assert sections["collision_monitor"]["polygons"]
    assert sections["docking_server"]["dock_plugins"]
    # the robot's own tested configuration stays the base
    assert sections["controller_server"]["FollowPath"]["plugin"] == "nav2_mppi_controller::MPPIController"
    assert sections["bt_navigator"]["enable_stamped_cmd_vel"] is True
    # the project's additions
    local = sections["local_costmap"]["voxel_layer"]
    assert local["observation_sources"].split() == ["scan", "cone_constraints"]
    assert local["cone_constraints"]["topic"] == "cone_mission/constraints"  # relative: namespaces
    assert sections["global_costmap"]["obstacle_layer"]["cone_constraints"]["data_type"] == "PointCloud2"
    assert sections["planner_server"]["GridBased"]["use_astar"] is True
    assert Path(sections["bt_navigator"]["default_nav_to_pose_bt_xml"]) == np2.BT_XML_FILE


@needs_upstream
def test_every_project_key_exists_upstream():
    upstream = [np2.load_yaml(TB4 / "nav2.yaml"), np2.load_yaml(NAV2)]
    assert np2.unknown_layer_keys(np2.load_yaml(np2.LAYER_FILE), *upstream) == []
    # the check bites: a key Nav2 Jazzy does not read (DWB's stateful) is reported
    bad = {"controller_server": {"ros__parameters": {"FollowPath": {"stateful": True}}}}
    assert np2.unknown_layer_keys(bad, *upstream) == ["controller_server.ros__parameters.FollowPath.stateful"]
    # bt_navigator's tree key is documented in the sample file (a comment), not set there
    assert "default_nav_to_pose_bt_xml" in NAV2.read_text()


@needs_upstream
def test_amcl_and_camera_params_name_only_upstream_keys():
    amcl = np2.load_yaml(ROOT / "ros/params/amcl.yaml")["amcl"]["ros__parameters"]
    known = set(np2.load_yaml(TB4 / "localization.yaml")["amcl"]["ros__parameters"]) | \
        set(np2.load_yaml(NAV2)["amcl"]["ros__parameters"])
    documented = {"use_sim_time", "set_initial_pose", "always_reset_initial_pose"}  # AMCL's own
    assert set(amcl) - known - documented == set()
    oakd = np2.load_yaml(ROOT / "ros/params/oakd.yaml")["/**/oakd"]["ros__parameters"]
    assert "use_filters" not in oakd and "i_fps" not in oakd["stereo"]  # not in depthai-ros 2.12.2
    assert oakd["camera"]["i_pipeline_type"] == "RGBD"
    stock = np2.load_yaml(TB4 / "oakd_pro.yaml")["/oakd"]["ros__parameters"]
    assert stock["camera"]["i_pipeline_type"] == "RGB"  # why the README's camera step is needed
    assert set(oakd["rgb"]) - set(stock["rgb"]) <= {"i_preview_width", "i_preview_height"}


def test_merge_rule():
    base = {"a": {"b": 1, "c": [1, 2]}, "d": 1}
    layer = {"a": {"c": [3], "e": {"f": 2}}}
    assert np2.merge(base, layer) == {"a": {"b": 1, "c": [3], "e": {"f": 2}}, "d": 1}
    assert base == {"a": {"b": 1, "c": [1, 2]}, "d": 1}  # unchanged


def test_write_layered_round_trips(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({"bt_navigator": {"ros__parameters": {"x": 1}}}))
    out = np2.write_layered(base, tmp_path / "out" / "nav2.yaml", use_sim_time=False)
    data = yaml.safe_load(out.read_text())
    assert data["bt_navigator"]["ros__parameters"]["x"] == 1
    assert data["bt_navigator"]["ros__parameters"]["use_sim_time"] is False
    assert "route_server" in data


BLIND_RECOVERIES = {"Spin", "BackUp", "DriveOnHeading", "Wait", "AssistedTeleop"}


def test_shipped_bt_replans_and_clears_but_never_moves_blindly():
    tree = ET.parse(np2.BT_XML_FILE).getroot()
    assert tree.get("BTCPP_format") == "4"
    tags = [el.tag for el in tree.iter()]
    assert not BLIND_RECOVERIES & set(tags), BLIND_RECOVERIES & set(tags)
    assert "ComputePathToPose" in tags and "FollowPath" in tags
    rate = next(el for el in tree.iter("RateController"))
    assert any(el.tag == "ComputePathToPose" for el in rate.iter())  # replans
    cleared = {el.get("service_name") for el in tree.iter("ClearEntireCostmap")}
    assert cleared == {"local_costmap/clear_entirely_local_costmap",
                       "global_costmap/clear_entirely_global_costmap"}
    main = tree.get("main_tree_to_execute")
    assert [el.get("ID") for el in tree.iter("BehaviorTree")] == [main]


def _fields(text: str) -> list:
    """An interface definition without comments and blank lines, one list per part."""
    parts = []
    for part in text.split("---"):
        lines = [re.sub(r"\s+", " ", line.split("#")[0]).strip() for line in part.splitlines()]
        parts.append([line for line in lines if line])
    return parts


@pytest.mark.skipif(not (UPSTREAM / "nav2_msgs").is_dir(), reason="../shared/upstream not here")
@pytest.mark.parametrize("name", ["action/BackUp.action", "action/DriveOnHeading.action",
                                  "action/NavigateToPose.action", "action/Spin.action",
                                  "action/Wait.action", "srv/ClearEntireCostmap.srv"])
def test_nav2_msgs_stand_ins_match_upstream(name):
    ours = ROOT / "ros/test_interfaces/nav2_msgs" / name
    assert _fields(ours.read_text()) == _fields((UPSTREAM / "nav2_msgs" / name).read_text())
    cmake = (ROOT / "ros/test_interfaces/nav2_msgs/CMakeLists.txt").read_text()
    assert f'"{name}"' in cmake


def test_mission_params_name_only_parameters_the_node_declares():
    from mission.commands.robot import node_parameters
    from mission.ros.parameters import DEFAULT_PARAMETERS

    declared = set(DEFAULT_PARAMETERS) | {"use_sim_time", "mission_config"}
    params = node_parameters(str(ROOT / "ros/params/mission.yaml"))
    adapter_keys = {k for k in params if not k.startswith("perception.")}
    assert adapter_keys - declared == set()
    assert set(DEFAULT_PARAMETERS) - adapter_keys == set()  # every adapter parameter is documented there
    assert params["cmd_vel_topic"] == "cmd_vel_nav" and params["cmd_vel_stamped"] is True
    assert not any(str(v).startswith("/") for k, v in params.items() if k.endswith("_topic"))  # namespaces


def test_readme_camera_bandwidth_is_the_scripts():
    from mission.ros import bandwidth

    readme = (ROOT / "README.md").read_text()
    block = readme.split("<!-- bandwidth:begin -->")[1].split("<!-- bandwidth:end -->")[0].strip()
    assert block == f"{bandwidth.HEADER}\n{bandwidth.table(bandwidth.SHIPPED)}"
    lighter = bandwidth.table(bandwidth.LIGHTER).splitlines()[-1].split("|")[-2].strip()
    assert f"is {lighter} in all" in readme  # the lighter option's total, as printed

"""One launch for the whole system on a stock TurtleBot4 (Jazzy; the seed's start.bash opened
five terminals): localization (map server + AMCL with a given map), Nav2 with the project's
parameters layered over the TurtleBot4's own, and the mission (`cone-mission robot`, which runs
perception in-process on the TurtleBot4's own /oakd camera).

    ros2 launch ros/launch/cone_mission.launch.py map:=/path/to/map.yaml \
        mission_config:=/path/to/mission.yaml [namespace:=/robot1] [use_sim_time:=false] \
        [nav2:=true] [localization:=true] [own_camera:=false] [nav2_base_params:=FILE]

Nav2: ros/params/nav2_layer.yaml merged over nav2_base_params (default: the installed
turtlebot4_navigation config/nav2.yaml) by mission/ros/nav2_params.py, with bt_navigator's
default_nav_to_pose_bt_xml set to ros/params/navigate_to_pose_no_blind_recovery.xml; the result
is written to a temporary file handed to nav2_bringup's navigation_launch.py.
Camera: the TurtleBot4 bringup already runs /oakd; apply ros/params/oakd.yaml to it as the
README says ("On the robot"). own_camera:=true starts a camera node of this launch instead (only
where no other node owns the device).
Namespaces: every node is pushed into `namespace`, /tf and /tf_static are remapped to the
namespace's tf and tf_static (as Nav2's own launch files do).
"""
import os
import sys
import tempfile

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, ExecuteProcess, GroupAction,
                            IncludeLaunchDescription, OpaqueFunction)
from launch.conditions import IfCondition, UnlessCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node, PushRosNamespace

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS = os.path.join(os.path.dirname(HERE), "params")
REPO = os.path.dirname(os.path.dirname(HERE))
TF_REMAPS = [("/tf", "tf"), ("/tf_static", "tf_static")]


def generate_launch_description():
    map_yaml = LaunchConfiguration("map")
    use_sim_time = LaunchConfiguration("use_sim_time")
    namespace = LaunchConfiguration("namespace")
    mission_config = LaunchConfiguration("mission_config")
    args = [
        DeclareLaunchArgument("map", description="Nav2 map YAML"),
        DeclareLaunchArgument("mission_config", default_value=os.path.join(PARAMS, "mission_config.yaml"),
                              description="mission YAML or the seed's path_config.txt"),
        DeclareLaunchArgument("namespace", default_value=""),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
        DeclareLaunchArgument("localization", default_value="true"),
        DeclareLaunchArgument("nav2", default_value="true"),
        DeclareLaunchArgument("nav2_base_params", default_value="",
                              description="Nav2 parameters to layer over (default: turtlebot4_navigation's nav2.yaml)"),
        DeclareLaunchArgument("own_camera", default_value="false",
                              description="start this launch's own OAK-D node (not on a stock TurtleBot4)"),
        DeclareLaunchArgument("cone_mission", default_value="cone-mission",
                              description="the cone-mission executable (in the robot's venv)"),
    ]
    sim_time = {"use_sim_time": PythonExpression(["'", use_sim_time, "' == 'true'"])}

    localization = GroupAction(condition=IfCondition(LaunchConfiguration("localization")), actions=[
        PushRosNamespace(namespace),
        Node(package="nav2_map_server", executable="map_server", name="map_server", output="screen",
             parameters=[os.path.join(PARAMS, "amcl.yaml"), {"yaml_filename": map_yaml}, sim_time],
             remappings=TF_REMAPS),
        Node(package="nav2_amcl", executable="amcl", name="amcl", output="screen",
             parameters=[os.path.join(PARAMS, "amcl.yaml"), sim_time], remappings=TF_REMAPS),
        Node(package="nav2_lifecycle_manager", executable="lifecycle_manager",
             name="lifecycle_manager_localization", output="screen",
             parameters=[{"autostart": True, "node_names": ["map_server", "amcl"]}, sim_time]),
    ])

    camera = GroupAction(condition=IfCondition(LaunchConfiguration("own_camera")), actions=[
        PushRosNamespace(namespace),
        Node(package="depthai_ros_driver", executable="camera_node", name="oakd", output="screen",
             parameters=[os.path.join(PARAMS, "oakd.yaml")]),
    ])

    def mission_process(extra, condition):
        return ExecuteProcess(
            cmd=[LaunchConfiguration("cone_mission"), "robot", "--params", os.path.join(PARAMS, "mission.yaml"),
                 "--config", mission_config, "--namespace", namespace] + extra,
            output="screen", condition=condition, sigterm_timeout="10")

    sim = PythonExpression(["'", use_sim_time, "' == 'true'"])
    mission = [mission_process(["--use-sim-time"], IfCondition(sim)),
               mission_process([], UnlessCondition(sim))]

    return LaunchDescription(args + [localization, OpaqueFunction(function=_nav2), camera] + mission)


def _nav2(context):
    """nav2_bringup's navigation_launch.py with the layered parameters (see the module doc)."""
    if LaunchConfiguration("nav2").perform(context).lower() != "true":
        return []
    sys.path.insert(0, REPO)
    from mission.ros.nav2_params import write_layered

    base = LaunchConfiguration("nav2_base_params").perform(context) or \
        os.path.join(_share("turtlebot4_navigation"), "config", "nav2.yaml")
    use_sim_time = LaunchConfiguration("use_sim_time").perform(context).lower() == "true"
    out = os.path.join(tempfile.mkdtemp(prefix="cone_mission_nav2_"), "nav2.yaml")
    write_layered(base, out, use_sim_time=use_sim_time)
    return [IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(_share("nav2_bringup"), "launch", "navigation_launch.py")),
        launch_arguments={"namespace": LaunchConfiguration("namespace").perform(context),
                          "use_sim_time": str(use_sim_time).lower(), "params_file": out,
                          "autostart": "true"}.items())]


def _share(package: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    return get_package_share_directory(package)

"""One launch for the whole system on the TurtleBot4 (the seed's start.bash opened five terminals):
localization (map server + AMCL with a given map), Nav2, the OAK-D camera, and the mission
(`cone-mission robot`, which runs perception in-process).

    ros2 launch ros/launch/cone_mission.launch.py map:=/path/to/map.yaml \
        mission_config:=/path/to/mission.yaml [namespace:=/robot1] [use_sim_time:=false] \
        [camera:=true] [nav2:=true] [localization:=true]

Parameter files: ros/params/amcl.yaml, nav2.yaml, oakd.yaml, mission.yaml (beside this folder).
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, GroupAction, IncludeLaunchDescription
from launch.conditions import IfCondition, UnlessCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node, PushRosNamespace

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS = os.path.join(os.path.dirname(HERE), "params")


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
        DeclareLaunchArgument("camera", default_value="true"),
        DeclareLaunchArgument("cone_mission", default_value="cone-mission",
                              description="the cone-mission executable (in the robot's venv)"),
    ]
    sim_time = {"use_sim_time": PythonExpression(["'", use_sim_time, "' == 'true'"])}

    localization = GroupAction(condition=IfCondition(LaunchConfiguration("localization")), actions=[
        PushRosNamespace(namespace),
        Node(package="nav2_map_server", executable="map_server", name="map_server", output="screen",
             parameters=[os.path.join(PARAMS, "amcl.yaml"), {"yaml_filename": map_yaml}, sim_time]),
        Node(package="nav2_amcl", executable="amcl", name="amcl", output="screen",
             parameters=[os.path.join(PARAMS, "amcl.yaml"), sim_time]),
        Node(package="nav2_lifecycle_manager", executable="lifecycle_manager",
             name="lifecycle_manager_localization", output="screen",
             parameters=[{"autostart": True, "node_names": ["map_server", "amcl"]}, sim_time]),
    ])

    nav2 = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(
            _share("nav2_bringup"), "launch", "navigation_launch.py")),
        condition=IfCondition(LaunchConfiguration("nav2")),
        launch_arguments={"namespace": namespace, "use_sim_time": use_sim_time,
                          "params_file": os.path.join(PARAMS, "nav2.yaml"), "autostart": "true"}.items())

    camera = GroupAction(condition=IfCondition(LaunchConfiguration("camera")), actions=[
        PushRosNamespace(namespace),
        Node(package="depthai_ros_driver", executable="camera_node", name="oakd", output="screen",
             parameters=[os.path.join(PARAMS, "oakd.yaml")]),
    ])

    def mission_process(extra, condition):
        return ExecuteProcess(
            cmd=[LaunchConfiguration("cone_mission"), "robot", "--params", os.path.join(PARAMS, "mission.yaml"),
                 "--config", mission_config, "--namespace", namespace] + extra,
            output="screen", condition=condition)

    sim = PythonExpression(["'", use_sim_time, "' == 'true'"])
    mission = [mission_process(["--use-sim-time"], IfCondition(sim)),
               mission_process([], UnlessCondition(sim))]

    return LaunchDescription(args + [localization, nav2, camera] + mission)


def _share(package: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    return get_package_share_directory(package)

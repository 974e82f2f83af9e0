cmake_minimum_required(VERSION 3.8)
project(nav2_msgs)
# Test-only copy of the interfaces the adapter uses; robots use the real package.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  "action/BackUp.action"
  "action/DriveOnHeading.action"
  "action/NavigateToPose.action"
  "action/Spin.action"
  "action/Wait.action"
  "srv/ClearEntireCostmap.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs action_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()

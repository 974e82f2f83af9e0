# cone-mission's layer over the TurtleBot4's own Nav2 parameters (turtlebot4_navigation
# config/nav2.yaml, Jazzy): the robot's tested configuration stays the base (MPPI controller,
# footprint, velocity smoother, collision monitor, docking server, stamped velocities), and the
# launch (ros/launch/cone_mission.launch.py, mission/ros/nav2_params.py) merges this file over it:
# mappings merge key by key, any other value replaces the base's.
#
# What the mission adds or changes (shared/SPEC.md sections 5 and 7):
# - the observation source "cone_constraints" in both costmaps: the mission publishes the known
#   cones, the closed one-way doors and the gates' outer flanks as a sensor_msgs/PointCloud2 in the
#   map frame on cone_mission/constraints (points at z = 0.19 m, the lidar's plane, so that the
#   scan's raytracing clears points no longer published); marking only, with an obstacle range
#   that covers the map from the map origin (the cloud's frame). Topic names are relative, so a
#   robot namespace applies.
# - NavFn with A* (the seed's planner setting).
# - bt_navigator's default_nav_to_pose_bt_xml: set by the layering to the shipped
#   ros/params/navigate_to_pose_no_blind_recovery.xml (replans, clears costmaps, never spins or
#   backs up on its own: the mission tree owns the rule-aware recoveries).
# - route_server: managed by Jazzy's navigation_launch.py but absent from the TurtleBot4 file;
#   Nav2 1.3.13's sample values (its graph comes from the launch file's default).
# Every key here exists in the TurtleBot4's nav2.yaml or Nav2 1.3.13's nav2_params.yaml
# (tests/test_nav2_params.py checks it); cone_constraints uses the keys of their scan source.
local_costmap:
  local_costmap:
    ros__parameters:
      voxel_layer:
        observation_sources: scan cone_constraints
        cone_constraints:
          topic: cone_mission/constraints
          data_type: "PointCloud2"
          marking: true
          clearing: false
          max_obstacle_height: 0.5
          obstacle_max_range: 100.0
          obstacle_min_range: 0.0

global_costmap:
  global_costmap:
    ros__parameters:
      obstacle_layer:
        observation_sources: scan cone_constraints
        cone_constraints:
          topic: cone_mission/constraints
          data_type: "PointCloud2"
          marking: true
          clearing: false
          max_obstacle_height: 0.5
          obstacle_max_range: 100.0
          obstacle_min_range: 0.0

planner_server:
  ros__parameters:
    GridBased:
      use_astar: true

route_server:
  ros__parameters:
    boundary_radius_to_achieve_node: 1.0
    radius_to_achieve_node: 2.0
    smooth_corners: true
    operations: ["AdjustSpeedLimit", "ReroutingService", "CollisionMonitor"]
    ReroutingService:
      plugin: "nav2_route::ReroutingService"
    AdjustSpeedLimit:
      plugin: "nav2_route::AdjustSpeedLimit"
    CollisionMonitor:
      plugin: "nav2_route::CollisionMonitor"
      max_collision_dist: 3.0
    edge_cost_functions: ["DistanceScorer", "CostmapScorer"]
    DistanceScorer:
      plugin: "nav2_route::DistanceScorer"
    CostmapScorer:
      plugin: "nav2_route::CostmapScorer"

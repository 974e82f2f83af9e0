# cone-mission node parameters (`cone-mission robot --params ros/params/mission.yaml`,
# or the launch file). Topic names without a leading slash follow the robot's namespace.
# mission_config: the mission tree's tunables (start, goal, timeouts; behaviours/config.py),
# relative to this file. Adapter: mission/ros/adapter.py; perception: mission/ros/perception.py.
/**/cone_mission:  # any namespace
  ros__parameters:
    use_sim_time: false
    mission_config: "mission_config.yaml"
    map_frame: "map"
    base_frame: "base_link"
    odom_frame: "odom"
    navigate_action: "navigate_to_pose"
    # the mission's own motions enter Nav2's chain (velocity smoother, collision monitor), never cmd_vel
    cmd_vel_topic: "cmd_vel_nav"
    cmd_vel_stamped: true  # TwistStamped: the TurtleBot4 Jazzy nav2.yaml sets enable_stamped_cmd_vel
    spin_action: "spin"  # behavior server actions for the manoeuvres
    backup_action: "backup"
    drive_on_heading_action: "drive_on_heading"
    wait_action: "wait"
    clear_costmap_service: "local_costmap/clear_entirely_local_costmap"
    reinitialize_service: "reinitialize_global_localization"
    initialpose_topic: "initialpose"
    amcl_pose_topic: "amcl_pose"
    kidnap_topic: "kidnap_status"
    dock_status_topic: "dock_status"
    undock_action: "undock"
    scan_topic: "scan"
    map_topic: "map"
    constraints_topic: "cone_mission/constraints"
    constraints_rate_hz: 2.0
    constraint_z: 0.19  # m: in the lidar's voxel row, so scan raytracing clears stale points
    constraint_spacing: 0.05  # m
    flank_max_m: 3.0
    door_margin_m: 0.25  # m: a passed gate closes this far beyond its line (hysteresis; the simulator's)
    service_timeout_s: 5.0  # ROS-clock s to wait for a server and its answer
    goal_accept_timeout_s: 5.0  # ROS-clock s for Nav2 to accept a goal
    goal_lost_timeout_s: 10.0  # ROS-clock s: an accepted goal whose server is gone fails
    pose_max_age_s: 1.0  # an amcl_pose older than this is not used as the pose
    pump_rate_hz: 20.0
    wait_timeout_s: 120.0  # wall s: start-up wait for map, AMCL, TF, Nav2, scan, camera pair
    wait_log_period_s: 3.0  # wall s between the "waiting for ..." lines
    initialpose_resend_s: 2.0  # wall s: initialpose again until amcl_pose agrees with it
    lifecycle_nodes: ["amcl", "bt_navigator"]  # <node>/get_state must report active
    kidnap_check_s: 5.0  # ROS s after the first tick: no kidnap_status -> warning (republisher)
    health: "scan_map"  # scan_map (localization/health.py: /scan vs /map) | covariance
    perception:
      enabled: true
      rgb_topic: "oakd/rgb/preview/image_raw"  # relative: under the robot's namespace
      depth_topic: "oakd/stereo/image_raw"
      camera_info_topic: "oakd/rgb/preview/camera_info"
      camera_frame: "oakd_rgb_camera_frame"  # x forward, y left, z up (not optical)
      sync_slop_s: 0.05  # s; the seed's 0.5 pairs images of different moments (README, Perception)
      sync_queue: 10  # seed
      detector: "learned"  # learned (the shipped model, OpenCV DNN) | learned-flip (+ flip test, 2x time) | color | onnx:MODEL.onnx
      colour_mode: "auto"
      stats_period_s: 10.0  # seed: delay statistics every 10 s
      publish_markers: true
      publish_annotated: true
      max_observations: 100
      waypoint:  # perception/waypoint.py WaypointParams (seed values; radians in *_rad)
        min_area_px: 150.0
        max_area_px: 15000.0
        require_taller_than_wide: true
        bottom_margin_px: 1.0
        roi_fraction: 0.125
        min_valid_depth_px: 1
        min_depth_m: 0.75
        max_depth_m: 8.0
        offset_dist_m: 0.1
        use_foot_point: true
        virtual_offset_widths: 6.0
        gate_min_width_m: 0.6
        gate_max_width_m: 2.5
        max_gate_normal_rad: 1.0471975511965976
        require_below_camera: true
        floor_z_m: -0.24
        direction_arrow_m: 0.3

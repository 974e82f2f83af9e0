# cone-mission: the mission tree's tunables (behaviours/config.py), the values the simulator's bench
# runs with (tests/behaviours/test_config.py checks that only start and goal differ from them).
# Poses in the map frame: [x m, y m, yaw deg] or the seed's 'x, y, TurtleBot4Directions.NAME'.
# Referenced by ros/params/mission.yaml (mission_config); `cone-mission robot --config FILE`
# overrides it. Units: m, s, rad/s; angles in keys named *_deg.
start: [-19.5, 0.0, 0.0]
goal: 11.8, -9.81, TurtleBot4Directions.NORTH
tick_rate_hz: 10.0
waypoints: {min_observations: 2, queue_size: 10, observation_max_age_s: 15.0, outlier_distance_m: 2.0,
  goal_beyond_gate_m: 0.55, resend_distance_m: 0.25, no_progress_timeout_s: 15.0,
  progress_min_m: 0.1, finished_radius_m: 0.8}
view_around:
  enabled: true
  angles_deg: [-15.0, 30.0, -15.0]
  pause_s: 0.5
  turn_rate_rad_s: 0.6
  angular_accel_rad_s2: 3.2
  heading_tolerance_deg: 2.0
  time_limit_s: 15.0
relocalize: {circle_radius_m: 0.2, circle_speed_m_s: 0.2, pause_fraction: 0.3333333333333333,
  turn_rate_rad_s: 0.6, room_margin_m: 0.1, robot_radius_m: 0.175, max_attempts: 6,
  time_limit_s: 120.0, request_timeout_s: 5.0, settle_s: 1.0, local_std_xy_m: 1.0,
  local_std_yaw_rad: 0.8, local_check_s: 5.0, retry_std_xy_m: 0.3, retry_std_yaw_rad: 0.3,
  trusted_prior_m: 3.0, recheck_window_s: 30.0, leg_m: 3.0, leg_min_m: 1.0, leg_speed_m_s: 0.2,
  leg_wall_margin_m: 0.4, leg_cone_margin_m: 0.3, leg_fresh_s: 1.0,
  leg_back_off_m: 0.4, return_min_m: 1.0, return_time_s: 60.0}
costmap: {clear_timeout_s: 2.0}
final_goal: {max_attempts: 20}
sides: {red: left, orange: left, yellow: right, blue: right, green: none}

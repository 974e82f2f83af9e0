"""Parameters of the simulated TurtleBot4 world (one place, all SI units, sim time).

Owns :class:`SimParams` and its parts. Defaults are the TurtleBot4 facts and seed values of
shared/SPEC.md sections 4-5 where those exist, and documented choices otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class BaseParams:
    """Differential-drive base (SPEC 4: the seed's velocity smoother limits)."""

    radius: float = 0.17          # contact disc (m)
    max_v: float = 0.26           # m/s (forward and backward)
    max_w: float = 1.0            # rad/s
    max_acc: float = 2.5          # m/s^2
    max_alpha: float = 3.2        # rad/s^2
    cmd_vel_timeout_s: Optional[float] = None  # zero a drive() command older than this; None = hold


@dataclass
class OdometryParams:
    """Wheel odometry noise: the AMCL/Thrun odometry model with the seed's alpha1-4 = 0.2.

    The true motion of each step is split into rot1, trans, rot2; each part gets Gaussian
    noise. So that drift does not depend on ``dt``, variances grow *linearly* with the motion
    (a random walk): per step var(rot) = segment_m * (alpha1 |rot| + alpha2 |trans|),
    var(trans) = segment_m * (alpha3 |trans| + alpha4 (|rot1| + |rot2|)). The alpha model holds
    exactly for a motion segment of length ``segment_m`` (m, also used as rad). With the
    default 1e-5, 1 sigma after 30 m straight: heading 0.6 deg, lateral 0.2 m (the heading
    error integrates), along track 1 cm; a full turn in place adds about 0.2 deg. The seed's AMCL
    alphas are, as usual, a deliberate over-estimate of a Create3's odometry.
    """

    alpha1: float = 0.2   # rot from rot
    alpha2: float = 0.2   # rot from trans
    alpha3: float = 0.2   # trans from trans
    alpha4: float = 0.2   # trans from rot
    segment_m: float = 1e-5


@dataclass
class LidarParams:
    """RPLIDAR A1 at the robot centre, scan plane above the cones (they are never seen)."""

    beams: int = 360
    range_min: float = 0.15
    range_max: float = 12.0
    sigma: float = 0.03           # Gaussian range noise (m)
    rate_hz: float = 5.0          # RPLIDAR A1 spins at about 5.5 Hz
    mount_x: float = 0.0          # lidar position in base_link (m); scan given in base_link


@dataclass
class CameraSimParams:
    """Geometric OAK-D: visibility, box noise, latency and the pipeline's busy time (sim time)."""

    rate_hz: float = 10.0
    latency_s: float = 0.3        # capture -> observation available (SPEC 4: 150-800 ms measured)
    processing_s: float = 0.12    # pipeline busy per processed frame; frames arriving while busy are dropped
    min_range: float = 0.3        # m, camera to cone centre
    max_range: float = 8.0
    box_noise_px: float = 1.0     # Gaussian noise on each box edge (px)
    dropout: float = 0.05         # probability that a visible cone is missed in a frame
    depth_sigma_m: float = 0.02   # depth noise: sigma = depth_sigma_m + depth_sigma_per_m2 * d^2
    depth_sigma_per_m2: float = 0.003
    gates_per_frame: int = 1      # the seed used only the nearest gate; 0 = all
    cone_base_radius: float = 0.075
    cone_height: float = 0.18
    detector: str = ""            # rendered camera: a perception.detectors spec ("" = the default detector)


@dataclass
class NavParams:
    """Navigation server (Nav2 NavigateToPose semantics; seed values of SPEC 5)."""

    xy_goal_tolerance: float = 0.25
    plan_tolerance: float = 0.5            # NavFn tolerance
    use_astar: bool = True
    replan_hz: float = 1.0                 # global replanning (skipped when nothing changed)
    progress_min_m: float = 0.5            # progress checker: move this far ...
    progress_window_s: float = 10.0        # ... within this time, else the goal fails
    replan_fail_s: float = 3.0             # consecutive failed replans for this long => goal fails
    local_replan_s: float = 5.0            # replan this often while local obstacles change (shortcuts)
    blocked_check_m: float = 3.0           # a local obstacle on this much of the plan ahead => replan
    cone_replan_m: float = 0.1             # a known cone moved this much => replan (0.03 m near the path)
    door_margin_m: float = 0.25            # a one-way door closes once the robot is this far through (> radius)
    far_door_m: float = 3.0                # with no plan, closed doors this far away may open (nav.py)
    # local costmap (lidar)
    obstacle_range: float = 2.5
    local_decay_s: float = 3.0             # unseen local obstacle cells are forgotten after this
    map_explained_m: float = 0.12          # lidar hits this close to a map wall are the wall itself
    # path follower (regulated pure pursuit with rotate-to-heading)
    lookahead_min: float = 0.3
    lookahead_max: float = 0.6
    lookahead_time: float = 1.5
    rotate_to_heading_angle: float = 0.785
    rotate_gain: float = 2.0
    min_curvature_radius: float = 0.6      # slow down on tighter curves
    approach_dist: float = 0.5             # slow down within this distance of the goal
    min_approach_v: float = 0.06
    slow_near_obstacle_m: float = 0.35     # clearance under which speed is reduced
    min_v_near_obstacle: float = 0.08
    # safety layer (lidar + known cones + tracked moving obstacles)
    safety_horizon_s: float = 1.2
    safety_margin: float = 0.025           # extra clearance to static points (m)
    moving_margin: float = 0.10            # extra clearance to predicted moving obstacles (m)
    moving_speed_min: float = 0.08         # tracked clusters faster than this are moving (m/s)
    evade_horizon_s: float = 2.5           # moving obstacles are predicted this far ahead
    evade_commit_s: float = 0.6            # an evasive command is kept this long (no dithering)
    moving_predict_s: float = 6.0          # replans keep off where moving obstacles head ...
    moving_detour_max_m: float = 3.0       # ... unless that makes the path this much longer
    along_cos_min: float = 0.7             # ... for obstacles moving along the way (|cos| above this)
    walkway_memory_s: float = 12.0         # ... and off where people walked this recently (if that costs little)
    walkway_min_age_s: float = 1.5         # a person turns where they turned on a pass this much older
    cluster_gap: float = 0.15


@dataclass
class ManoeuvreParams:
    """The simulated behavior server (Nav2 ``behavior_server``: spin, back up, drive on
    heading, wait; the TurtleBot4 Jazzy nav2.yaml values)."""

    simulate_ahead_time: float = 2.0       # s of motion checked for collision ahead of a back-up
    max_rotational_vel: float = 1.0        # rad/s
    min_rotational_vel: float = 0.4        # rad/s
    rotational_acc_lim: float = 3.2        # rad/s^2
    collision_margin: float = 0.02         # m between the robot disc and a sensed point


@dataclass
class ServiceParams:
    """Asynchronous services (clear costmap, relocalize): completion delay in sim seconds."""

    delay_s: float = 0.2


@dataclass
class TruthLocalizationParams:
    """The 'truth' localization mode (``SimParams.localization = "truth"``): odometry + drift.

    Health = exp(-0.5 ((e_xy / sigma_xy)^2 + (e_yaw / sigma_yaw)^2)) from the error between
    the estimate and the true pose; localized when health >= threshold.
    """

    sigma_xy: float = 0.5
    sigma_yaw: float = 0.35
    threshold: float = 0.3
    around_accept_sigmas: float = 3.0   # request_around snaps to truth only within this many stds


@dataclass
class SimParams:
    """Everything the simulator needs besides the scenario, the map and the seed."""

    dt: float = 0.05
    base: BaseParams = field(default_factory=BaseParams)
    odom: OdometryParams = field(default_factory=OdometryParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    camera: CameraSimParams = field(default_factory=CameraSimParams)
    nav: NavParams = field(default_factory=NavParams)
    services: ServiceParams = field(default_factory=ServiceParams)
    manoeuvres: ManoeuvreParams = field(default_factory=ManoeuvreParams)
    truth_loc: TruthLocalizationParams = field(default_factory=TruthLocalizationParams)
    localization: str = "mcl"     # mission.sim.backend.LOCALIZERS key: "mcl" (Monte Carlo on the scan) | "truth" (mission/sim/localizer.py)
    camera_mode: str = "geometric"  # mission.sim.backend.CAMERAS key: "geometric" | "rendered"
    camera_enabled: bool = True
    lidar_enabled: bool = True

"""The robot port: the one interface between decision code and the world.

Every backend (the in-process simulator, the ROS 2 adapter, the scripted test backend)
implements :class:`Robot`; :class:`NullRobot` is the backend of an empty world, for building
(and drawing) the tree where there is no backend. Behaviours talk to nothing else besides the blackboard.

Conventions: poses in the ``map`` frame (REP-105), metres and radians, velocities in
m/s and rad/s in ``base_link`` (x forward, z up). Time is the backend's clock in seconds
(simulated time in the simulator, ROS time on the robot): decision code never reads the
wall clock.

Navigation follows Nav2's ``NavigateToPose`` action semantics: a goal is accepted, becomes
active, and ends succeeded, failed (aborted) or canceled. Sending a new goal preempts the
running one, which ends without success; results are tracked by goal id so that a
superseded goal's result is never mistaken for the current one's.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Protocol, Sequence, runtime_checkable

import numpy as np

from localization.scan import free_distances
from perception.observation import ConeObservation, GateObservation
from planning.geometry import Pose2D
from planning.rules import Cone, Gate


class GoalStatus(enum.Enum):
    """Life cycle of one navigation goal (action_msgs/GoalStatus, reduced)."""

    PENDING = "pending"  # sent, not yet accepted
    ACTIVE = "active"  # accepted and executing
    SUCCEEDED = "succeeded"
    FAILED = "failed"  # aborted by the server, or rejected
    CANCELED = "canceled"  # canceled on request or preempted by a newer goal
    UNKNOWN = "unknown"  # the backend knows no goal with this id

    @property
    def done(self) -> bool:
        return self in (GoalStatus.SUCCEEDED, GoalStatus.FAILED, GoalStatus.CANCELED, GoalStatus.UNKNOWN)


@dataclass(frozen=True)
class GoalState:
    """What the backend knows of one goal: status and Nav2 feedback (distance remaining, m)."""

    goal_id: int
    status: GoalStatus
    distance_remaining: Optional[float] = None


class CallStatus(enum.Enum):
    """State of one asynchronous service call (clear costmap, relocalize)."""

    PENDING = "pending"
    SUCCEEDED = "succeeded"
    FAILED = "failed"


@dataclass
class ServiceCall:
    """Handle to an asynchronous service call; the backend fills in the outcome later.

    ``started`` is the backend time at which the call was made; callers bound their wait on
    the backend clock and treat a call still pending past their timeout as failed.
    """

    name: str
    started: float
    status: CallStatus = CallStatus.PENDING
    error: str = ""

    def succeed(self) -> None:
        self.status = CallStatus.SUCCEEDED

    def fail(self, error: str) -> None:
        self.status = CallStatus.FAILED
        self.error = error

    @property
    def done(self) -> bool:
        return self.status is not CallStatus.PENDING


@dataclass(frozen=True)
class PoseEstimate:
    """The estimated pose (map frame) and how much to trust it.

    health: localization health in [0, 1], 1 = scan matches the map well at the estimate
            with a tight spread (see localization/health.py for the threshold).
    localized: the backend's verdict that health is above its threshold.
    stamp: backend time of the estimate (s).
    odom: base_link in the odom frame now (dead reckoning: smooth, no jumps when localization
          re-initialises), None where the backend has none.
    """

    pose: Pose2D
    health: float = 1.0
    localized: bool = True
    stamp: float = 0.0
    odom: Optional[Pose2D] = None


@dataclass(frozen=True)
class ScanSummary:
    """What the manoeuvres need of the lidar: free distance around the robot (m).

    clearance: smallest valid range in the whole scan, measured from the robot centre.
    free_m:    free distance (m, from the robot centre) of a strip ``strip_half_width_m`` to each
               side along each of :data:`~localization.scan.FREE_HEADINGS` directions in
               base_link, k * 2 pi / n counter-clockwise from ahead; given, or () to have
               :meth:`free_distances` work it out from ``hits`` when asked (only the
               relocalize branch needs it: no cost on every scan).
    hits:      a callable giving the scan's hits, (m, 2) in base_link (m); None: not known.
    """

    clearance: float
    stamp: float = 0.0
    free_m: tuple = ()
    hits: Optional[Callable[[], np.ndarray]] = field(default=None, compare=False, repr=False)
    range_max: float = math.inf
    strip_half_width_m: float = 0.275

    def free_distances(self) -> tuple:
        """``free_m``, worked out (once) from ``hits`` when not given; () when neither is known."""
        if self.free_m or self.hits is None:
            return tuple(self.free_m)
        cached = self.__dict__.get("_free")
        if cached is None:
            cached = free_distances(self.hits(), self.strip_half_width_m, self.range_max)
            object.__setattr__(self, "_free", cached)
        return cached


@dataclass
class PlanningConstraints:
    """The known cones and gates that the planner must respect (map frame).

    cones: real cones (obstacles, base radius 0.075 m).
    gates: gates with their legal direction; a gate approached from its wrong side is a
           closed one-way door, and its outer flanks (cone to nearest wall) are closed;
           gates already passed stay in the list (they still constrain the path).
    """

    cones: Sequence[Cone] = field(default_factory=tuple)
    gates: Sequence[Gate] = field(default_factory=tuple)


@runtime_checkable
class Robot(Protocol):
    """The port every backend implements. All methods return promptly (never block)."""

    # -- clock -----------------------------------------------------------------------
    def now(self) -> float:
        """Backend time in seconds (sim time, or ROS time honouring use_sim_time)."""

    # -- navigation (Nav2 NavigateToPose) ------------------------------------------
    def navigate_to(self, goal: Pose2D) -> int:
        """Send a goal (map frame); preempts any running goal. Returns the new goal's id."""

    def goal_state(self, goal_id: int) -> GoalState:
        """Status and feedback of a goal sent earlier (UNKNOWN for ids never sent)."""

    def cancel_goal(self, goal_id: int) -> None:
        """Ask the server to cancel a goal; a goal already done is left alone."""

    # -- velocity (cmd_vel; only while no goal is active) -------------------------
    def drive(self, v: float, w: float) -> None:
        """Command base velocity: v forward (m/s), w counter-clockwise (rad/s)."""

    def stop(self) -> None:
        """Command zero velocity."""

    # -- services -----------------------------------------------------------------
    def clear_local_costmap(self) -> ServiceCall:
        """Clear the local costmap entirely (asynchronous)."""

    def request_relocalization(self, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                               std_yaw: float = 0.5) -> ServiceCall:
        """Re-initialise localization: globally over the free space when ``around`` is None,
        else around that pose with the given standard deviations (m, rad)."""

    # -- observations -------------------------------------------------------------
    def pose_estimate(self) -> Optional[PoseEstimate]:
        """Latest estimated pose in the map frame, None while no estimate exists."""

    def kidnapped(self) -> bool:
        """The lift flag (Create3 /kidnap_status): True while the robot is off the floor."""

    def scan_summary(self) -> Optional[ScanSummary]:
        """Latest lidar summary, None while no scan arrived."""

    def take_gate_observations(self) -> list[GateObservation]:
        """Gate observations (map frame) produced since the last call, oldest first."""

    def take_cone_observations(self) -> list[ConeObservation]:
        """Cones with no side rule (green; map frame) seen since the last call, oldest first:
        obstacles, never targets."""

    # -- planning input -----------------------------------------------------------
    def set_planning_constraints(self, constraints: PlanningConstraints) -> None:
        """Tell the planner the known cones and gates (Nav2 costmap points on the robot)."""


@runtime_checkable
class Manoeuvres(Protocol):
    """Optional capability of a backend: the mission's own manoeuvres as bounded motions that
    the backend's safety chain carries out (on the robot: Nav2's behavior server, through the
    velocity smoother and collision monitor). A backend without it is driven with
    :meth:`Robot.drive`. Each returns at once; the call ends when the motion does (FAILED on a
    collision stop, a missing server or the time allowance). :meth:`Robot.stop` ends a running
    one. Units: radians (counter-clockwise positive), metres, m/s, seconds.
    """

    def spin(self, angle_rad: float, time_allowance_s: float = 10.0) -> ServiceCall:
        """Turn in place by ``angle_rad`` (relative, about base_link z, counter-clockwise
        positive; measured by odometry; Nav2 ``Spin``'s ``target_yaw``). SUCCEEDED once turned;
        FAILED on a predicted collision, after ``time_allowance_s``, without a server, or when
        ended early (:meth:`Robot.drive`/:meth:`Robot.stop`, a navigation goal)."""

    def back_up(self, distance_m: float, speed_m_s: float = 0.1,
                time_allowance_s: float = 10.0) -> ServiceCall:
        """Drive ``distance_m`` (> 0) straight backwards at ``speed_m_s`` (> 0): along
        base_link -x, the distance measured by odometry from where the call starts (Nav2
        ``BackUp``: ``target.x`` = distance, ``speed``). The backend checks the footprint
        against what it senses (its local costmap, Nav2's ``simulate_ahead_time``) and ends
        FAILED, stopped short, on a predicted collision; it knows nothing of cone rules: the
        caller checks that the way behind passes no cone (SPEC section 1). FAILED also after
        ``time_allowance_s``, without a server, or when ended early (as :meth:`spin`);
        SUCCEEDED once the distance is driven."""

    def drive_on_heading(self, distance_m: float, speed_m_s: float = 0.1,
                         time_allowance_s: float = 10.0) -> ServiceCall:
        """Drive ``distance_m`` straight on along the current heading (negative: backwards)."""

    def wait(self, duration_s: float) -> ServiceCall:
        """Stand still for ``duration_s`` (backend clock); SUCCEEDED then, FAILED when ended early."""


class NullRobot:
    """A :class:`Robot` in an empty world with a stopped clock: no pose, scan or observations
    ever; goals are unknown to it and service calls fail at once. Enough to build and draw the
    tree (``cone-mission tree``) without a backend. A mission ticked over it ends with
    ``no_legal_path`` once every attempt at the final goal came back unknown."""

    def now(self) -> float:
        return 0.0

    def navigate_to(self, goal: Pose2D) -> int:
        return 0

    def goal_state(self, goal_id: int) -> GoalState:
        return GoalState(goal_id, GoalStatus.UNKNOWN)

    def cancel_goal(self, goal_id: int) -> None:
        return None

    def drive(self, v: float, w: float) -> None:
        return None

    def stop(self) -> None:
        return None

    def clear_local_costmap(self) -> ServiceCall:
        return self._no_service("clear_local_costmap")

    def request_relocalization(self, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                               std_yaw: float = 0.5) -> ServiceCall:
        return self._no_service("relocalization")

    def pose_estimate(self) -> Optional[PoseEstimate]:
        return None

    def kidnapped(self) -> bool:
        return False

    def scan_summary(self) -> Optional[ScanSummary]:
        return None

    def take_gate_observations(self) -> list[GateObservation]:
        return []

    def take_cone_observations(self) -> list[ConeObservation]:
        return []

    def set_planning_constraints(self, constraints: PlanningConstraints) -> None:
        return None

    def _no_service(self, name: str) -> ServiceCall:
        call = ServiceCall(name, self.now())
        call.fail("no backend")
        return call

"""The recovery branch: one bounded, rule-aware round after a failed navigation goal.

When a navigation goal (a waypoint or the final goal) fails -- Nav2 found no path or made no
progress -- the navigating behaviour posts a request (``waypoint_failed_at`` /
``final_goal_failed_at``) and the recovery branch, which sits above both, runs one round on
the next tick: clear the costmap, wait (a person in the way may pass), back up -- only as far
as that passes no known cone (SPEC section 1: backing up past a cone is a pass, backing out of
a gate crosses it against its direction) -- and spin in place (pure rotation passes nothing).
Then the goal is retried; the navigating behaviour decides when to give up (``recovery``
config). Each step sits under a :class:`~behaviours.timeout.ClockTimeout` and a
``FailureIsSuccess`` in the tree: a step that cannot run is skipped, the round goes on. A kidnap
preempts the round (the kidnap guard is higher) and supersedes the request.

Back-up and spin go through the backend's :class:`~behaviours.robot.Manoeuvres` (Nav2's
behavior server on the robot, whose collision checker stops short of sensed obstacles) when it
has them, else through :meth:`~behaviours.robot.Robot.drive` closed-loop on the estimated pose.
"""
from __future__ import annotations

import math
from typing import Iterable, Optional, Sequence

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.robot import CallStatus, Manoeuvres, ServiceCall
from behaviours.view_around import turn_rate
from planning.geometry import Pose2D, wrap_angle
from planning.rules import Cone

PASS_RADIUS_M = 1.5  # SPEC section 1: a cone passes only while within this distance


def straight_room(pose: Pose2D, heading: float, distance_m: float, cones: Iterable[Cone],
                  margin_m: float = 0.15, pass_radius_m: float = PASS_RADIUS_M) -> float:
    """How far (m, at most ``distance_m``) the robot at ``pose`` may drive straight along the map
    heading ``heading`` (rad) without passing any of ``cones`` (map frame).

    A cone ``s`` m ahead along the direction of motion and within ``pass_radius_m`` sideways
    goes from ahead to behind once the robot has driven ``s`` m -- a pass (SPEC section 1; the
    rule counts motion in any direction). The room ends ``margin_m`` before the nearest such
    cone (the estimate and the judge's hysteresis); cones behind never pass."""
    room = float(distance_m)
    hx, hy = math.cos(heading), math.sin(heading)
    for cone in cones:
        dx, dy = cone.x - pose.x, cone.y - pose.y
        ahead = dx * hx + dy * hy
        lateral = abs(dx * hy - dy * hx)
        if ahead <= -margin_m or lateral > pass_radius_m + margin_m:
            continue
        room = min(room, ahead - margin_m)
    return max(room, 0.0)


def backup_room(pose: Pose2D, distance_m: float, cones: Iterable[Cone], margin_m: float = 0.15,
                pass_radius_m: float = PASS_RADIUS_M) -> float:
    """How far (m, at most ``distance_m``) the robot at ``pose`` may back up straight (along its
    -x axis) without passing any of ``cones`` (map frame): :func:`straight_room` along -heading;
    cones beside or ahead never pass."""
    return straight_room(pose, pose.yaw + math.pi, distance_m, cones, margin_m, pass_radius_m)


def known_cones(tracks: Sequence, cones: Sequence[Cone], gates: Sequence) -> list[Cone]:
    """Every cone the tree knows: the gate tracks' real cones (fusion tracks) and the merged
    known cones and gates (fusion seed)."""
    out = list(cones)
    for gate in gates:
        out += [gate.left, gate.right]
    for track in tracks:
        out += list(track.cones)
    return out


class _Manoeuvre(MissionBehaviour):
    """A motion through the backend's Manoeuvres (one ServiceCall) or, without them, by
    :meth:`drive` closed-loop on the estimated pose. Subclasses set up :meth:`start` and the
    fallback :meth:`drive_step`; the motion is stopped when the behaviour is preempted."""

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.call: Optional[ServiceCall] = None
        self.fallback = False
        self.origin: Optional[Pose2D] = None
        self.last_t = 0.0

    @property
    def manoeuvres(self) -> Optional[Manoeuvres]:
        robot = self.robot
        return robot if isinstance(robot, Manoeuvres) else None

    def begin(self, make_call) -> None:
        """Start the motion: ``make_call(manoeuvres)`` where the backend has them."""
        self.call = None
        self.fallback = self.manoeuvres is None
        self.last_t = self.now()
        if self.fallback:
            return
        try:
            self.call = make_call(self.manoeuvres)
        except Exception as err:  # a failing backend must not stop the mission
            self.call = None
            self.feedback_message = f"raised: {err}"
            self.context.event("service_failed", service=self.name, error=str(err))

    def call_status(self) -> Status:
        if self.call is None:
            return Status.FAILURE
        if self.call.status is CallStatus.SUCCEEDED:
            return Status.SUCCESS
        if self.call.status is CallStatus.FAILED:
            self.feedback_message = f"failed: {self.call.error}"
            self.context.event("recovery_step_failed", step=self.name, error=self.call.error)
            return Status.FAILURE
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        running = self.call is not None and not self.call.done
        if self.fallback or (new_status == Status.INVALID and running):
            self.robot.stop()  # ends a running manoeuvre too (Manoeuvres contract)
        self.call = None
        self.fallback = False


class WaitForWay(MissionBehaviour):
    """wait -- stand still for ``recovery.wait_s`` (a person in the way may pass); SUCCESS then.

    Blackboard:
        reads: none
        writes: none
    """

    NAME = "wait"

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.until = 0.0

    def initialise(self) -> None:
        self.until = self.now() + self.config.recovery.wait_s
        self.robot.stop()

    def update(self) -> Status:
        self.robot.stop()
        left = self.until - self.now()
        if left <= 1e-9:
            return Status.SUCCESS
        self.feedback_message = f"{left:.1f} s left"
        return Status.RUNNING


class BackUpIfClear(_Manoeuvre):
    """back up -- straight back ``recovery.backup_m`` at ``backup_speed_m_s``, cut short where it
    would pass a known cone (:func:`backup_room`); FAILURE (skipped) when less than
    ``backup_min_m`` is left, without a pose estimate, or when the backend's collision check
    stops it. Without backend manoeuvres it drives closed-loop on the estimated pose and also
    keeps within the scan's clearance.

    Blackboard:
        reads: ``pose``, ``gate_tracks``, ``known_cones``, ``known_gates``, ``clearance_m``,
            ``obstacle_cones``
        writes: none
    """

    NAME = "back up"
    READS = ("pose", "gate_tracks", "known_cones", "known_gates", "clearance_m", "obstacle_cones")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.distance = 0.0

    def initialise(self) -> None:
        cfg = self.config.recovery
        self.distance = 0.0
        self.call, self.fallback = None, False
        estimate = self.bb.pose
        if estimate is None:
            self.feedback_message = "no pose estimate"
            return
        cones = known_cones(self.bb.gate_tracks, self.bb.known_cones, self.bb.known_gates) + list(self.bb.obstacle_cones)
        room = backup_room(estimate.pose, cfg.backup_m, cones, cfg.backup_cone_margin_m)
        if self.manoeuvres is None:
            clearance = self.bb.clearance_m
            behind = 0.0 if clearance is None else clearance - self.config.relocalize.robot_radius_m - 0.1
            room = min(room, max(behind, 0.0))
        if room < cfg.backup_min_m:
            self.feedback_message = f"no room behind ({room:.2f} m): a cone would be passed or too close"
            self.context.event("recovery_backup_skipped", room_m=round(room, 3))
            return
        self.distance = room
        self.origin = estimate.pose
        self.context.event("recovery_backup", distance_m=round(room, 3))
        self.begin(lambda m: m.back_up(room, cfg.backup_speed_m_s, cfg.step_time_limit_s))

    def update(self) -> Status:
        if self.distance <= 0.0:
            return Status.FAILURE
        if not self.fallback:
            return self.call_status()
        estimate = self.bb.pose
        if estimate is None or self.origin is None:
            return Status.FAILURE
        done = estimate.pose.distance_to(self.origin)
        if done >= self.distance - 0.01:
            self.robot.stop()
            return Status.SUCCESS
        self.robot.drive(-self.config.recovery.backup_speed_m_s, 0.0)
        self.feedback_message = f"{self.distance - done:.2f} m to go"
        return Status.RUNNING


class SpinInPlace(_Manoeuvre):
    """spin -- turn in place by ``recovery.spin_deg`` (pure rotation passes no cone); SUCCESS
    once turned, FAILURE when the backend's manoeuvre fails or no pose estimate exists for the
    fallback.

    Blackboard:
        reads: ``pose``
        writes: none
    """

    NAME = "spin"
    READS = ("pose",)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.target_yaw: Optional[float] = None
        self.w = 0.0

    def initialise(self) -> None:
        cfg = self.config.recovery
        angle = math.radians(cfg.spin_deg)
        estimate = self.bb.pose
        self.target_yaw = None if estimate is None else wrap_angle(estimate.pose.yaw + angle)
        self.w = 0.0
        self.begin(lambda m: m.spin(angle, cfg.step_time_limit_s))

    def update(self) -> Status:
        if not self.fallback:
            return self.call_status()
        estimate = self.bb.pose
        if estimate is None or self.target_yaw is None:
            return Status.FAILURE
        now = self.now()
        dt, self.last_t = now - self.last_t, now
        error = wrap_angle(self.target_yaw - estimate.pose.yaw)
        if abs(error) < math.radians(2.0):
            self.robot.stop()
            return Status.SUCCESS
        cfg = self.config.recovery
        self.w = turn_rate(error, self.w, dt, cfg.spin_rate_rad_s, self.config.view_around.angular_accel_rad_s2)
        self.robot.drive(0.0, self.w)
        self.feedback_message = f"{math.degrees(error):.0f} deg to go"
        return Status.RUNNING


class EndRecoveryRound(MissionBehaviour):
    """recovery round done -- records the round (``recovery_done``, ``recovery_rounds``) so
    that the failed goal is retried on the next tick; always SUCCESS.

    Blackboard:
        reads: none
        writes: ``recovery_done``, ``recovery_rounds``
    """

    NAME = "recovery round done"
    WRITES = ("recovery_done", "recovery_rounds")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.rounds = 0

    def update(self) -> Status:
        self.rounds += 1
        self.bb.recovery_done = self.now()
        self.bb.recovery_rounds = self.rounds
        self.context.event("recovery_round", round=self.rounds)
        return Status.SUCCESS

"""A scripted test backend: the project's own implementation of its own port, for tests.

Time only moves when a test calls :meth:`ScriptedRobot.advance`; goals, service calls and
observations change only when the test says so. Velocity commands are integrated into the
pose (unicycle, no noise) so that manoeuvres can be checked.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from behaviours.robot import (CallStatus, GoalState, GoalStatus, PlanningConstraints, PoseEstimate,
                           ScanSummary, ServiceCall)
from perception.observation import ConeObservation, ConeSighting, GateObservation
from planning.geometry import Point2D, Pose2D, wrap_angle


@dataclass
class GoalRecord:
    goal_id: int
    goal: Pose2D
    sent_at: float
    status: GoalStatus = GoalStatus.ACTIVE
    distance_remaining: Optional[float] = None


@dataclass
class DriveOnlyRobot:
    """The scripted backend without the optional Manoeuvres (spin, back_up, ...): the tree
    then drives its manoeuvres itself through drive()."""

    t: float = 0.0
    pose: Pose2D = Pose2D(0.0, 0.0, 0.0)
    health: float = 1.0
    localized: bool = True
    lifted: bool = False
    clearance: Optional[float] = 3.0
    free: tuple = ()  # ScanSummary.free_m: free distance (m) per heading, () = not said
    service_mode: str = "succeed"  # succeed | fail | hang | raise (clear costmap + relocalize)
    integrate_motion: bool = True
    goals: dict[int, GoalRecord] = field(default_factory=dict)
    canceled: list[int] = field(default_factory=list)
    commands: list[tuple[float, float, float]] = field(default_factory=list)  # (t, v, w)
    clear_calls: list[ServiceCall] = field(default_factory=list)
    reloc_calls: list[tuple[ServiceCall, Optional[Pose2D], tuple[float, float]]] = field(default_factory=list)
    constraints: list[PlanningConstraints] = field(default_factory=list)
    _observations: list[GateObservation] = field(default_factory=list)
    _cone_observations: list[ConeObservation] = field(default_factory=list)
    _next_goal: int = 1
    _v: float = 0.0
    _w: float = 0.0
    manoeuvre_mode: str = "complete"  # complete (integrate, then succeed) | fail | hang | raise
    manoeuvres: list = field(default_factory=list)  # (name, args, ServiceCall)
    _motion: Optional[list] = None  # [call, remaining (m or rad), v, w]

    # -- the port -------------------------------------------------------------------
    def now(self) -> float:
        return self.t

    def navigate_to(self, goal: Pose2D) -> int:
        for record in self.goals.values():
            if record.status in (GoalStatus.ACTIVE, GoalStatus.PENDING):
                record.status = GoalStatus.CANCELED  # Nav2: a new goal preempts the running one
        goal_id = self._next_goal
        self._next_goal += 1
        self.goals[goal_id] = GoalRecord(goal_id, goal, self.t, distance_remaining=self.pose.distance_to(goal))
        self._v = self._w = 0.0
        self._end_motion("ended by a navigation goal")
        return goal_id

    def goal_state(self, goal_id: int) -> GoalState:
        record = self.goals.get(goal_id)
        if record is None:
            return GoalState(goal_id, GoalStatus.UNKNOWN)
        return GoalState(goal_id, record.status, record.distance_remaining)

    def cancel_goal(self, goal_id: int) -> None:
        record = self.goals.get(goal_id)
        if record is not None and not record.status.done:
            record.status = GoalStatus.CANCELED
            self.canceled.append(goal_id)

    def drive(self, v: float, w: float) -> None:
        self.commands.append((self.t, v, w))
        self._v, self._w = v, w
        self._end_motion("ended by a velocity command")

    def _end_motion(self, why: str) -> None:
        if self._motion is not None and not self._motion[0].done:
            self._motion[0].fail(why)
        self._motion = None

    def stop(self) -> None:
        self.drive(0.0, 0.0)

    def _call(self, name: str) -> ServiceCall:
        if self.service_mode == "raise":
            raise RuntimeError(f"{name} service unavailable")
        call = ServiceCall(name, self.t)
        if self.service_mode == "succeed":
            call.succeed()
        elif self.service_mode == "fail":
            call.fail("service reported failure")
        return call

    def clear_local_costmap(self) -> ServiceCall:
        call = self._call("clear_local_costmap")
        self.clear_calls.append(call)
        return call

    def request_relocalization(self, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                               std_yaw: float = 0.5) -> ServiceCall:
        call = self._call("relocalize")
        self.reloc_calls.append((call, around, (std_xy, std_yaw)))
        return call

    def pose_estimate(self) -> Optional[PoseEstimate]:
        return PoseEstimate(self.pose, self.health, self.localized, self.t)

    def kidnapped(self) -> bool:
        return self.lifted

    def scan_summary(self) -> Optional[ScanSummary]:
        return None if self.clearance is None else ScanSummary(self.clearance, self.t, self.free)

    def take_gate_observations(self) -> list[GateObservation]:
        out, self._observations = self._observations, []
        return out

    def take_cone_observations(self) -> list[ConeObservation]:
        out, self._cone_observations = self._cone_observations, []
        return out

    def set_planning_constraints(self, constraints: PlanningConstraints) -> None:
        self.constraints.append(constraints)

    # -- scripting ------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Move time on by ``dt`` s, integrating the last velocity command (or the running
        manoeuvre) when no goal runs."""
        v, w = self._v, self._w
        motion = self._motion
        if motion is not None:
            call, remaining, v, w = motion
            rate = (abs(v) + abs(w)) or 1.0  # a wait counts seconds
            if remaining < rate * dt:
                dt_move = remaining / rate
            else:
                dt_move = dt
        else:
            dt_move = dt
        if self.integrate_motion and not self.active_goal() and not self.lifted:
            yaw = self.pose.yaw + w * dt_move
            self.pose = Pose2D(self.pose.x + v * dt_move * math.cos(self.pose.yaw),
                               self.pose.y + v * dt_move * math.sin(self.pose.yaw), wrap_angle(yaw))
        if motion is not None:
            motion[1] -= ((abs(v) + abs(w)) or 1.0) * dt_move
            if motion[1] <= 1e-9:
                motion[0].succeed()
                self._motion = None
        self.t = round(self.t + dt, 9)

    def active_goal(self) -> Optional[GoalRecord]:
        for record in self.goals.values():
            if record.status in (GoalStatus.ACTIVE, GoalStatus.PENDING):
                return record
        return None

    def finish_active(self, status: GoalStatus) -> GoalRecord:
        record = self.active_goal()
        assert record is not None, "no active goal"
        record.status = status
        return record

    def see_gate(self, x: float, y: float, direction: float = 0.0, reversed_: bool = False,
                 stamp: Optional[float] = None, width: float = 1.0, single: bool = False) -> GateObservation:
        """Queue one observation of a gate centred at (x, y) with the given legal direction."""
        half = width / 2.0
        lx, ly = x - half * math.sin(direction), y + half * math.cos(direction)
        rx, ry = x + half * math.sin(direction), y - half * math.cos(direction)
        obs = GateObservation(
            stamp=self.t if stamp is None else stamp, target=Point2D(x, y), direction=direction,
            left=ConeSighting(lx, ly, "red"), right=ConeSighting(rx, ry, "yellow", virtual=single),
            distance=self.pose.distance_to(Point2D(x, y)), reversed=reversed_)
        self._observations.append(obs)
        return obs

    def see_cone(self, x: float, y: float, colour: str = "green", stamp: Optional[float] = None) -> ConeObservation:
        """Queue one observation of a cone with no side rule at (x, y)."""
        obs = ConeObservation(self.t if stamp is None else stamp, ConeSighting(x, y, colour),
                              self.pose.distance_to(Point2D(x, y)))
        self._cone_observations.append(obs)
        return obs

    def start_manoeuvre(self, name: str, args: tuple, amount: float, v: float, w: float) -> ServiceCall:
        """A manoeuvre call: per ``manoeuvre_mode`` it runs (``amount`` m or rad at v, w; a wait
        is ``amount`` seconds standing), fails at once, hangs or raises."""
        if self.manoeuvre_mode == "raise":
            raise RuntimeError(f"{name} server unavailable")
        self._end_motion("superseded")
        call = ServiceCall(name, self.t)
        self.manoeuvres.append((name, args, call))
        if self.manoeuvre_mode == "fail":
            call.fail("collision ahead")
        elif self.manoeuvre_mode == "complete":
            self._motion = [call, abs(amount), v, w]
        else:  # hang: never ends by itself
            self._motion = [call, float("inf"), 0.0, 0.0]
        return call

    def last_command(self) -> tuple[float, float]:
        return (self.commands[-1][1], self.commands[-1][2]) if self.commands else (0.0, 0.0)


@dataclass
class ScriptedRobot(DriveOnlyRobot):
    """The scripted backend with the optional Manoeuvres (behaviours.robot.Manoeuvres)."""

    def spin(self, angle_rad: float, time_allowance_s: float = 10.0) -> ServiceCall:
        return self.start_manoeuvre("spin", (angle_rad, time_allowance_s), angle_rad, 0.0,
                                    math.copysign(0.5, angle_rad))

    def back_up(self, distance_m: float, speed_m_s: float = 0.1, time_allowance_s: float = 10.0) -> ServiceCall:
        return self.start_manoeuvre("back_up", (distance_m, speed_m_s, time_allowance_s), distance_m,
                                    -abs(speed_m_s), 0.0)

    def drive_on_heading(self, distance_m: float, speed_m_s: float = 0.1,
                         time_allowance_s: float = 10.0) -> ServiceCall:
        return self.start_manoeuvre("drive_on_heading", (distance_m, speed_m_s, time_allowance_s), distance_m,
                                    math.copysign(abs(speed_m_s), distance_m), 0.0)

    def wait(self, duration_s: float) -> ServiceCall:
        return self.start_manoeuvre("wait", (duration_s,), duration_s, 0.0, 0.0)

"""view around: look left and right for cones after a waypoint, when none is pending."""
from __future__ import annotations

import math
from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from planning.geometry import wrap_angle


def turn_rate(error: float, previous: float, dt: float, max_rate: float, accel: float) -> float:
    """Angular velocity (rad/s) towards a heading ``error`` rad away: accelerate at most
    ``accel`` from ``previous``, never faster than ``max_rate``, and slow down in time."""
    stopping = math.sqrt(2.0 * accel * abs(error))
    no_overshoot = 0.8 * abs(error) / max(dt, 0.05)  # do not cross the heading within one tick
    target = math.copysign(min(max_rate, stopping, no_overshoot), error)
    step = accel * max(dt, 0.0)
    return max(previous - step, min(previous + step, target))


class ViewAround(MissionBehaviour):
    """view around -- turn to a few headings and pause at each; SUCCESS after the last pause,
    FAILURE when a turn has no pose estimate to close the loop on.

    The seed's sequence by angles relative to the heading at the start (default: stop, right
    15 deg, stop, left 30 deg, stop, right 15 deg back to the start heading, stop), each stop
    ``pause_s`` long. Turns are closed-loop on the estimated yaw with a trapezoidal rate
    profile within ``turn_rate_rad_s`` and ``angular_accel_rad_s2``. The tree bounds the whole
    with a :class:`~behaviours.timeout.ClockTimeout` of ``time_limit_s``. However it ends,
    ``view_around_done_for`` records the finished target it ran for, so it runs once per
    finished target (the seed's manoeuvre sent the robot back to passed cones; here finished
    targets are never chosen again).

    Blackboard:
        reads: ``pose``, ``finished_targets``
        writes: ``view_around_done_for``
    """

    NAME = "view around"
    READS = ("pose", "finished_targets")
    WRITES = ("view_around_done_for",)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.steps: list[tuple[str, float]] = []
        self.index = 0
        self.step_started = 0.0
        self.heading = 0.0
        self.w = 0.0
        self.last_t = 0.0
        self.for_target: Optional[int] = None

    def initialise(self) -> None:
        cfg = self.config.view_around
        pose = self.bb.pose
        self.heading = pose.pose.yaw if pose is not None else 0.0
        self.for_target = self.bb.finished_targets[-1].target_id if self.bb.finished_targets else -1
        self.steps = [("pause", cfg.pause_s)]
        for angle_deg in cfg.angles_deg:
            self.heading = wrap_angle(self.heading + math.radians(angle_deg))
            self.steps += [("turn", self.heading), ("pause", cfg.pause_s)]
        self.index = 0
        self.w = 0.0
        self.last_t = self.step_started = self.now()
        self.robot.stop()
        self.context.event("view_around_start", for_target=self.for_target)

    def update(self) -> Status:
        cfg = self.config.view_around
        now = self.now()
        dt, self.last_t = now - self.last_t, now
        while self.index < len(self.steps):
            kind, value = self.steps[self.index]
            if kind == "pause":
                self.robot.stop()
                self.w = 0.0
                if now - self.step_started < value:
                    self.feedback_message = f"step {self.index + 1}/{len(self.steps)}: pause"
                    return Status.RUNNING
            else:
                pose = self.bb.pose
                if pose is None:
                    return Status.FAILURE
                error = wrap_angle(value - pose.pose.yaw)
                if abs(error) > math.radians(cfg.heading_tolerance_deg):
                    self.w = turn_rate(error, self.w, dt, cfg.turn_rate_rad_s, cfg.angular_accel_rad_s2)
                    self.robot.drive(0.0, self.w)
                    self.feedback_message = (f"step {self.index + 1}/{len(self.steps)}: turn, "
                                             f"{math.degrees(error):.0f} deg to go")
                    return Status.RUNNING
                self.robot.stop()
                self.w = 0.0
            self.index += 1
            self.step_started = now
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        self.robot.stop()
        if self.for_target is not None:
            self.bb.view_around_done_for = self.for_target
            self.context.event("view_around_end", for_target=self.for_target, status=new_status.name)
            self.for_target = None

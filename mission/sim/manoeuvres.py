"""The simulated behavior server: the port's optional Manoeuvres (behaviours.robot) in the sim.

Nav2 ``behavior_server`` semantics: one manoeuvre at a time (a new one ends the running one);
``spin`` turns in place by a relative angle measured by odometry, at a rate that ramps
between ``min_rotational_vel`` and ``max_rotational_vel`` and slows to stop on the angle (a
disc turning in place sweeps nothing: no collision check); ``back_up`` / ``drive_on_heading``
drive straight by an odometry-measured distance and, before every step, check the disc along
the next ``simulate_ahead_time`` of motion (at most the distance left) against the sensed
hits and known cones (:meth:`NavigationServer.footprint_free`): a predicted collision ends the
call FAILED ("collision ahead"), the robot stopped short. ``wait`` stands still. Every call
ends FAILED after its time allowance or when ended early (a velocity command, a navigation
goal). Frames: odometry for the motion, base_link for the commands; sim time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from behaviours.robot import ServiceCall
from mission.sim.params import ManoeuvreParams
from planning.geometry import Pose2D, wrap_angle


@dataclass
class _Running:
    call: ServiceCall
    kind: str  # spin | drive | wait
    amount: float  # rad (spin, signed), m (drive, signed: negative = backwards), s (wait)
    speed: float  # m/s for drive
    deadline: float
    start: Pose2D  # odometry pose at the start
    turned: float = 0.0
    last_yaw: float = 0.0


class ManoeuvreServer:
    """One robot's behavior server; the backend asks :meth:`command` every step while busy."""

    def __init__(self, params: ManoeuvreParams, nav, dt: float) -> None:
        self.p = params
        self.nav = nav
        self.dt = dt
        self.running: Optional[_Running] = None
        self.events: list[dict] = []

    @property
    def busy(self) -> bool:
        return self.running is not None

    def start(self, name: str, kind: str, amount: float, speed: float, allowance: float, t: float,
              odom_pose: Pose2D) -> ServiceCall:
        self.end("superseded", t)
        call = ServiceCall(name, t)
        self.events.append({"t": t, "type": "manoeuvre", "name": name, "amount": round(float(amount), 4),
                            "speed": round(float(speed), 4)})
        if not all(math.isfinite(v) for v in (amount, speed, allowance)) or allowance <= 0.0:
            self._done(call, False, "invalid input", t)
            return call
        self.running = _Running(call, kind, float(amount), abs(float(speed)), t + float(allowance), odom_pose,
                                last_yaw=odom_pose.yaw)
        return call

    def end(self, why: str, t: float) -> None:
        """End the running manoeuvre early (FAILED with ``why``)."""
        if self.running is not None:
            self._done(self.running.call, False, why, t)

    def _done(self, call: ServiceCall, ok: bool, why: str, t: float) -> None:
        if ok:
            call.succeed()
        else:
            call.fail(why)
        if self.running is not None and self.running.call is call:
            self.running = None
        self.events.append({"t": t, "type": "manoeuvre_result", "name": call.name, "status": call.status.value,
                            "error": call.error})

    def command(self, t: float, est: Optional[Pose2D], odom_pose: Pose2D) -> tuple[float, float]:
        """The velocity command for this step (base_link; zero once the manoeuvre ended)."""
        r = self.running
        if r is None:
            return 0.0, 0.0
        if t >= r.deadline - 1e-9:
            self._done(r.call, False, "timeout", t)
            return 0.0, 0.0
        if r.kind == "wait":
            if t - r.call.started >= r.amount - 1e-9:
                self._done(r.call, True, "", t)
            return 0.0, 0.0
        if r.kind == "spin":
            r.turned += wrap_angle(odom_pose.yaw - r.last_yaw)
            r.last_yaw = odom_pose.yaw
            left = r.amount - r.turned
            if abs(left) <= 1e-3 or left * r.amount < 0.0:
                self._done(r.call, True, "", t)
                return 0.0, 0.0
            p = self.p
            rate = min(p.max_rotational_vel, max(p.min_rotational_vel, math.sqrt(1.4 * p.rotational_acc_lim * abs(left))))
            rate = min(rate, abs(left) / self.dt)
            return 0.0, math.copysign(rate, left)
        # drive straight (back up: amount < 0)
        travelled = math.hypot(odom_pose.x - r.start.x, odom_pose.y - r.start.y)
        left = abs(r.amount) - travelled
        if left <= 2e-3:
            self._done(r.call, True, "", t)
            return 0.0, 0.0
        sign = 1.0 if r.amount >= 0.0 else -1.0
        ahead = min(left, r.speed * self.p.simulate_ahead_time)
        steps = np.arange(0.02, ahead + 0.02, 0.02)
        xy = np.stack([sign * steps, np.zeros_like(steps)], axis=1)
        if est is not None and not self.nav.footprint_free(t, est, odom_pose, xy, self.p.collision_margin):
            self._done(r.call, False, "collision ahead", t)
            return 0.0, 0.0
        return sign * min(r.speed, left / self.dt), 0.0

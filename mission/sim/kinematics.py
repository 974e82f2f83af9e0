"""Differential-drive base and noisy wheel odometry (sim time, SI units).

Owns the true motion of the base (velocity and acceleration limits of the seed's velocity
smoother, exact arc integration over one fixed step) and the odometry that a Create3 would
report: the true per-step motion in the body frame with the alpha noise model of AMCL's
differential odometry (see :class:`mission.sim.params.OdometryParams`). The odometry frame
therefore drifts from the true pose; the robot never knows the true pose.
"""
from __future__ import annotations

import math

import numpy as np

from localization.se2 import compose
from mission.sim.params import BaseParams, OdometryParams
from planning.geometry import Pose2D, wrap_angle


def clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def integrate(pose: Pose2D, v: float, w: float, dt: float) -> Pose2D:
    """Exact unicycle motion for constant (v, w) over dt."""
    th = pose.yaw
    if abs(w) < 1e-9:
        return Pose2D(pose.x + v * dt * math.cos(th), pose.y + v * dt * math.sin(th), th)
    th2 = th + w * dt
    r = v / w
    return Pose2D(pose.x + r * (math.sin(th2) - math.sin(th)),
                  pose.y - r * (math.cos(th2) - math.cos(th)), wrap_angle(th2))


class DiffDrive:
    """Velocity state of the base; :meth:`advance` applies a command under the limits."""

    def __init__(self, params: BaseParams) -> None:
        self.p = params
        self.v = 0.0
        self.w = 0.0

    def limit_command(self, v: float, w: float) -> tuple[float, float]:
        return clamp(v, -self.p.max_v, self.p.max_v), clamp(w, -self.p.max_w, self.p.max_w)

    def advance(self, pose: Pose2D, v_cmd: float, w_cmd: float, dt: float) -> Pose2D:
        """Ramp the velocities towards the (limited) command, then move for dt."""
        v_cmd, w_cmd = self.limit_command(v_cmd, w_cmd)
        dv = self.p.max_acc * dt
        dw = self.p.max_alpha * dt
        v0, w0 = self.v, self.w
        self.v = clamp(v_cmd, v0 - dv, v0 + dv)
        self.w = clamp(w_cmd, w0 - dw, w0 + dw)
        # trapezoidal velocities over the step
        return integrate(pose, 0.5 * (v0 + self.v), 0.5 * (w0 + self.w), dt)

    def halt(self) -> None:
        self.v = 0.0
        self.w = 0.0


class Odometry:
    """Noisy odometry: integrates the true body-frame motion with the alpha noise model."""

    def __init__(self, params: OdometryParams, rng: np.random.Generator, start: Pose2D) -> None:
        self.p = params
        self.rng = rng
        self.pose = start  # odom frame; starts equal to the start pose (map->odom = identity)

    def noisy_delta(self, true_delta: Pose2D) -> Pose2D:
        """The odometry's version of one step's true motion (body frame of the step start)."""
        p = self.p
        dx, dy, dth = true_delta.x, true_delta.y, true_delta.yaw
        trans = math.hypot(dx, dy)
        if trans < 1e-9 and abs(dth) < 1e-9:
            return Pose2D(0.0, 0.0, 0.0)
        if trans < 1e-6:
            rot1, rot2 = 0.0, dth
        else:
            rot1 = math.atan2(dy, dx)
            rot2 = wrap_angle(dth - rot1)
        # fold reverse motion like AMCL: noise from the smaller of rot and pi - rot
        r1 = min(abs(rot1), abs(math.pi - abs(rot1)))
        r2 = min(abs(rot2), abs(math.pi - abs(rot2)))
        k = p.segment_m
        n = [float(x) for x in self.rng.standard_normal(3)]
        s_rot1 = math.sqrt(k * (p.alpha1 * r1 + p.alpha2 * trans))
        s_trans = math.sqrt(k * (p.alpha3 * trans + p.alpha4 * (r1 + r2)))
        s_rot2 = math.sqrt(k * (p.alpha1 * r2 + p.alpha2 * trans))
        rot1_h = rot1 + s_rot1 * n[0]
        trans_h = trans + s_trans * n[1]
        rot2_h = rot2 + s_rot2 * n[2]
        if trans < 1e-6:
            trans_h = s_trans * n[1]
        return Pose2D(trans_h * math.cos(rot1_h), trans_h * math.sin(rot1_h), wrap_angle(rot1_h + rot2_h))

    def update(self, true_delta: Pose2D) -> Pose2D:
        """Advance the odom pose by one step's motion; returns the noisy delta (body frame)."""
        d = self.noisy_delta(true_delta)
        self.pose = compose(self.pose, d)
        return d

"""Simulated 2D lidar (RPLIDAR A1) and its scan type.

Owns :class:`Scan` (ranges in base_link, counter-clockwise from ``angle_min``; REP-103) and
:class:`Lidar`, which casts against walls and obstacles of :class:`mission.sim.world.World` at
the TRUE pose and adds Gaussian range noise. Cones are below the scan plane and never seen.
Readings outside [range_min, range_max] are ``inf`` (no return). The scan is given directly
in base_link (beam 0 points backwards, angles counter-clockwise), i.e. already through the TF
that on the robot undoes the RPLIDAR link's +90 deg yaw in the TurtleBot4 URDF.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.sim.params import LidarParams
from mission.sim.world import World
from planning.geometry import Pose2D


@dataclass(frozen=True)
class Scan:
    """One lidar scan in base_link: beam i points at ``angle_min + i * angle_increment`` (rad)."""

    stamp: float
    angle_min: float
    angle_increment: float
    ranges: np.ndarray        # (N,) metres; inf = no valid return
    range_min: float
    range_max: float
    mount_x: float = 0.0

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.ranges.shape[0])

    def valid(self) -> np.ndarray:
        return np.isfinite(self.ranges)

    def points_base(self) -> np.ndarray:
        """(M,2) valid hits in base_link (m)."""
        ok = self.valid()
        a = self.angles[ok]
        r = self.ranges[ok]
        return np.stack([self.mount_x + r * np.cos(a), r * np.sin(a)], axis=1)

    def clearance(self) -> float:
        """Smallest valid range (m); inf when no beam returned."""
        ok = self.valid()
        return float(self.ranges[ok].min()) if ok.any() else math.inf


class Lidar:
    """Casts ``beams`` rays from the true pose; noise from its own Generator."""

    def __init__(self, params: LidarParams, rng: np.random.Generator) -> None:
        self.p = params
        self.rng = rng
        n = int(params.beams)
        if n < 1:
            raise ValueError("lidar beams must be >= 1")
        self.angle_min = -math.pi
        self.angle_increment = 2.0 * math.pi / n
        self._angles = self.angle_min + self.angle_increment * np.arange(n)

    def scan(self, world: World, pose: Pose2D, t: float) -> Scan:
        p = self.p
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        ox, oy = pose.x + c * p.mount_x, pose.y + s * p.mount_x
        r = world.cast(ox, oy, self._angles + pose.yaw, p.range_max)
        noise = self.rng.standard_normal(r.shape[0]) * p.sigma
        r = r + noise  # inf stays inf
        r[(r < p.range_min) | (r > p.range_max)] = np.inf
        return Scan(stamp=t, angle_min=self.angle_min, angle_increment=self.angle_increment,
                    ranges=r, range_min=p.range_min, range_max=p.range_max, mount_x=p.mount_x)

"""Simulated 2D lidar (RPLIDAR A1) producing the project's :class:`localization.scan.Scan`.

Owns :class:`Lidar`, which casts against walls and obstacles of :class:`mission.sim.world.World`
at the TRUE pose and adds Gaussian range noise. Cones are below the scan plane and never seen.
Readings that are not :func:`localization.scan.valid_beams` are ``inf`` (no return). The scan
is given directly in base_link (beam 0 points backwards, angles counter-clockwise), i.e.
already through the TF that on the robot undoes the RPLIDAR link's +90 deg yaw in the
TurtleBot4 URDF: its ``sensor_pose`` is ``(mount_x, 0, 0)``.
"""
from __future__ import annotations

import math

import numpy as np

from localization.scan import Scan, valid_beams
from mission.sim.params import LidarParams
from mission.sim.world import World
from planning.geometry import Pose2D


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
        r[~valid_beams(r, p.range_min, p.range_max)] = np.inf
        return Scan(ranges=r, angle_min=self.angle_min, angle_increment=self.angle_increment,
                    range_min=p.range_min, range_max=p.range_max,
                    sensor_pose=Pose2D(p.mount_x, 0.0, 0.0), stamp=t)

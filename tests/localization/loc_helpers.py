"""Test helpers for localization: a tiny OccupancyGrid stand-in and small synthetic maps.

The stand-in carries exactly the documented attributes of planning.maps.OccupancyGrid
(resolution, origin = lower-left corner, occupied/free/unknown [iy, ix] with iy = 0 the
bottom row, world_to_cell/cell_to_world), so the library is tested against the pinned API.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest


class StubGrid:
    """OccupancyGrid-like: bool arrays [iy, ix], iy = 0 is the bottom row."""

    def __init__(self, occupied: np.ndarray, resolution: float = 0.05, origin=(0.0, 0.0),
                 unknown: np.ndarray | None = None, source: str | None = None):
        self.occupied = occupied.astype(bool)
        self.unknown = np.zeros_like(self.occupied) if unknown is None else unknown.astype(bool)
        self.unknown &= ~self.occupied
        self.free = ~self.occupied & ~self.unknown
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.height, self.width = self.occupied.shape
        self.source = source

    def world_to_cell(self, x, y):
        ix = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(int)
        iy = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(int)
        return ix, iy

    def cell_to_world(self, ix, iy):
        return (self.origin[0] + (np.asarray(ix) + 0.5) * self.resolution,
                self.origin[1] + (np.asarray(iy) + 0.5) * self.resolution)

    def in_bounds(self, ix, iy):
        return (np.asarray(ix) >= 0) & (np.asarray(ix) < self.width) & (np.asarray(iy) >= 0) & (np.asarray(iy) < self.height)

    def is_free_world(self, x, y) -> bool:
        ix, iy = self.world_to_cell(x, y)
        return bool(self.in_bounds(ix, iy) and self.free[iy, ix])


def _box(occ, res, origin, x0, y0, x1, y1):
    ix0 = int(round((x0 - origin[0]) / res)); ix1 = int(round((x1 - origin[0]) / res))
    iy0 = int(round((y0 - origin[1]) / res)); iy1 = int(round((y1 - origin[1]) / res))
    occ[iy0:iy1, ix0:ix1] = True


def asymmetric_room(resolution: float = 0.05) -> StubGrid:
    """An L-shaped walled room, about 8 m x 5 m (origin (-1, -1)), with boxes of different
    sizes and a band of unknown cells around it: no two poses see the same scan."""
    res = resolution
    origin = (-1.0, -1.0)
    w, h = int(round(8.4 / res)), int(round(5.4 / res))
    occ = np.zeros((h, w), dtype=bool)
    unknown = np.zeros((h, w), dtype=bool)
    unknown[:, :4] = unknown[:, -4:] = True
    unknown[:4, :] = unknown[-4:, :] = True
    # outer walls 10 cm thick around x in [-0.7, 7.1], y in [-0.7, 4.1]
    _box(occ, res, origin, -0.8, -0.8, 7.2, -0.7)
    _box(occ, res, origin, -0.8, 4.1, 4.0, 4.2)
    _box(occ, res, origin, -0.8, -0.8, -0.7, 4.2)
    _box(occ, res, origin, 7.1, -0.8, 7.2, 2.2)
    # the L: the top-right corner (x > 4, y > 2.1) is solid behind two walls
    _box(occ, res, origin, 4.0, 2.1, 7.2, 2.2)
    _box(occ, res, origin, 3.9, 2.1, 4.0, 4.2)
    unknown[int(round((2.2 - origin[1]) / res)):, int(round((4.0 - origin[0]) / res)):] = True
    _box(occ, res, origin, 2.0, 1.0, 2.6, 1.4)        # box
    _box(occ, res, origin, 5.6, 0.2, 6.4, 0.5)        # long box
    _box(occ, res, origin, 0.4, 3.0, 0.6, 3.2)        # pillar
    _box(occ, res, origin, 1.2, -0.7, 1.5, -0.3)      # tooth on the bottom wall
    _box(occ, res, origin, 3.0, 3.3, 3.9, 3.4)        # shelf on the inner wall
    unknown &= ~occ
    return StubGrid(occ, res, origin, unknown=unknown, source="asymmetric_room")


def shared_dir() -> Path:
    """<repo root>/../shared, or $CONE_MISSION_SHARED when set (a git worktree elsewhere)."""
    env = os.environ.get("CONE_MISSION_SHARED")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared"


def load_diem_or_skip():
    """The real DIEM map (planning.maps.load_map); skips when ../shared is absent."""
    from planning.maps import load_map

    path = shared_dir() / "maps" / "diem_map.yaml"
    if not path.exists():
        pytest.skip(f"shared map not found: {path} (a fresh clone has no ../shared)")
    return load_map(path)


def lidar_pose():
    """The TurtleBot4's RPLIDAR mount in base_link: yawed +90 degrees, slightly behind."""
    from planning.geometry import Pose2D
    return Pose2D(-0.04, 0.0, np.pi / 2)


class Drive:
    """A scripted robot in a map: true pose, noisy odometry and simulated scans (test helper).

    ``step()`` drives forward at ``v`` with turn rate ``w`` for ``dt`` seconds, turning on the
    spot when a wall is near ahead; odometry gets multiplicative noise ``odom_noise``.
    """

    def __init__(self, field, start, rng, v=0.25, w=0.15, dt=0.2, odom_noise=0.05, lidar_noise=0.03):
        from planning.geometry import Pose2D
        self.field, self.truth, self.rng = field, start, rng
        self.odom = Pose2D(0.0, 0.0, 0.0)
        self.v, self.w, self.dt, self.odom_noise, self.lidar_noise = v, w, dt, odom_noise, lidar_noise
        self.t = 0.0

    def scan(self):
        from localization.raycast import simulate_scan
        return simulate_scan(self.field, self.truth, lidar_pose(), noise_std=self.lidar_noise,
                             rng=self.rng, stamp=self.t)

    def step(self):
        from localization.se2 import compose
        from planning.geometry import Pose2D
        dt = self.dt
        step = Pose2D(self.v * dt, 0.0, self.w * dt)
        nxt = compose(self.truth, step)
        ahead = (np.array([nxt.x + 0.6 * np.cos(nxt.yaw)]), np.array([nxt.y + 0.6 * np.sin(nxt.yaw)]))
        if self.field.distance(*ahead)[0] < 0.35 or not self.field.is_free(*ahead)[0]:
            step = Pose2D(0.0, 0.0, 0.8 * dt)
            nxt = compose(self.truth, step)
        e = self.odom_noise
        noisy = Pose2D(step.x * (1 + self.rng.normal(0, e)), self.rng.normal(0, 0.1 * e * abs(step.x) + 1e-4),
                       step.yaw * (1 + self.rng.normal(0, e)) + self.rng.normal(0, 0.2 * e * abs(step.x)))
        self.truth = nxt
        self.odom = compose(self.odom, noisy)
        self.t += dt


def pose_error(est, truth):
    """(position error m, |yaw error| rad)."""
    d = float(np.hypot(est.x - truth.x, est.y - truth.y))
    a = abs((est.yaw - truth.yaw + np.pi) % (2 * np.pi) - np.pi)
    return d, float(a)

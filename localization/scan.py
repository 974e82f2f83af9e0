"""Laser scans as localization consumes them (sensor_msgs/LaserScan, reduced).

A :class:`Scan` holds the ranges of one 2D lidar sweep (metres), its angles in the
lidar frame (radians, counter-clockwise, REP-103) and the lidar's pose in ``base_link``
(the TurtleBot4's RPLIDAR is yawed +90 degrees: pass that pose, do not rotate ranges).
``stamp`` is on the caller's clock (sim time or ROS time).

:func:`beam_endpoints_base` turns the usable beams of a scan into points in
``base_link``; every consumer (MCL, health, scan matcher) goes through it, so all of
them treat invalid beams alike: NaN/inf, ``r <= range_min`` (AMCL maps those to max
range) and ``r >= range_max`` are not used.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from localization.errors import LocalizationError
from planning.geometry import Pose2D


@dataclass(frozen=True)
class Scan:
    """One lidar sweep.

    ranges:          (n,) metres; NaN/inf or out of [range_min, range_max) = no return
    angle_min:       angle of ranges[0] in the lidar frame (rad)
    angle_increment: angle step between consecutive beams (rad)
    range_min/max:   valid range interval of the sensor (m)
    sensor_pose:     lidar pose in base_link (m, rad)
    stamp:           caller's clock (s)
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float = 0.15
    range_max: float = 12.0
    sensor_pose: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    stamp: float = 0.0

    def __post_init__(self) -> None:
        validate_scan(self)

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the lidar frame (rad), shape (n,)."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))


def validate_scan(scan, source: str = "scan") -> None:
    """Raise :class:`LocalizationError` when ``scan`` cannot be used at all."""
    ranges = np.asarray(scan.ranges)
    if ranges.ndim != 1 or ranges.size < 2:
        raise LocalizationError("expected a 1-D array of at least 2 ranges", file=source, field="ranges")
    for name in ("angle_min", "angle_increment", "range_min", "range_max"):
        value = getattr(scan, name)
        if not math.isfinite(value):
            raise LocalizationError(f"must be finite, got {value!r}", file=source, field=name)
    if scan.angle_increment == 0.0:
        raise LocalizationError("must be non-zero", file=source, field="angle_increment")
    if not 0.0 <= scan.range_min < scan.range_max:
        raise LocalizationError(
            f"need 0 <= range_min < range_max, got {scan.range_min} and {scan.range_max}",
            file=source, field="range_max")


def sensor_pose_of(scan) -> Pose2D:
    """The lidar pose in base_link of any scan-like object: its ``sensor_pose``, else a scan
    already turned into base_link with the lidar ``mount_x`` ahead of the centre (the
    simulator's scan), else the identity."""
    pose = getattr(scan, "sensor_pose", None)
    if pose is not None:
        return pose
    return Pose2D(float(getattr(scan, "mount_x", 0.0) or 0.0), 0.0, 0.0)


def beam_step(n_ranges: int, max_beams: int) -> int:
    """AMCL's beam subsampling step: ``(n - 1) // (max_beams - 1)``, at least 1."""
    if max_beams < 2:
        raise LocalizationError(f"must be >= 2, got {max_beams}", file="mcl", field="max_beams")
    return max(1, (n_ranges - 1) // (max_beams - 1))


def beam_endpoints_base(scan, max_beams: Optional[int] = None,
                        max_range: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """Endpoints of the usable beams in base_link.

    Beams are subsampled every :func:`beam_step` like AMCL when ``max_beams`` is given,
    then beams without a valid return are dropped; ``max_range`` additionally drops longer
    returns (used by the scan matcher). Returns ``(points (m, 2) metres in base_link,
    ranges (m,))``; ``m`` may be 0.
    """
    ranges = np.asarray(scan.ranges, dtype=float)
    n = ranges.size
    idx = np.arange(0, n, beam_step(n, max_beams)) if max_beams else np.arange(n)
    r = ranges[idx]
    angles = scan.angle_min + scan.angle_increment * idx
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r > scan.range_min) & (r < scan.range_max)
        if max_range is not None:
            ok &= r <= max_range
    r, angles = r[ok], angles[ok]
    sp = sensor_pose_of(scan)
    a = sp.yaw + angles
    pts = np.empty((r.size, 2))
    pts[:, 0] = sp.x + r * np.cos(a)
    pts[:, 1] = sp.y + r * np.sin(a)
    return pts, r

"""The project's one laser-scan type (sensor_msgs/LaserScan, reduced) and valid-beam rule.

A :class:`Scan` holds the ranges of one 2D lidar sweep (metres), its angles in the
lidar frame (radians, counter-clockwise, REP-103) and the lidar's pose in ``base_link``
(the TurtleBot4's RPLIDAR is yawed +90 degrees: pass that pose, do not rotate ranges).
``stamp`` is on the caller's clock (sim time or ROS time). The simulator's lidar
(mission/sim/lidar.py) produces it, localization/ consumes it, and the ROS health
(mission/ros/health.py) extends it with the estimate at the scan's stamp.

:func:`valid_beams` is the one rule for a usable beam, everywhere: finite and
``range_min <= r < range_max``. LaserScan says to discard values outside
[range_min, range_max]; a return at ``range_max`` itself is a max-range reading (what
drivers report for "no echo", and what AMCL's likelihood field skips), so it counts as
no return too. :func:`beam_endpoints_base` turns the valid beams into points in
``base_link``; every consumer (MCL, health, scan matcher, the simulator's obstacle
layer) goes through it.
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

    ranges:          (n,) metres; not :func:`valid_beams` (NaN/inf, out of
                     [range_min, range_max)) = no return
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

    def valid(self) -> np.ndarray:
        """Mask (n,) of the beams with a return, by :func:`valid_beams`."""
        return valid_beams(self.ranges, self.range_min, self.range_max)

    def points_base(self) -> np.ndarray:
        """(m, 2) hits of the valid beams in base_link (m)."""
        return beam_endpoints_base(self)[0]

    def clearance(self) -> float:
        """Smallest valid range (m, from the lidar); inf when no beam returned."""
        ok = self.valid()
        return float(self.ranges[ok].min()) if ok.any() else math.inf


def valid_beams(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """The one valid-beam rule: finite and ``range_min <= r < range_max`` (a return at
    ``range_max`` is a max-range reading, i.e. no echo). Boolean mask like ``ranges``."""
    r = np.asarray(ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (r >= range_min) & (r < range_max)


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


def beam_step(n_ranges: int, max_beams: int) -> int:
    """AMCL's beam subsampling step: ``(n - 1) // (max_beams - 1)``, at least 1."""
    if max_beams < 2:
        raise LocalizationError(f"must be >= 2, got {max_beams}", file="mcl", field="max_beams")
    return max(1, (n_ranges - 1) // (max_beams - 1))


def beam_endpoints_base(scan: Scan, max_beams: Optional[int] = None,
                        max_range: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """Endpoints of the usable beams in base_link.

    Beams are subsampled every :func:`beam_step` like AMCL when ``max_beams`` is given,
    then beams that are not :func:`valid_beams` are dropped; ``max_range`` additionally drops longer
    returns (used by the scan matcher). Returns ``(points (m, 2) metres in base_link,
    ranges (m,))``; ``m`` may be 0.
    """
    ranges = np.asarray(scan.ranges, dtype=float)
    n = ranges.size
    idx = np.arange(0, n, beam_step(n, max_beams)) if max_beams else np.arange(n)
    r = ranges[idx]
    angles = scan.angle_min + scan.angle_increment * idx
    ok = valid_beams(r, scan.range_min, scan.range_max)
    if max_range is not None:
        with np.errstate(invalid="ignore"):
            ok &= r <= max_range
    r, angles = r[ok], angles[ok]
    sp = scan.sensor_pose
    a = sp.yaw + angles
    pts = np.empty((r.size, 2))
    pts[:, 0] = sp.x + r * np.cos(a)
    pts[:, 1] = sp.y + r * np.sin(a)
    return pts, r


FREE_HEADINGS = 16  # directions of :func:`free_distances`: every 22.5 degrees from base_link's +x
STRIP_MARGIN_M = 0.1  # the free strip is the robot's radius plus this on each side (m)


def free_distances(points_base: np.ndarray, half_width: float, range_max: float,
                   n_headings: int = FREE_HEADINGS) -> tuple[float, ...]:
    """How far (m, from the robot centre) a strip ``2 * half_width`` wide is free of scan hits
    along each of ``n_headings`` directions ``k * 2 pi / n_headings`` in base_link (k = 0 ahead,
    counter-clockwise). ``points_base``: (m, 2) hits in base_link; a direction with no hit in
    its strip is free to ``range_max`` (a beam with no echo is no obstacle)."""
    pts = np.asarray(points_base, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return (float(range_max),) * int(n_headings)
    a = 2.0 * np.pi * np.arange(int(n_headings)) / n_headings
    c, s = np.cos(a)[:, None], np.sin(a)[:, None]
    along = c * pts[:, 0] + s * pts[:, 1]                 # (headings, points)
    inside = (along > 0.0) & (np.abs(c * pts[:, 1] - s * pts[:, 0]) <= half_width)
    free = np.where(inside, along, np.inf).min(axis=1)
    return tuple(np.minimum(free, float(range_max)).tolist())

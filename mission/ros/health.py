"""Localization health on the robot, as localization/health.py defines it: the scan against the
map at the AMCL estimate, times the spread of AMCL's covariance, smoothed with hysteresis.

Owns :class:`ScanMapHealth`, the default ``health_fn`` of :class:`mission.ros.adapter.RosRobot`
where the localization package provides ``localization.health``: the adapter hands it the
estimated pose (map frame), the ``amcl_pose`` covariance (6x6, of which x, y, yaw are used),
the latest ``/scan`` (with the lidar's pose in base_link, and the estimate at the scan's stamp,
both from TF: a turning robot's latest pose would misalign an older scan) and the ``/map``
grid. Each new scan gives one value (``health_value``) for the :class:`localization.health.HealthMonitor`;
between scans the last verdict stands. Without a scan or a map it falls back to the covariance
alone (:func:`mission.ros.adapter.covariance_health` semantics). No ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np

from localization.scan import Scan
from planning.geometry import Pose2D


@dataclass(frozen=True)
class ScanView(Scan):
    """A /scan as the project's :class:`localization.scan.Scan` (ranges in m, angles in rad
    in the lidar frame, the lidar's pose in base_link, ROS stamp in s), plus ``pose``: base_link
    in the map at the scan's stamp (TF), when known.

    Not validated on construction: a malformed message must not raise in the subscriber
    callback; the health treats it like any scan (few or no valid beams: no value)."""

    pose: Optional[Pose2D] = None

    def __post_init__(self) -> None:
        pass


def covariance_only(cov: Optional[np.ndarray], xy_std_bad: float = 0.5, yaw_std_bad: float = 0.5,
                    threshold: float = 0.5) -> Tuple[float, bool]:
    """Health from the AMCL covariance alone: 1 - max(std_xy / xy_std_bad, std_yaw / yaw_std_bad),
    clipped to [0, 1]; 1.0 without a covariance."""
    if cov is None:
        return 1.0, True
    sx = math.sqrt(max(float(cov[0, 0]), float(cov[1, 1]), 0.0))
    syaw = math.sqrt(max(float(cov[5, 5]), 0.0))
    h = max(0.0, min(1.0, 1.0 - max(sx / xy_std_bad, syaw / yaw_std_bad)))
    return h, h >= threshold


def scan_map_available() -> bool:
    """Whether localization/health.py (the project's definition) is importable."""
    try:
        import localization.health  # noqa: F401
        import localization.field  # noqa: F401
    except ImportError:
        return False
    return True


class ScanMapHealth:
    """``health_fn(pose, cov6, scan, grid) -> (health, localized)`` by localization.health."""

    def __init__(self, params: Any = None, max_dist: float = 2.0):
        from localization.health import HealthMonitor, HealthParams

        self.params = params or HealthParams()
        self.monitor = HealthMonitor(self.params)
        self.max_dist = max_dist
        self._field = None
        self._grid_id: Optional[int] = None
        self._last_stamp: Optional[float] = None
        self.values = 0

    def _field_for(self, grid):
        from localization.field import DistanceField

        if grid is None:
            return None
        if id(grid) != self._grid_id:
            try:
                self._field = DistanceField(grid, self.max_dist)
            except ValueError:
                self._field = None
            self._grid_id = id(grid)
        return self._field

    def __call__(self, pose: Pose2D, cov: Optional[np.ndarray], scan: Optional[ScanView],
                 grid: Any) -> Tuple[float, bool]:
        from localization.health import health_value

        field_ = self._field_for(grid)
        if field_ is None or scan is None:
            return covariance_only(cov)
        if scan.stamp != self._last_stamp:
            self._last_stamp = scan.stamp
            cov3 = None if cov is None else np.asarray(cov, dtype=float)[np.ix_([0, 1, 5], [0, 1, 5])]
            at = scan.pose if scan.pose is not None else pose  # the estimate at the scan's time
            try:
                value = health_value(field_, at, scan, cov=cov3, params=self.params)
            except ValueError:
                value = None
            self.values += value is not None
            self.monitor.update(scan.stamp, value)
        smoothed = self.monitor.smoothed
        if smoothed is None:
            return covariance_only(cov)
        return float(smoothed), bool(self.monitor.localized)

    def reset(self, localized: bool = True) -> None:
        """After a relocalization request: forget the window."""
        self.monitor.reset(localized)

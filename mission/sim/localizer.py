"""Localization inside the simulator: the :class:`Localizer` hook and the 'truth' mode.

Owns the small protocol through which the simulator asks for the estimated pose, so that a
particle filter (the localization/ package) can replace the stand-in below without touching
the backend:

* ``update(odom_delta, scan, t)`` every step: the odometry's motion over the step (a Pose2D
  in the body frame of the step's start) and the new scan, if one arrived (else None);
* ``estimate()``: the current :class:`behaviours.robot.PoseEstimate` (map frame), or None;
* ``request_global()`` / ``request_around(pose, std_xy, std_yaw)``: re-initialise, as Nav2's
  ``reinitialize_global_localization`` / ``initialpose``; return False to refuse.

**Truth mode** (:class:`TruthLocalizer`, ``--localization truth``; MCL is the default): the estimate
is the odometry composed with a map->odom correction, which starts exact (the start pose).
It drifts as the odometry drifts, and after a kidnap it stays where the robot was (the odom
pose is not moved by a kidnap). A relocalization request resets the correction so that the
estimate equals the TRUE pose (``request_around`` only when the true pose lies within
``around_accept_sigmas`` standard deviations of the given pose; otherwise the estimate is
set to the given pose, as a filter seeded in the wrong place would). Health is computed from
the estimate's actual error (it needs the truth, which only a simulator has):
``exp(-0.5 ((e_xy/sigma_xy)^2 + (e_yaw/sigma_yaw)^2))``, localized when >= ``threshold``.
"""
from __future__ import annotations

import math
from typing import Callable, Optional, Protocol, runtime_checkable

from behaviours.robot import PoseEstimate
from localization.scan import Scan
from localization.se2 import compose
from mission.sim.params import TruthLocalizationParams
from planning.geometry import Pose2D, wrap_angle


@runtime_checkable
class Localizer(Protocol):
    """What the simulator needs of a localization method (see module doc)."""

    def update(self, odom_delta: Pose2D, scan: Optional[Scan], t: float) -> None: ...

    def estimate(self) -> Optional[PoseEstimate]: ...

    def request_global(self) -> bool: ...

    def request_around(self, pose: Pose2D, std_xy: float, std_yaw: float) -> bool: ...


class TruthLocalizer:
    """Odometry dead reckoning, reset to the true pose on request (see module doc)."""

    mode = "truth"

    def __init__(self, start: Pose2D, truth: Callable[[], Pose2D],
                 params: TruthLocalizationParams = TruthLocalizationParams()) -> None:
        self.p = params
        self._truth = truth
        self._pose = start
        self._stamp = 0.0
        self.resets = 0

    def update(self, odom_delta: Pose2D, scan: Optional[Scan], t: float) -> None:
        self._pose = compose(self._pose, odom_delta)
        self._stamp = t

    def error(self) -> tuple[float, float]:
        """(xy error m, |yaw error| rad) of the estimate against the true pose."""
        tp = self._truth()
        return (math.hypot(self._pose.x - tp.x, self._pose.y - tp.y),
                abs(wrap_angle(self._pose.yaw - tp.yaw)))

    def health(self) -> float:
        exy, eyaw = self.error()
        return math.exp(-0.5 * ((exy / self.p.sigma_xy) ** 2 + (eyaw / self.p.sigma_yaw) ** 2))

    def estimate(self) -> Optional[PoseEstimate]:
        h = self.health()
        return PoseEstimate(self._pose, health=h, localized=h >= self.p.threshold, stamp=self._stamp)

    def request_global(self) -> bool:
        self._pose = self._truth()
        self.resets += 1
        return True

    def request_around(self, pose: Pose2D, std_xy: float, std_yaw: float) -> bool:
        tp = self._truth()
        k = self.p.around_accept_sigmas
        exy = math.hypot(pose.x - tp.x, pose.y - tp.y)
        eyaw = abs(wrap_angle(pose.yaw - tp.yaw))
        if exy <= k * max(std_xy, 1e-9) and eyaw <= k * max(std_yaw, 1e-9):
            self._pose = tp
        else:
            self._pose = pose
        self.resets += 1
        return True

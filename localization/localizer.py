"""A backend-facing localizer: MCL + health verdict + relocalization bookkeeping in one object.

Owns the glue a backend needs to use :mod:`localization.mcl` (the simulator's ``Localizer``
hook: ``update(odom_delta, scan, t)``, ``estimate()``, ``request_global()``,
``request_around(pose, std_xy, std_yaw)``), so that the adapter on the mission side is one
line. Frames: map (estimate), an internal odom frame integrated from the body-frame
odometry deltas (so the backend need not expose its odom pose); times are the backend clock.

* every scan: filter update, health at the estimate (:func:`health_of_estimate`) into the
  :class:`HealthMonitor`; ``localized`` is the monitor's verdict, and false while a
  relocalization has not passed the :class:`ConvergenceCheck`;
* ``request_global`` / ``request_around``: re-initialise the filter (global = scan-matched
  seed from the next scan), reset the monitor, open an attempt in the
  :class:`RelocalizationLog`; its convergence closes it (time to converge; the true error
  when the backend passes ``truth``);
* a *global* re-initialisation commits only to an unambiguous hypothesis: when the
  :class:`ConvergenceCheck` passes, the scan is matched over the whole map once more
  (:class:`~localization.scanmatch.GlobalMatcher`); a hypothesis farther than
  ``RIVAL_DISTANCE_M`` (1 m) or ``RIVAL_YAW_RAD`` (0.5 rad) from the estimate that scores at
  least ``AMBIGUITY_RATIO`` (0.98) of the best hypothesis near the estimate -- a twin corridor
  -- keeps the localizer relocalizing (``relocalization_ambiguous`` event, the check starts
  over); the tree bounds how long. A re-initialisation *around* a pose trusts its prior in a
  tie (a twin far away does not stop it) but not against better evidence: when a far
  hypothesis scores more than the tie margin above the estimate (the estimate's score below
  ``AMBIGUITY_RATIO`` of it -- the filter settled on a look-alike near the prior while the
  scan fits another place clearly better, as after a silent kidnap into a similar corridor),
  it is not relocalized either (``relocalization_contradicted``, the check starts over);
* ``drain_events()``: ``localization_lost`` / ``relocalized`` records for events.jsonl.

``make_estimate`` builds what ``estimate()`` returns from (pose, health, localized, stamp)
keywords: pass ``behaviours.robot.PoseEstimate`` on the mission side (this leaf package does
not import behaviours/); the default is :class:`LocalizationState`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Union

import numpy as np

from localization.field import DistanceField
from localization.health import HealthMonitor, HealthParams, health_of_estimate
from localization.mcl import MclParams, MonteCarloLocalization
from localization.relocalization import ConvergenceCheck, ConvergenceParams, RelocalizationLog
from localization.scanmatch import GlobalMatcher
from localization.se2 import compose
from planning.geometry import Pose2D, wrap_angle

AMBIGUITY_RATIO = 0.98   # a rival hypothesis scoring >= 0.98 x the estimate's: not relocalized yet
RIVAL_DISTANCE_M = 1.0   # ... when it is farther than this from the estimate
RIVAL_YAW_RAD = 0.5      # ... or turned more than this


@dataclass(frozen=True)
class LocalizationState:
    """Default ``estimate()`` result: same fields as behaviours.robot.PoseEstimate."""

    pose: Pose2D
    health: float = 1.0
    localized: bool = True
    stamp: float = 0.0


class MclLocalizer:
    """MCL-based localization for a backend (see module doc)."""

    mode = "mcl"

    def __init__(self, grid, start: Pose2D, rng: Union[np.random.Generator, int, None] = 0,
                 params: Optional[MclParams] = None, health: Optional[HealthParams] = None,
                 convergence: Optional[ConvergenceParams] = None,
                 make_estimate: Callable[..., object] = LocalizationState,
                 truth: Optional[Callable[[], Pose2D]] = None,
                 start_std_xy: float = 0.1, start_std_yaw: float = 0.05):
        self.params = params or MclParams()
        self.field = DistanceField(grid, self.params.laser_likelihood_max_dist)
        self.mcl = MonteCarloLocalization(grid, self.params, rng, distance_field=self.field)
        self.mcl.init_pose(start, start_std_xy, start_std_yaw)
        self.monitor = HealthMonitor(health)
        self.check = ConvergenceCheck(convergence)
        self.log = RelocalizationLog()
        self.make_estimate = make_estimate
        self.truth = truth
        self.odom = Pose2D(0.0, 0.0, 0.0)
        self.t = 0.0
        self.relocalizing = False
        self.requests = 0
        self._start = start
        self._events: list[dict] = []
        self._mode = ""
        self._matcher = None
        self.ambiguous = 0

    # -- the backend hook --------------------------------------------------------------
    def update(self, odom_delta: Pose2D, scan, t: float) -> None:
        """Odometry motion of the step (body frame of its start) and the new scan (or None)."""
        self.odom = compose(self.odom, odom_delta)
        self.t = float(t)
        if scan is None:
            return
        self.mcl.update(self.odom, scan)
        pose = self.mcl.pose_at(self.odom)
        est = self.mcl.estimate
        if pose is None or est is None:
            return
        h = health_of_estimate(self.field, est, pose, scan, self.monitor.params)
        was = self.monitor.localized
        now = self.monitor.update(t, h)
        if was and not now and not self.relocalizing:
            self._events.append({"t": self.t, "type": "localization_lost",
                                 "health": None if self.monitor.smoothed is None else round(self.monitor.smoothed, 4),
                                 "estimate": _pose_list(pose)})
        if self.relocalizing and self.check.update_from_estimate(t, self.monitor.smoothed, est):
            rival = self._rival(pose, scan) if self._mode == "global" else self._better_elsewhere(pose, scan)
            if rival is not None:  # not unambiguous: keep relocalizing (the tree bounds it)
                self.check.reset()
                self.ambiguous += 1
                kind = "relocalization_ambiguous" if self._mode == "global" else "relocalization_contradicted"
                self._events.append({"t": self.t, "type": kind,
                                     "estimate": _pose_list(pose), "rival": _pose_list(rival.pose),
                                     "rival_score": round(float(rival.score), 4)})
                return
            self.relocalizing = False
            a = self.log.converged(t, pose, self.truth() if self.truth else None)
            if a is not None:
                self._events.extend(e for e in self.log.events()[-1:] if e["type"] == "relocalized")

    def _rival(self, pose: Pose2D, scan):
        """A global scan-match hypothesis that rivals ``pose``: farther than ``RIVAL_DISTANCE_M``
        or ``RIVAL_YAW_RAD`` from it and scoring at least ``AMBIGUITY_RATIO`` of the best
        hypothesis near it (none near: the best far one). None when ``pose`` is unambiguous."""
        split = self._near_far(pose, scan)
        if split is None:
            return None
        best_near, best_far = split
        if best_near is None:
            return best_far
        return best_far if best_far.score >= AMBIGUITY_RATIO * best_near else None

    def _better_elsewhere(self, pose: Pose2D, scan):
        """A far global scan-match hypothesis (as in :meth:`_rival`) that the scan fits clearly
        better than ``pose``: the best score near ``pose`` (the hypotheses near it, or the score
        at ``pose`` itself) below ``AMBIGUITY_RATIO`` of it. A tie is no contradiction (the
        prior decides it). None when nothing far beats ``pose``."""
        split = self._near_far(pose, scan)
        if split is None:
            return None
        best_near, best_far = split
        here = self._matcher.score_at(scan, pose)
        near = max(s for s in (best_near, here, 0.0) if s is not None)
        return best_far if near < AMBIGUITY_RATIO * best_far.score else None

    def _near_far(self, pose: Pose2D, scan):
        """(best score of the hypotheses near ``pose`` or None, best far hypothesis) of a
        global match of ``scan``; None when no hypothesis is far from ``pose``."""
        if self._matcher is None:
            self._matcher = GlobalMatcher(self.field, self.params.matcher)
        hyps = self._matcher.match(scan)
        near, far = [], []
        for h in hyps:
            d = math.hypot(h.pose.x - pose.x, h.pose.y - pose.y)
            dyaw = abs(wrap_angle(h.pose.yaw - pose.yaw))
            (far if d > RIVAL_DISTANCE_M or dyaw > RIVAL_YAW_RAD else near).append(h)
        if not far:
            return None
        return (max(h.score for h in near) if near else None), max(far, key=lambda h: h.score)

    def estimate(self):
        """The current estimate (map frame) or None before the first filter update."""
        pose = self.mcl.pose_at(self.odom)
        if pose is None:
            if self.mcl.map_to_odom is None and not self.relocalizing:
                pose = compose(self._start, self.odom)  # before the first scan: dead reckoning
            else:
                return None
        h = self.monitor.smoothed
        localized = bool(self.monitor.localized and not self.relocalizing)
        if h is None:  # no scan yet since the start or a (re)initialization: the verdict stands
            h = 1.0 if localized else 0.0
        return self.make_estimate(pose=pose, health=float(h), localized=localized, stamp=self.t)

    def request_global(self) -> bool:
        """Nav2's ``reinitialize_global_localization``: scan-matched seed from the next scan."""
        self._begin("global", None)
        self.mcl.init_global()
        return True

    def request_around(self, pose: Pose2D, std_xy: float, std_yaw: float) -> bool:
        """Nav2's ``/initialpose`` with a diagonal covariance."""
        self._begin("around", pose)
        self.mcl.init_pose(pose, std_xy=std_xy, std_yaw=std_yaw)
        return True

    # -- introspection -------------------------------------------------------------------
    def particles(self) -> np.ndarray:
        """(N, 4) x, y, yaw, weight of the particle cloud (map frame, at the last update)."""
        return self.mcl.particles()

    def drain_events(self) -> list[dict]:
        out, self._events = self._events, []
        return out

    def _begin(self, reason: str, hint: Optional[Pose2D]) -> None:
        self.requests += 1
        self._mode = reason
        self.relocalizing = True
        self.monitor.reset(localized=False)
        self.check.reset()
        self.log.start(self.t, reason, sensed=None, hint=hint)
        self._events.append({"t": self.t, "type": "relocalization_started", "mode": reason,
                             "hint": _pose_list(hint) if hint else None, "attempt": len(self.log.attempts)})


def _pose_list(p: Pose2D) -> list[float]:
    return [round(p.x, 4), round(p.y, 4), round(p.yaw, 5)]

"""Relocalization helpers for the tree's relocalize branch (after a kidnap, sensed or silent).

Owns three small things, all on the caller's clock (seconds) and in the map frame:
  * :func:`start_relocalization`: re-initialise a :class:`~localization.mcl.MonteCarloLocalization`
    globally (scan-matched seed) or around a hint pose with standard deviations;
  * :class:`ConvergenceCheck`: "relocalized" = the smoothed health is at least
    ``min_health`` (0.6 = HEALTH_THRESHOLD + the monitor's hysteresis) **and** the estimate is
    one tight mode (best-cluster sigma_xy <= 0.35 m, sigma_yaw <= 0.35 rad, cluster weight >= 0.9),
    held for ``hold_s`` (1 s) of consecutive checks. The sigmas are loose because AMCL's cloud
    with the seed's alphas (0.2) stays about 0.25 m / 0.25 rad wide even when its mean is
    within a few cm; the cluster weight is what rejects a cloud still split between
    hypotheses. On the robot pass AMCL's covariance (cluster weight 1);
  * :class:`RelocalizationLog`: one :class:`Attempt` per relocalization with its start, reason,
    time to converge (s) and, in the simulator, the true error at convergence; ``events()``
    gives ``relocalized`` records for events.jsonl and ``summary()`` the time distribution.

The manoeuvre (the seed's circle of radius 0.2 m at 0.2 m/s) belongs to the behaviours.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from localization.health import HEALTH_THRESHOLD, HealthParams, spread_from_cov
from planning.geometry import Pose2D, wrap_angle


def start_relocalization(mcl, scan=None, around: Optional[Pose2D] = None, std_xy: float = 0.5,
                         std_yaw: float = 0.5) -> None:
    """Re-initialise the filter: globally (scan-matched when ``scan`` is given now, else from the
    next scan it is fed) or, with ``around``, a Gaussian with ``std_xy`` (m) / ``std_yaw`` (rad)."""
    if around is not None:
        mcl.init_pose(around, std_xy=std_xy, std_yaw=std_yaw)
    else:
        mcl.init_global(scan)


@dataclass
class ConvergenceParams:
    """When is a relocalization done (m, rad, s)."""

    min_health: float = HEALTH_THRESHOLD + HealthParams().hysteresis
    max_sigma_xy: float = 0.35
    max_sigma_yaw: float = 0.35
    min_cluster_weight: float = 0.9
    hold_s: float = 1.0


class ConvergenceCheck:
    """Feed it every tick; ``converged`` turns True once the conditions held for ``hold_s``."""

    def __init__(self, params: Optional[ConvergenceParams] = None):
        self.params = params or ConvergenceParams()
        self._ok_since: Optional[float] = None
        self.converged = False
        self.converged_at: Optional[float] = None

    def reset(self) -> None:
        self._ok_since = None
        self.converged = False
        self.converged_at = None

    def conditions_met(self, health: Optional[float], sigma_xy: float, sigma_yaw: float,
                       cluster_weight: float = 1.0) -> bool:
        p = self.params
        return (health is not None and health >= p.min_health and sigma_xy <= p.max_sigma_xy
                and sigma_yaw <= p.max_sigma_yaw and cluster_weight >= p.min_cluster_weight)

    def update(self, t: float, health: Optional[float], sigma_xy: float, sigma_yaw: float,
               cluster_weight: float = 1.0) -> bool:
        """One check at time ``t`` with the smoothed health and the estimate's spread."""
        if self.converged:
            return True
        if self.conditions_met(health, sigma_xy, sigma_yaw, cluster_weight):
            if self._ok_since is None:
                self._ok_since = float(t)
            if t - self._ok_since >= self.params.hold_s - 1e-9:
                self.converged = True
                self.converged_at = float(t)
        else:
            self._ok_since = None
        return self.converged

    def update_from_estimate(self, t: float, health: Optional[float], estimate) -> bool:
        """Same, from an :class:`~localization.mcl.Estimate` (its best-cluster covariance)."""
        sxy, syaw = spread_from_cov(estimate.cov)
        return self.update(t, health, sxy, syaw, estimate.cluster_weight)


@dataclass
class Attempt:
    """One relocalization: from ``started`` (the moment the robot was set down / the loss was
    detected) to ``converged_at``; errors are against the truth when the simulator knows it."""

    started: float
    reason: str
    sensed: Optional[bool]          # None: not known to the caller
    hint: Optional[Pose2D] = None
    converged_at: Optional[float] = None
    failed_at: Optional[float] = None
    failure: str = ""
    estimate: Optional[Pose2D] = None
    error_xy: Optional[float] = None
    error_yaw: Optional[float] = None

    @property
    def time_to_converge(self) -> Optional[float]:
        return None if self.converged_at is None else self.converged_at - self.started

    @property
    def done(self) -> bool:
        return self.converged_at is not None or self.failed_at is not None


@dataclass
class RelocalizationLog:
    """All relocalization attempts of a run."""

    attempts: list[Attempt] = field(default_factory=list)

    @property
    def current(self) -> Optional[Attempt]:
        return self.attempts[-1] if self.attempts and not self.attempts[-1].done else None

    def start(self, t: float, reason: str, sensed: Optional[bool], hint: Optional[Pose2D] = None) -> Attempt:
        """Begin an attempt; a still-open one is closed as superseded."""
        if self.current is not None:
            self.fail(t, "superseded")
        a = Attempt(float(t), reason, None if sensed is None else bool(sensed), hint)
        self.attempts.append(a)
        return a

    def converged(self, t: float, estimate: Pose2D, truth: Optional[Pose2D] = None) -> Optional[Attempt]:
        a = self.current
        if a is None:
            return None
        a.converged_at, a.estimate = float(t), estimate
        if truth is not None:
            a.error_xy = math.hypot(estimate.x - truth.x, estimate.y - truth.y)
            a.error_yaw = abs(wrap_angle(estimate.yaw - truth.yaw))
        return a

    def fail(self, t: float, why: str) -> Optional[Attempt]:
        a = self.current
        if a is not None:
            a.failed_at, a.failure = float(t), why
        return a

    def events(self) -> list[dict]:
        """``relocalized`` / ``relocalization_failed`` records (t = end of the attempt)."""
        out = []
        for a in self.attempts:
            if a.converged_at is not None:
                ev = {"t": a.converged_at, "type": "relocalized", "reason": a.reason, "sensed": a.sensed,
                      "started": a.started, "time_to_converge_s": round(a.time_to_converge, 3),
                      "estimate": [a.estimate.x, a.estimate.y, a.estimate.yaw] if a.estimate else None}
                if a.error_xy is not None:
                    ev["error_xy_m"] = round(a.error_xy, 4)
                    ev["error_yaw_deg"] = round(math.degrees(a.error_yaw), 3)
                out.append(ev)
            elif a.failed_at is not None:
                out.append({"t": a.failed_at, "type": "relocalization_failed", "reason": a.reason,
                            "sensed": a.sensed, "started": a.started, "why": a.failure})
        return out

    def summary(self) -> dict:
        """Counts and the distribution of the time to converge (s)."""
        times = np.array([a.time_to_converge for a in self.attempts if a.converged_at is not None])
        out = {"attempts": len(self.attempts), "converged": int(times.size),
               "failed": sum(1 for a in self.attempts if a.failed_at is not None)}
        if times.size:
            out.update({"median_s": float(np.median(times)), "p90_s": float(np.percentile(times, 90)),
                        "max_s": float(times.max())})
        return out

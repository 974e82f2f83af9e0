"""Waypoint fusion: gate observations -> one target point (the seed's policy by default).

The seed averaged the queued observations after dropping those farther than 2 m from their
mean. :func:`fuse_observations` is the one function the gate tracker of the localization
package replaces (see ``SelectWaypoint(fuse=...)``). Map frame, metres, radians.
"""
from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from mission.blackboard import FinishedTarget, Target
from mission.config import WaypointConfig
from perception.observation import GateObservation
from planning.geometry import Point2D, Pose2D

Fusion = Callable[[Sequence[GateObservation], WaypointConfig], Optional[tuple[Point2D, float, int, bool]]]


def is_finished(point: Point2D, finished: Sequence[FinishedTarget], radius: float) -> bool:
    """True when ``point`` lies within ``radius`` of a reached or failed target."""
    return any(point.distance_to(f.point) <= radius for f in finished)


def pending_observations(observations: Sequence[GateObservation], finished: Sequence[FinishedTarget],
                         cfg: WaypointConfig) -> list[GateObservation]:
    """Observations that can still make a target: legal direction (not a one-way door seen
    from its wrong side) and not at a gate already reached or failed."""
    return [o for o in observations
            if not o.reversed and not is_finished(o.target, finished, cfg.finished_radius_m)]


def fuse_observations(observations: Sequence[GateObservation], cfg: WaypointConfig
                      ) -> Optional[tuple[Point2D, float, int, bool]]:
    """The seed's fusion: drop observations farther than ``outlier_distance_m`` from the mean,
    average the rest. Returns (point, direction (circular mean), count, single_cone) or None."""
    if not observations:
        return None
    mx = sum(o.target.x for o in observations) / len(observations)
    my = sum(o.target.y for o in observations) / len(observations)
    kept = [o for o in observations
            if math.hypot(o.target.x - mx, o.target.y - my) <= cfg.outlier_distance_m]
    if not kept:
        return None
    x = sum(o.target.x for o in kept) / len(kept)
    y = sum(o.target.y for o in kept) / len(kept)
    direction = math.atan2(sum(math.sin(o.direction) for o in kept), sum(math.cos(o.direction) for o in kept))
    single = sum(o.is_single_cone for o in kept) * 2 > len(kept)
    return Point2D(x, y), direction, len(kept), single


def goal_beyond(point: Point2D, direction: float, beyond_m: float) -> Pose2D:
    """The navigation goal just past the gate along its direction, oriented along it."""
    return Pose2D(point.x + beyond_m * math.cos(direction), point.y + beyond_m * math.sin(direction), direction)


class SelectWaypoint(MissionBehaviour):
    """select waypoint -- fuses pending observations into ``current_target`` (its one writer).

    Keeps the target's id while the fused point stays within ``finished_radius_m`` of it,
    clears a target once it is finished or the observation queue is cleared (a kidnap). SUCCESS when there is a target, FAILURE otherwise.
    Reads ``observations``, ``finished_targets``, ``observation_clear_request``; writes ``current_target``.
    """

    READS = ("observations", "finished_targets", "observation_clear_request")
    WRITES = ("current_target",)

    def __init__(self, context: MissionContext, name: str = "select waypoint", fuse: Fusion = fuse_observations):
        super().__init__(name, context)
        self.fuse = fuse
        self._next_id = 0
        self._target: Optional[Target] = None
        self._cleared_at = float("-inf")

    def update(self) -> Status:
        cfg = self.config.waypoints
        finished = self.bb.finished_targets
        if self.bb.observation_clear_request > self._cleared_at:
            # a kidnap: the target was seen from a pose that no longer holds
            self._cleared_at = self.bb.observation_clear_request
            self._target = None
        if self._target is not None and any(f.target_id == self._target.target_id for f in finished):
            self._target = None
        pending = pending_observations(self.bb.observations, finished, cfg)
        if self._target is not None:
            # Keep pursuing the current gate: refine it only with observations of that gate.
            pending = [o for o in pending if o.target.distance_to(self._target.point) <= cfg.outlier_distance_m]
            enough = len(pending) >= 1
        else:
            enough = len(pending) >= cfg.min_observations
        fused = self.fuse(pending, cfg) if enough else None
        if fused is not None:
            point, direction, count, single = fused
            same = self._target is not None and point.distance_to(self._target.point) <= cfg.finished_radius_m
            if same:
                target_id = self._target.target_id
            else:
                target_id = self._next_id
                self._next_id += 1
            self._target = Target(target_id, point, direction, goal_beyond(point, direction, cfg.goal_beyond_gate_m),
                                  count, single)
        self.bb.current_target = self._target
        return Status.SUCCESS if self._target is not None else Status.FAILURE

"""Waypoint selection: gate observations or gate tracks -> the one target being pursued.

Two policies, chosen by ``waypoints.fusion`` in the config:

* ``tracks`` (default): the gate tracker (localization.tracks, run by the gather behaviour
  TrackGates, snapshot in ``gate_tracks``) replaces the seed's average. The target is the
  nearest confirmed, legal, not yet passed gate or single cone the robot is on the entry side
  of (the tracker's ``targets_ahead``: ``selectable`` in the snapshot), never one reached or
  failed before (same track id, or within ``finished_radius_m``). A pursued target is kept, its point
  and direction following the track's estimate, until it is finished (reached or given up)
  or its track is gone (a kidnap); a gate passed on the way to it is never targeted, nor
  one off the way to the goal (``waypoints.detour_max_m``, :mod:`behaviours.way`).
* ``seed``: the seed averaged the queued observations after dropping those farther than
  2 m from their mean (:func:`fuse_observations`, replaceable with ``SelectWaypoint(fuse=...)``).

Map frame, metres, radians.
"""
from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.blackboard import FinishedTarget, Target, TrackedGate
from behaviours.config import FusionPolicy, WaypointConfig
from behaviours.way import WayToGoal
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


def track_candidates(tracks: Sequence[TrackedGate], finished: Sequence[FinishedTarget],
                     cfg: WaypointConfig) -> list[TrackedGate]:
    """Tracks that can become the target: selectable (confirmed, legal, not passed, robot on
    the entry side) and not reached or failed before (by id or position); nearest first."""
    done_ids = {f.target_id for f in finished}
    out = [t for t in tracks if t.selectable and t.track_id not in done_ids
           and not is_finished(t.point, finished, cfg.finished_radius_m)]
    out.sort(key=lambda t: (t.distance, t.track_id))
    return out


def goal_beyond(point: Point2D, direction: float, beyond_m: float) -> Pose2D:
    """The navigation goal just past the gate along its direction, oriented along it."""
    return Pose2D(point.x + beyond_m * math.cos(direction), point.y + beyond_m * math.sin(direction), direction)


class SelectWaypoint(MissionBehaviour):
    """select waypoint -- the target to pursue, chosen by the config's policy.

    ``fusion: seed``: fuses pending observations; keeps the target's id while the fused point
    stays within ``finished_radius_m`` of it. ``fusion: tracks``: picks from ``gate_tracks``
    (see the module doc); the target's id is the track's, its point and direction follow the
    track's estimate. Either way a target is cleared once it is finished or after a kidnap
    (``observation_clear_request``). SUCCESS when there is a target, FAILURE otherwise.

    Blackboard:
        reads: ``observations``, ``gate_tracks``, ``finished_targets``, ``observation_clear_request``,
            ``pose``, ``goal``
        writes: ``current_target``
    """

    NAME = "select waypoint"
    READS = ("observations", "gate_tracks", "finished_targets", "observation_clear_request", "pose", "goal")
    WRITES = ("current_target",)

    def __init__(self, context: MissionContext, name: Optional[str] = None, fuse: Fusion = fuse_observations):
        super().__init__(context, name)
        self.fuse = fuse
        self._next_id = 0
        self._target: Optional[Target] = None
        self._cleared_at = float("-inf")
        self._way = WayToGoal(context.grid, self.config.waypoints.detour_max_m)
        self._off_way_said: dict[int, float] = {}

    def update(self) -> Status:
        cfg = self.config.waypoints
        finished = self.bb.finished_targets
        if self.bb.observation_clear_request > self._cleared_at:
            # a kidnap: the target was seen from a pose that no longer holds
            self._cleared_at = self.bb.observation_clear_request
            self._target = None
        if self._target is not None and any(f.target_id == self._target.target_id for f in finished):
            self._target = None
        if cfg.fusion == FusionPolicy.TRACKS:
            self._target = self._from_tracks(cfg, finished)
        else:
            self._target = self._from_observations(cfg, finished)
        self.bb.current_target = self._target
        return Status.SUCCESS if self._target is not None else Status.FAILURE

    def _from_tracks(self, cfg: WaypointConfig, finished: Sequence[FinishedTarget]) -> Optional[Target]:
        tracks = self.bb.gate_tracks
        by_id = {t.track_id: t for t in tracks}
        current = None
        if self._target is not None:
            current = by_id.get(self._target.target_id)
            if current is not None and not current.legal:
                current = None
        chosen = current
        if chosen is None:
            candidates = [t for t in track_candidates(tracks, finished, cfg) if self._on_the_way(t)]
            if not candidates:
                return None
            chosen = candidates[0]
            self.context.event("target_selected", target_id=chosen.track_id, kind=chosen.kind,
                               x=round(chosen.point.x, 3), y=round(chosen.point.y, 3),
                               distance=round(chosen.distance, 3), observations=chosen.observations)
        held = self._target
        if (held is not None and held.target_id == chosen.track_id and held.point == chosen.point
                and held.direction == chosen.direction and held.observations == chosen.observations
                and held.single_cone == chosen.single_cone):
            return held  # the track's estimate has not moved: the same target
        return Target(chosen.track_id, chosen.point, chosen.direction,
                      goal_beyond(chosen.point, chosen.direction, cfg.goal_beyond_gate_m),
                      chosen.observations, chosen.single_cone)

    def _on_the_way(self, track: TrackedGate) -> bool:
        """Whether passing the track's gate keeps to the way to the goal (behaviours.way);
        a gate off it is not targeted (an event says so once per judgement)."""
        estimate, goal = self.bb.pose, self.bb.goal
        if estimate is None or goal is None:
            return True
        robot = (estimate.pose.x, estimate.pose.y)
        ok, detour = self._way.on_the_way(track.track_id, robot, (track.point.x, track.point.y), (goal.x, goal.y))
        if not ok and self._off_way_said.get(track.track_id) != round(detour, 1):
            self._off_way_said[track.track_id] = round(detour, 1)
            self.context.event("target_off_the_way", target_id=track.track_id, detour_m=round(detour, 2),
                               x=round(track.point.x, 3), y=round(track.point.y, 3))
        return ok

    def _from_observations(self, cfg: WaypointConfig, finished: Sequence[FinishedTarget]) -> Optional[Target]:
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
            return Target(target_id, point, direction, goal_beyond(point, direction, cfg.goal_beyond_gate_m),
                          count, single)
        return self._target

"""Gate tracking: the map-frame memory of gates and single cones seen by the camera.

Replaces the seed's average of the last waypoints. Every gate observation (a
``perception.observation.GateObservation``: map-frame target, legal direction, left/right
cone sightings, one of them possibly virtual) is associated with a :class:`GateTrack` or
starts a new one. Positions are map-frame metres, directions radians, times the caller's
clock (seconds). This module reads observations by attribute only (it imports no
perception code).

A track (:class:`localization.track.GateTrack`) holds a filterpy ``KalmanFilter`` on the
(x, y) of its target and one per real cone (static state, measurement noise growing with the
viewing distance, a small process noise for the drift of the localization). Its life:
  * **association**: an observation joins the track whose real cones of the same side
    (left = red/orange, right = yellow/blue) are nearest, when the largest of those cone
    distances is within ``gate_radius``; a single-cone track seen as a full gate becomes a
    gate track (the other cone is added), and so do two single-cone tracks of opposite sides
    that make a gate across the way (a gate seen one cone at a time, ``_pair_singles``);
  * **confirmation** after ``confirm_after`` observations; tentative tracks not seen for
    ``max_age_tentative`` seconds are dropped;
  * **rejection**: with a map, a track whose cone or target lies outside the map, in a wall
    or in unknown space is *illegal* (kept to absorb repeated sightings, never a target nor
    a constraint), re-checked at each update; a single cone's target is aimed into the free
    gap on its legal side, along the line from the cone to its virtual partner, never in a wall
    or within ``target_clearance`` of one (SPEC section 1); a single cone with no such point
    still constrains the path but is never a target (``aimable``);
  * **direction**: a gate's legal traversal heading comes from its cones' order
    (``planning.rules.Gate.direction``); a single cone's from its observations. A gate seen
    from its exit side is a one-way door for the planner (``planning_constraints`` hands
    the planner the gate with its direction; the planner closes it from that side);
  * **passed**: ``observe_robot`` with the estimated pose at every tick; when the robot's
    motion crosses a gate's line along its direction (within the cones plus
    ``pass_margin``), or brings a single cone from ahead to behind along the robot's motion
    within 1.5 m (SPEC section 1's pass, as the judge counts it), the track is marked passed. A passed track never becomes a target again, and a passed gate seen
    again stays passed (it still constrains the path);
  * **kidnap**: ``clear()`` forgets everything (``clear(keep_passed_before=t)`` all but the
    tracks passed before t); ``forget_since(t)`` rebuilds the tracks
    from the observations stamped before ``t`` (a silent kidnap: later ones were placed
    with a wrong pose); ``reanchor(correction, since)`` instead moves those observations by
    a rigid map-frame correction (old estimate -> new estimate) and rebuilds.

``targets_ahead(robot)`` lists the confirmed, not passed, legal tracks the robot is on the
entry side of, nearest first; choosing the target among them (and never one finished) is
the tree's waypoint-fusion role, :mod:`behaviours.fusion`.
"""
from __future__ import annotations

import itertools
import math
from collections import deque
from typing import Iterable, Optional

import numpy as np

from localization.se2 import compose
from localization.track import (GateTrack, TrackConstraints, TrackKind, TrackParams, crosses_way, kf_point,
                                new_kf)
from planning.geometry import Point2D, Pose2D, wrap_angle
from planning.passages import cut_direction
from planning.rules import GATE_MAX_WIDTH_M, GATE_MIN_WIDTH_M, Cone, Gate

__all__ = ["GateTrack", "GateTracker", "TrackConstraints", "TrackKind", "TrackParams"]

PASS_RADIUS_M = 1.5  # SPEC section 1: a cone is passed when it goes behind within 1.5 m
CONE_CLEARANCE_M = 0.25  # cone base + robot radius (m)
#: Room a single cone's aim keeps beyond contact on both sides of it (m): a gap that leaves the
#: robot less than this to the cone and to the wall is not driven through (the robot stopped
#: 8 cm from a gate's blue cone seen alone, 0.5 m from a wall: bench issue9-3 seed 2 run 92).
SINGLE_PASS_MARGIN_M = 0.1
CUT_ALIGN_RAD = math.radians(30.0)  # two single cones pair into a gate only this near a corridor's cross-section


class GateTracker:
    """All gate tracks of a run. ``grid`` (OccupancyGrid-like) enables the map rejection and
    the ``target_clearance`` check (with ``field``, a DistanceField of the same map, or one
    built from the grid)."""

    def __init__(self, params: Optional[TrackParams] = None, grid=None, field=None):
        self.params = params or TrackParams()
        self.grid = grid
        if field is None and grid is not None and self.params.target_clearance > 0.0:
            from localization.field import DistanceField
            field = DistanceField(grid, max(2.0, self.params.target_clearance))
        self.field = field
        self._grid_shape = None if grid is None else np.shape(grid.occupied)  # (h, w), looked up once
        self.tracks: list[GateTrack] = []
        self._ids = itertools.count(1)
        self._prev_pose: Optional[Pose2D] = None
        self._events: list[dict] = []
        self.rejected_observations = 0

    # -- observations ----------------------------------------------------------------
    def update(self, observations: Iterable, now: Optional[float] = None) -> list[GateTrack]:
        """Ingest gate observations (map frame), oldest first; returns the tracks they touched."""
        touched = []
        for obs in observations:
            tr = self._ingest(obs)
            if tr is not None:
                touched.append(tr)
        if now is not None:
            self.prune(now)
        return touched

    def _ingest(self, obs, passed: Optional[tuple] = None) -> Optional[GateTrack]:
        if not self._valid_observation(obs):
            self.rejected_observations += 1
            return None
        track = self._associate(obs)
        if track is None:
            track = self._create(obs)
        else:
            self._update_track(track, obs)
        if passed is not None and not track.passed:
            track.passed, track.passed_at, track.passed_through = True, passed[0], passed[1]
        track.history.append(obs)
        while len(track.history) > self.params.history:
            track.history.popleft()
        track = self._pair_singles(track, obs.stamp)
        self._check_legal(track)
        return track

    def _pair_singles(self, tr: GateTrack, stamp: float) -> GateTrack:
        """A gate seen one cone at a time: two confirmed single-cone tracks of opposite sides
        that make a gate (``GATE_MIN_WIDTH_M``-``GATE_MAX_WIDTH_M`` apart, crossing the
        robot's way as perception pairs cones, :func:`crosses_way`, and, with a map, lying
        across the corridor, :func:`_across_the_corridor`) become one gate track; the
        older keeps its id; it is passed when either was (a single cone of it went by; the gate
        still constrains the path, a one-way door from its exit side). Returns the track that
        holds ``tr``'s cone."""
        if tr.kind != TrackKind.SINGLE or not tr.confirmed:
            return tr  # a tentative track may be a false detection: it pairs once confirmed
        mine = tr.anchor
        best, best_d = None, GATE_MAX_WIDTH_M
        for other in self.tracks:
            if other is tr or other.kind != TrackKind.SINGLE or not other.confirmed:
                continue
            if (other.left_kf is None) == (tr.left_kf is None):
                continue  # the same side: no gate
            c = other.anchor
            d = math.hypot(c.x - mine.x, c.y - mine.y)
            if GATE_MIN_WIDTH_M <= d <= best_d:
                best, best_d = other, d
        if best is None:
            return tr
        left, right = (tr, best) if tr.left_kf is not None else (best, tr)
        gate = Gate(Cone(left.anchor.x, left.anchor.y, left.left_colour),
                    Cone(right.anchor.x, right.anchor.y, right.right_colour))
        if self._prev_pose is not None and not crosses_way(gate.midpoint, gate.direction, self._prev_pose):
            return tr
        if self.grid is not None and not _across_the_corridor(self.grid, gate):
            return tr
        keep, gone = (tr, best) if tr.id < best.id else (best, tr)
        var = float(max(keep.target_kf.P[0, 0], gone.target_kf.P[0, 0]))
        keep.left_kf, keep.right_kf = left.left_kf, right.right_kf
        keep.left_colour, keep.right_colour = left.left_colour, right.right_colour
        keep.kind = TrackKind.GATE
        mid = gate.midpoint
        keep.target_kf = new_kf(mid.x, mid.y, var)
        keep.n_obs += gone.n_obs
        keep.confirmed = keep.confirmed or gone.confirmed
        keep.first_seen, keep.last_seen = min(keep.first_seen, gone.first_seen), max(keep.last_seen, gone.last_seen)
        keep.seen_reversed += gone.seen_reversed
        if gone.passed and not keep.passed:
            keep.passed, keep.passed_at, keep.passed_through = True, gone.passed_at, gone.passed_through
        keep._dir_c, keep._dir_s = math.cos(gate.direction), math.sin(gate.direction)
        keep.history = deque(sorted(list(keep.history) + list(gone.history), key=lambda o: o.stamp))
        while len(keep.history) > self.params.history:
            keep.history.popleft()
        keep._aim, keep.aimable = None, True
        self.tracks.remove(gone)
        self._event(stamp, keep, "became_gate", merged=gone.id)
        return keep

    @staticmethod
    def _valid_observation(obs) -> bool:
        try:
            vals = [obs.stamp, obs.target.x, obs.target.y, obs.direction, obs.distance,
                    obs.left.x, obs.left.y, obs.right.x, obs.right.y]
        except AttributeError:
            return False
        try:
            if not all(math.isfinite(float(v)) for v in vals):
                return False
        except (TypeError, ValueError):
            return False
        return not (obs.left.virtual and obs.right.virtual)

    def _meas_var(self, obs) -> float:
        p = self.params
        s = p.meas_std_base + p.meas_std_per_m * max(float(obs.distance), 0.0)
        return s * s

    def _associate(self, obs) -> Optional[GateTrack]:
        best, best_cost = None, self.params.gate_radius
        for tr in self.tracks:
            dists = []
            if not obs.left.virtual and tr.left_kf is not None:
                dists.append(math.hypot(obs.left.x - tr.left.x, obs.left.y - tr.left.y))
            if not obs.right.virtual and tr.right_kf is not None:
                dists.append(math.hypot(obs.right.x - tr.right.x, obs.right.y - tr.right.y))
            if not dists:
                continue
            cost = max(dists)
            if cost <= best_cost:
                best, best_cost = tr, cost
        return best

    def _create(self, obs) -> GateTrack:
        var = self._meas_var(obs)
        single = obs.left.virtual or obs.right.virtual
        tr = GateTrack(
            id=next(self._ids), kind=TrackKind.SINGLE if single else TrackKind.GATE,
            target_kf=new_kf(obs.target.x, obs.target.y, var),
            left_kf=None if obs.left.virtual else new_kf(obs.left.x, obs.left.y, var),
            right_kf=None if obs.right.virtual else new_kf(obs.right.x, obs.right.y, var),
            left_colour=obs.left.colour, right_colour=obs.right.colour,
            first_seen=float(obs.stamp), last_seen=float(obs.stamp),
            seen_reversed=1 if getattr(obs, "reversed", False) else 0,
            _dir_c=math.cos(obs.direction), _dir_s=math.sin(obs.direction))
        tr.confirmed = self.params.confirm_after <= 1
        self.tracks.append(tr)
        self._event(obs.stamp, tr, "created")
        return tr

    def _update_track(self, tr: GateTrack, obs) -> None:
        p = self.params
        var = self._meas_var(obs)
        R = np.eye(2) * var
        dt = max(float(obs.stamp) - tr.last_seen, 0.0)
        Q = np.eye(2) * (p.process_std ** 2) * dt
        obs_single = obs.left.virtual or obs.right.virtual
        if tr.kind == TrackKind.SINGLE and not obs_single:
            # the partner appeared: the track becomes a gate
            tr.kind = TrackKind.GATE
            if tr.left_kf is None:
                tr.left_kf = new_kf(obs.left.x, obs.left.y, var)
                tr.left_colour = obs.left.colour
            if tr.right_kf is None:
                tr.right_kf = new_kf(obs.right.x, obs.right.y, var)
                tr.right_colour = obs.right.colour
            tr.target_kf = new_kf(obs.target.x, obs.target.y, var)
            self._event(obs.stamp, tr, "became_gate")
        for kf, sighting in ((tr.left_kf, obs.left), (tr.right_kf, obs.right)):
            if kf is not None and not sighting.virtual:
                kf.predict(Q=Q)
                kf.update(np.array([[sighting.x], [sighting.y]]), R=R)
        if tr.kind == TrackKind.SINGLE or not obs_single:
            # a single-cone sighting of a gate says nothing new about the gate's midpoint
            tr.target_kf.predict(Q=Q)
            tr.target_kf.update(np.array([[obs.target.x], [obs.target.y]]), R=R)
        if not obs.left.virtual:
            tr.left_colour = obs.left.colour
        if not obs.right.virtual:
            tr.right_colour = obs.right.colour
        tr._dir_c += math.cos(obs.direction)
        tr._dir_s += math.sin(obs.direction)
        tr.n_obs += 1
        tr.last_seen = max(tr.last_seen, float(obs.stamp))
        if getattr(obs, "reversed", False):
            tr.seen_reversed += 1
        if not tr.confirmed and tr.n_obs >= p.confirm_after:
            tr.confirmed = True
            self._event(obs.stamp, tr, "confirmed")

    # -- map rejection -----------------------------------------------------------------
    def _cell_state(self, x: float, y: float) -> str:
        g = self.grid
        ix = int(math.floor((x - g.origin[0]) / g.resolution))
        iy = int(math.floor((y - g.origin[1]) / g.resolution))
        h, w = self._grid_shape
        if not (0 <= ix < w and 0 <= iy < h):
            return "outside the map"
        if g.occupied[iy, ix]:
            return "in a wall"
        if not g.free[iy, ix]:
            return "in unknown space"
        return ""

    def _clamp_single(self, tr: GateTrack) -> None:
        """Aim a single cone's target into its legal gap: on the line from the cone to its
        virtual partner, at the seed's distance but at most the middle of the free gap, at least
        ``CONE_CLEARANCE_M`` from the cone and ``target_clearance`` from the first non-free
        cell, each plus ``SINGLE_PASS_MARGIN_M``. No such point: not a target (``aimable`` False), still a constraint."""
        tr._aim, tr.aimable = None, True
        if tr.kind != TrackKind.SINGLE:
            return
        raw = kf_point(tr.target_kf)
        cone = tr.anchor
        seed_d = math.hypot(raw.x - cone.x, raw.y - cone.y)
        if seed_d <= 1e-6:
            return
        ux, uy = (raw.x - cone.x) / seed_d, (raw.y - cone.y) / seed_d
        step = 0.02
        gap = 0.0
        while gap < 2.0 * max(seed_d, 1.0):  # free length from the cone to the first non-free cell
            if self._cell_state(cone.x + ux * (gap + step), cone.y + uy * (gap + step)):
                break
            gap += step
        clear = max(self.params.target_clearance, 0.0)
        lo, hi = CONE_CLEARANCE_M + SINGLE_PASS_MARGIN_M, gap - clear - SINGLE_PASS_MARGIN_M
        if hi < lo - 1e-9:
            tr.aimable = False
            return
        d = min(max(min(seed_d, 0.5 * gap), lo), hi)
        x, y = cone.x + ux * d, cone.y + uy * d
        if not self._target_ok(x, y):
            tr.aimable = False
            return
        tr._aim = Point2D(x, y)

    def _target_ok(self, x: float, y: float) -> bool:
        if self._cell_state(x, y):
            return False
        if self.field is not None and self.params.target_clearance > 0.0:
            return bool(self.field.distance(np.array([x]), np.array([y]))[0] >= self.params.target_clearance)
        return True

    def _check_legal(self, tr: GateTrack) -> None:
        if self.grid is None:
            return
        self._clamp_single(tr)
        why = ""
        points = (("left cone", tr.left), ("right cone", tr.right), ("target", tr.target))
        if tr.kind == TrackKind.SINGLE:  # its aim is checked by _clamp_single (aimable)
            points = points[:2]
        for name, pt in points:
            if pt is None:
                continue
            state = self._cell_state(pt.x, pt.y)
            if state:
                why = f"{name} {state}"
                break
        if not why and tr.kind == TrackKind.GATE and self.field is not None and self.params.target_clearance > 0.0:
            t = tr.target
            if self.field.distance(np.array([t.x]), np.array([t.y]))[0] < self.params.target_clearance:
                why = "target too close to a wall"
        was = tr.legal
        tr.legal, tr.reject_reason = (not why), why
        if was and not tr.legal:
            self._event(tr.last_seen, tr, "rejected", why=why)

    # -- robot motion: passing ---------------------------------------------------------
    def observe_robot(self, t: float, pose: Pose2D) -> list[GateTrack]:
        """Give the robot's estimated pose each tick; returns the tracks passed by this move."""
        prev, self._prev_pose = self._prev_pose, pose
        if prev is None:
            return []
        mx, my = pose.x - prev.x, pose.y - prev.y
        if math.hypot(mx, my) > self.params.max_pose_jump or (mx == 0.0 and my == 0.0):
            return []
        passed = []
        step = math.hypot(mx, my)
        ux, uy = mx / step, my / step
        for tr in self.tracks:
            if tr.passed:
                continue
            if tr.kind == TrackKind.SINGLE:
                # SPEC section 1: the cone goes from ahead to behind along the motion, within 1.5 m
                c = tr.anchor
                f0 = (c.x - prev.x) * ux + (c.y - prev.y) * uy
                f1 = (c.x - pose.x) * ux + (c.y - pose.y) * uy
                if not (f0 > 0.0 >= f1) or math.hypot(c.x - pose.x, c.y - pose.y) > PASS_RADIUS_M:
                    continue
                tr.passed, tr.passed_at, tr.passed_through = True, float(t), True
                passed.append(tr)
                self._event(t, tr, "passed", through=True)
                continue
            s0 = tr.signed_distance(prev.x, prev.y)
            s1 = tr.signed_distance(pose.x, pose.y)
            if not (s0 < 0.0 <= s1):
                continue
            f = -s0 / (s1 - s0)
            cx, cy = prev.x + f * mx, prev.y + f * my
            d, a = tr.direction, tr.anchor
            lat = -(cx - a.x) * math.sin(d) + (cy - a.y) * math.cos(d)
            half = 0.5 * tr.gate().width
            through = abs(lat) <= half + self.params.pass_margin
            if not through and abs(lat) > half + PASS_RADIUS_M:
                continue
            tr.passed, tr.passed_at, tr.passed_through = True, float(t), through
            passed.append(tr)
            self._event(t, tr, "passed", through=through)
        return passed

    def reset_robot(self) -> None:
        """Forget the previous pose (after a kidnap or a relocalization jump)."""
        self._prev_pose = None

    # -- queries -----------------------------------------------------------------------
    def targets_ahead(self, robot: Pose2D, max_distance: Optional[float] = None) -> list[GateTrack]:
        """Confirmed, not passed, legal (and, single cones, aimable) tracks whose entry side the
        robot is on -- gates only where they cross its way (:meth:`GateTrack.faces`) -- nearest
        first."""
        out = []
        for tr in self.tracks:
            if not tr.selectable_from(robot):
                continue
            dist = math.hypot(tr.target.x - robot.x, tr.target.y - robot.y)
            if max_distance is not None and dist > max_distance:
                continue
            out.append((dist, tr.id, tr))
        out.sort(key=lambda e: (e[0], e[1]))
        return [tr for _, _, tr in out]

    def planning_constraints(self) -> TrackConstraints:
        """Real cones (planning.rules.Cone) and gates (planning.rules.Gate) of the confirmed,
        legal tracks; passed gates are included (and listed again in ``passed_gates``)."""
        cones, gates, passed = [], [], []
        for tr in self.tracks:
            if not self.constrains(tr):
                continue
            cones.extend(tr.cones())
            if tr.kind == TrackKind.GATE:
                g = tr.gate()
                gates.append(g)
                if tr.passed:
                    passed.append(g)
        return TrackConstraints(cones, gates, passed)

    @staticmethod
    def constrains(tr: GateTrack) -> bool:
        """Whether the track's real cones (and gate) are planning constraints: confirmed and legal."""
        return tr.confirmed and tr.legal

    def prune(self, now: float) -> None:
        """Drop tentative tracks not seen for ``max_age_tentative`` seconds."""
        keep = []
        for tr in self.tracks:
            if not tr.confirmed and now - tr.last_seen > self.params.max_age_tentative:
                self._event(now, tr, "dropped")
                continue
            keep.append(tr)
        self.tracks = keep

    # -- kidnap ------------------------------------------------------------------------
    def clear(self, keep_passed_before: Optional[float] = None) -> None:
        """Forget every track (their ids are not reused). With ``keep_passed_before`` = t, the
        tracks passed before t are kept, rebuilt from their observations stamped before t (new
        ids): a gate passed under a good pose still constrains the path and never becomes a
        target again, while everything seen or passed since t is forgotten."""
        if keep_passed_before is None:
            self.tracks = []
        else:
            t = float(keep_passed_before)
            self.tracks = [tr for tr in self.tracks
                           if tr.passed and tr.passed_at is not None and tr.passed_at < t]
            self.forget_since(t)
        self._prev_pose = None

    def forget_since(self, t: float) -> None:
        """Rebuild the tracks from the observations stamped before ``t``; passings after ``t``
        (judged with a wrong pose) are forgotten too."""
        self._rebuild(lambda obs: obs if obs.stamp < t else None,
                      lambda tr: tr.passed_at is not None and tr.passed_at < t)

    def reanchor(self, correction: Pose2D, since: float) -> None:
        """Move the observations stamped at or after ``since`` by the rigid map-frame
        ``correction`` (applied as ``correction ⊕ point``) and rebuild the tracks; passed
        marks are kept."""

        def move(obs):
            if obs.stamp < since:
                return obs
            return _transform_observation(obs, correction)

        self._rebuild(move, lambda tr: tr.passed)

    def _rebuild(self, fn, keep_passed) -> None:
        items = []
        for tr in self.tracks:
            carry = (tr.passed_at, tr.passed_through) if tr.passed and keep_passed(tr) else None
            for obs in tr.history:
                new = fn(obs)
                if new is not None:
                    items.append((new, carry))
        items.sort(key=lambda it: it[0].stamp)
        old_events, self._events = self._events, []  # a rebuild creates no records
        self.tracks = []
        for obs, carry in items:
            self._ingest(obs, passed=carry)
        self._events = old_events
        self._prev_pose = None

    # -- events ------------------------------------------------------------------------
    def _event(self, t, tr: GateTrack, what: str, **extra) -> None:
        ev = {"t": float(t), "type": "gate_track", "event": what, "id": tr.id, "kind": tr.kind,
              "target": [round(tr.target.x, 4), round(tr.target.y, 4)],
              "direction": round(tr.direction, 5), "n_obs": tr.n_obs}
        ev.update(extra)
        self._events.append(ev)

    def drain_events(self) -> list[dict]:
        """``gate_track`` records for events.jsonl since the last call."""
        out, self._events = self._events, []
        return out


def _across_the_corridor(grid, gate: Gate) -> bool:
    """Whether the gate's cones lie along the corridor's cross-section at either cone (within
    ``CUT_ALIGN_RAD``; planning.passages.cut_direction): a gate spans the way, while cones one
    after another along a corridor (a slalom) do not."""
    seg = math.atan2(gate.right.y - gate.left.y, gate.right.x - gate.left.x)
    for cone in (gate.left, gate.right):
        phi = cut_direction(grid, cone)
        if abs(wrap_angle(2.0 * (seg - phi))) / 2.0 <= CUT_ALIGN_RAD:
            return True
    return False


def _transform_observation(obs, c: Pose2D):
    """A copy of a GateObservation with every map-frame point moved by ``c`` (and the heading
    turned by ``c.yaw``); works on any dataclass with the GateObservation fields."""
    import dataclasses

    def move_pt(pt):
        q = compose(c, Pose2D(pt.x, pt.y, 0.0))
        return q.x, q.y

    tx, ty = move_pt(obs.target)
    lx, ly = move_pt(obs.left)
    rx, ry = move_pt(obs.right)
    return dataclasses.replace(
        obs, target=type(obs.target)(tx, ty), direction=math.atan2(math.sin(obs.direction + c.yaw), math.cos(obs.direction + c.yaw)),
        left=dataclasses.replace(obs.left, x=lx, y=ly), right=dataclasses.replace(obs.right, x=rx, y=ry))

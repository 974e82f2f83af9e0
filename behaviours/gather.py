"""Data gathering: backend -> blackboard, first in every tick. Each always returns SUCCESS.

Every behaviour here owns (is the one writer of) the keys it writes, and carries out the
requests other behaviours post for those keys.
"""
from __future__ import annotations

import math
from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.blackboard import RecentCone, TrackedGate
from behaviours.coverage import CameraCoverage, camera_from
from behaviours.robot import PlanningConstraints
from localization.se2 import between, compose
from localization.track import selectable
from localization.tracks import GateTracker, TrackKind, TrackParams
from planning.geometry import Pose2D
from planning.rules import Cone, Gate, make_gate


def merge_sighting(cones: list, x: float, y: float, colour: str, radius_m: float) -> int:
    """Add a cone sighting at (x, y) (map, m) to ``cones`` ([x_sum, y_sum, n, colour] running
    means): into the first of the same colour whose mean is within ``radius_m``, else as a new
    one. Returns its index."""
    for i, (sx, sy, n, c) in enumerate(cones):
        if c == colour and math.hypot(sx / n - x, sy / n - y) <= radius_m:
            cones[i] = [sx + x, sy + y, n + 1, c]
            return i
    cones.append([x, y, 1, colour])
    return len(cones) - 1


class SetMissionPoses(MissionBehaviour):
    """Writes the mission's start and goal poses from the config.

    Blackboard:
        reads: none
        writes: ``start``, ``goal``
    """

    NAME = "set mission poses"
    WRITES = ("start", "goal")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self._written: Optional[tuple] = None

    def update(self) -> Status:
        poses = (self.config.start, self.config.goal)
        if poses != self._written:  # the config does not change: written on the first tick
            self.bb.start, self.bb.goal = poses
            self._written = poses
        return Status.SUCCESS


class GatherLocalization(MissionBehaviour):
    """Copies the backend's pose estimate and its health onto the blackboard.

    ``lost`` is the backend's verdict (health under its threshold). No estimate yet counts as
    not lost: the mission starts from the configured initial pose.

    Blackboard:
        reads: none
        writes: ``pose``, ``localization_health``, ``lost``
    """

    NAME = "gather localization"
    WRITES = ("pose", "localization_health", "lost")

    def update(self) -> Status:
        estimate = self.robot.pose_estimate()
        self.bb.pose = estimate
        if estimate is None:
            self.bb.localization_health = 0.0
            self.bb.lost = False
        else:
            self.bb.localization_health = float(estimate.health)
            self.bb.lost = not estimate.localized
        return Status.SUCCESS


class GatherKidnap(MissionBehaviour):
    """Copies the lift flag (Create3 ``/kidnap_status``) onto the blackboard.

    Blackboard:
        reads: none
        writes: ``kidnapped``
    """

    NAME = "gather kidnap"
    WRITES = ("kidnapped",)

    def update(self) -> Status:
        self.bb.kidnapped = bool(self.robot.kidnapped())
        return Status.SUCCESS


class GatherScan(MissionBehaviour):
    """The free distance around the robot (m) from the latest scan (None without a scan) and,
    while a relocalization is needed (its legs use them), per heading
    (:meth:`~behaviours.robot.ScanSummary.free_distances`; () otherwise: no cost per scan).

    Blackboard:
        reads: ``relocalization_needed``
        writes: ``clearance_m``, ``free_m``
    """

    NAME = "gather scan"
    READS = ("relocalization_needed",)
    WRITES = ("clearance_m", "free_m")

    def update(self) -> Status:
        summary = self.robot.scan_summary()
        self.bb.clearance_m = None if summary is None else float(summary.clearance)
        wanted = summary is not None and self.bb.relocalization_needed
        self.bb.free_m = tuple(float(v) for v in summary.free_distances()) if wanted else ()
        return Status.SUCCESS


class GatherObservations(MissionBehaviour):
    """Owns the observation queue (``observations``).

    Appends the backend's new gate observations, drops those older than
    ``observation_max_age_s`` and keeps the newest ``queue_size``; empties the queue of
    everything stamped before an ``observation_clear_request``.

    Also owns ``recent_cones``: the new observations' real cones in the odometry frame (placed
    with the estimate and odometry of this tick), a cone within ``RECENT_MERGE_M`` of one of
    the same colour replacing it, none older than ``relocalize.recent_cones_s``. A kidnap
    request does not empty it (after a false alarm the cones just seen are still beside the
    robot); the lift flag does (the robot is being carried away).

    Blackboard:
        reads: ``observation_clear_request``, ``pose``, ``kidnapped``
        writes: ``observations``, ``recent_cones``
    """

    NAME = "gather observations"
    READS = ("observation_clear_request", "pose", "kidnapped")
    WRITES = ("observations", "recent_cones")
    RECENT_MERGE_M = 0.3  # a cone seen again: nearer than this to its last place (m)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self._queue: list = []
        self._cleared: Optional[float] = None  # the clear request the queue was last filtered with
        self._oldest = math.inf  # the queue's oldest stamp
        self._recent: list = []  # recent_cones as written

    def update(self) -> Status:
        cfg = self.config.waypoints
        now = self.now()
        clear_before = self.bb.observation_clear_request
        new = self.robot.take_gate_observations()
        self._remember(new, now)
        if not new and clear_before == self._cleared and now - self._oldest <= cfg.observation_max_age_s:
            return Status.SUCCESS  # nothing new, cleared or too old: the queue stands as it is
        for obs in new:
            self.context.event("waypoint", x=round(obs.target.x, 3), y=round(obs.target.y, 3),
                               direction=round(obs.direction, 3), reversed=obs.reversed,
                               single=obs.is_single_cone, distance=round(obs.distance, 3))
        queue = [o for o in self._queue + list(new)
                 if o.stamp > clear_before and now - o.stamp <= cfg.observation_max_age_s]
        queue = queue[-cfg.queue_size:] if cfg.queue_size > 0 else []
        if len(queue) != len(self._queue) or any(a is not b for a, b in zip(queue, self._queue)):
            self._queue = queue
            self.bb.observations = tuple(queue)  # a new tuple only when the queue changed
        self._cleared = clear_before
        self._oldest = min((o.stamp for o in queue), default=math.inf)
        return Status.SUCCESS

    def _remember(self, new: list, now: float) -> None:
        """Write ``recent_cones`` (see the class doc); only when it changes."""
        if not new and not self._recent:
            return  # nothing to add and nothing to forget
        if self.bb.kidnapped:
            if self._recent:
                self._recent = []
                self.bb.recent_cones = ()
            return
        estimate = self.bb.pose
        if not new or estimate is None or estimate.odom is None:
            return
        horizon = now - self.config.relocalize.recent_cones_s
        recent = [c for c in self._recent if c.stamp >= horizon]
        for obs in new:
            for sighting in (obs.left, obs.right):
                if sighting.virtual:
                    continue
                at = compose(estimate.odom, between(estimate.pose, Pose2D(sighting.x, sighting.y, 0.0)))
                recent = [c for c in recent if c.colour != sighting.colour
                          or math.hypot(c.x - at.x, c.y - at.y) > self.RECENT_MERGE_M]
                recent.append(RecentCone(round(at.x, 4), round(at.y, 4), sighting.colour, obs.stamp))
        self._recent = recent
        self.bb.recent_cones = tuple(recent)


class GatherObstacleCones(MissionBehaviour):
    """Owns ``obstacle_cones``: the cones with no side rule (green) the camera saw.

    The backend's cone observations made while the estimated pose is trusted (not ``lost``,
    not ``kidnapped``, no relocalization pending) are merged with a cone of the same colour
    within ``MERGE_RADIUS_M`` (running mean); a cone seen ``min_observations`` times is
    written (map frame, rounded to mm) and stays. Emptied on an ``observation_clear_request``
    (a kidnap: positions placed with a wrong pose would block good paths). No rule applies to
    such a cone, but touching it is contact (SPEC section 1) and the lidar does not see it
    (below the scan plane), so the planner and the manoeuvres must know it.

    Blackboard:
        reads: ``observation_clear_request``, ``pose``, ``lost``, ``kidnapped``,
            ``relocalization_needed``
        writes: ``obstacle_cones``
    """

    NAME = "gather obstacle cones"
    READS = ("observation_clear_request", "pose", "lost", "kidnapped", "relocalization_needed")
    WRITES = ("obstacle_cones",)
    MERGE_RADIUS_M = 0.35

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self._cones: list[list] = []  # [x_sum, y_sum, n, colour]
        self._announced: set[int] = set()  # indices into _cones confirmed (an event each)
        self._cleared_at = float("-inf")
        self._untrusted_at = float("-inf")
        self._written: tuple = ()

    def update(self) -> Status:
        if self.bb.observation_clear_request > self._cleared_at:
            self._cleared_at = self.bb.observation_clear_request
            self._cones, self._announced = [], set()
        trusted = (self.bb.pose is not None and not self.bb.lost and not self.bb.kidnapped
                   and not self.bb.relocalization_needed)
        if not trusted:
            self._untrusted_at = self.now()
        for obs in self.robot.take_cone_observations():
            if trusted and obs.stamp > self._untrusted_at and obs.stamp > self._cleared_at:
                self._merge(obs.cone.x, obs.cone.y, obs.cone.colour)
        need = max(1, self.config.waypoints.min_observations)
        cones = []
        for i, (sx, sy, n, c) in enumerate(self._cones):
            if n >= need:
                cones.append(Cone(round(sx / n, 3), round(sy / n, 3), c))
                if i not in self._announced:
                    self._announced.add(i)
                    self.context.event("obstacle_cone", x=cones[-1].x, y=cones[-1].y, colour=c)
        cones = tuple(cones)
        if cones != self._written:
            self._written = cones
            self.bb.obstacle_cones = cones  # a new tuple only when it changed
        return Status.SUCCESS

    def _merge(self, x: float, y: float, colour: str) -> None:
        merge_sighting(self._cones, x, y, colour, self.MERGE_RADIUS_M)


class GatherCameraCoverage(MissionBehaviour):
    """Owns ``camera_coverage``: counts, per cell of a coarse grid over the static map, the
    ticks the cell was in the camera's view from the estimated pose (horizontal field of view
    ``peek.half_fov_deg``, range ``peek.range_m``, line of sight through the map's walls:
    :class:`behaviours.coverage.CameraCoverage`), while the pose is trusted (not ``lost``,
    not ``kidnapped``, no relocalization pending). An ``observation_clear_request`` (a kidnap)
    starts an empty one: a robot set down elsewhere has seen nothing there. Nothing without
    a map (``context.grid``) or with ``peek.enabled`` false (the key stays None).

    Blackboard:
        reads: ``pose``, ``lost``, ``kidnapped``, ``relocalization_needed``, ``observation_clear_request``
        writes: ``camera_coverage``
    """

    NAME = "gather camera coverage"
    READS = ("pose", "lost", "kidnapped", "relocalization_needed", "observation_clear_request")
    WRITES = ("camera_coverage",)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self._camera = camera_from(self.config.peek)
        self._coverage: Optional[CameraCoverage] = None
        self._cleared_at = float("-inf")

    def update(self) -> Status:
        cfg = self.config.peek
        grid = self.context.grid
        if not cfg.enabled or grid is None:
            return Status.SUCCESS
        request = self.bb.observation_clear_request
        if self._coverage is None or request > self._cleared_at:
            self._cleared_at = request
            self._coverage = CameraCoverage(grid, cfg.coverage_resolution_m, cfg.coverage_ticks)
            self.bb.camera_coverage = self._coverage
        estimate = self.bb.pose
        trusted = (estimate is not None and not self.bb.lost and not self.bb.kidnapped
                   and not self.bb.relocalization_needed)
        if trusted:
            self._coverage.mark(estimate.pose, self._camera)
        return Status.SUCCESS


class LatchRelocalization(MissionBehaviour):
    """Owns ``relocalization_needed``: latched by a kidnap request, released by success.

    needed = the latest ``relocalization_request`` is newer than ``relocalization_done``.

    Blackboard:
        reads: ``relocalization_request``, ``relocalization_done``
        writes: ``relocalization_needed``
    """

    NAME = "latch relocalization"
    READS = ("relocalization_request", "relocalization_done")
    WRITES = ("relocalization_needed",)

    def update(self) -> Status:
        needed = self.bb.relocalization_request > self.bb.relocalization_done
        self.bb.relocalization_needed = needed
        return Status.SUCCESS


class ShareKnownCones(MissionBehaviour):
    """Owns ``known_cones``/``known_gates`` and gives them to the planner through the port
    (fusion ``seed``; with fusion ``tracks`` TrackGates does this job instead).

    Real (not virtual) cones of every observation are merged with known cones of the same
    colour within ``merge_radius`` (running mean); gates are formed from observations whose
    both cones are real. The port is told them and the ``obstacle_cones`` only when something
    changed. Cleared on a kidnap
    request (positions seen under a wrong pose would block good paths).

    Blackboard:
        reads: ``observations``, ``observation_clear_request``, ``obstacle_cones``
        writes: ``known_cones``, ``known_gates``
    """

    NAME = "share known cones"
    READS = ("observations", "observation_clear_request", "obstacle_cones")
    WRITES = ("known_cones", "known_gates")
    MERGE_RADIUS_M = 0.35

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self._cones: list[list] = []  # [x_sum, y_sum, n, colour]
        self._gates: list[tuple[int, int]] = []  # indices into _cones (left, right)
        self._seen: set = set()
        self._cleared_at = float("-inf")
        self._shared: tuple = ((), ())

    def _merge(self, x: float, y: float, colour: str) -> int:
        return merge_sighting(self._cones, x, y, colour, self.MERGE_RADIUS_M)

    def update(self) -> Status:
        if self.bb.observation_clear_request > self._cleared_at:
            self._cleared_at = self.bb.observation_clear_request
            self._cones, self._gates, self._seen = [], [], set()
        for obs in self.bb.observations:
            key = (obs.stamp, obs.target.x, obs.target.y)
            if key in self._seen:
                continue
            self._seen.add(key)
            idx = [None if c.virtual else self._merge(c.x, c.y, c.colour) for c in (obs.left, obs.right)]
            if None not in idx and tuple(idx) not in self._gates:
                self._gates.append((idx[0], idx[1]))
        cones = tuple(Cone(round(sx / n, 3), round(sy / n, 3), c) for sx, sy, n, c in self._cones)
        gates = []
        for li, ri in self._gates:
            gate = make_gate(cones[li], cones[ri], self.config.sides)
            if gate is not None and gate not in gates:
                gates.append(gate)
        gates_t: tuple[Gate, ...] = tuple(gates)
        self.bb.known_cones = cones
        self.bb.known_gates = gates_t
        planned = cones + self.bb.obstacle_cones
        if (planned, gates_t) != self._shared:
            self.robot.set_planning_constraints(PlanningConstraints(cones=planned, gates=gates_t))
            self._shared = (planned, gates_t)
        return Status.SUCCESS


def _rounded(cone: Cone) -> Cone:
    return Cone(round(float(cone.x), 3), round(float(cone.y), 3), cone.colour)


class TrackGates(MissionBehaviour):
    """Owns ``gate_tracks`` (fusion ``tracks``): the gate tracker of localization.tracks, and
    what the planner is told of cones and gates (it replaces ShareKnownCones).

    Every tick, while the estimated pose is trusted (not ``lost``, not ``kidnapped``, no
    relocalization pending): the observations new in the queue go to the tracker (those
    arriving while the pose is not trusted were placed with a wrong pose and are skipped), and
    the estimated pose marks the tracks the robot goes through as passed. Tentative tracks
    unseen for ``observation_max_age_s`` are dropped; a track is confirmed after
    ``min_observations`` observations. It carries out ``observation_clear_request`` (a kidnap):
    every track is dropped except those passed before the kidnap -- for a silent kidnap, which
    is noticed late, before ``track_silent_rewind_s`` ahead of the request -- which still
    constrain the path and are never targets again. Then it writes the snapshot (``selectable``
    = the tracker's ``targets_ahead`` from the estimated pose) and, when they changed, gives the
    port the tracker's planning constraints: the real cones and the gates (passed ones
    included) with their legal direction, so that a gate approached from its exit side is a
    one-way door, and the ``obstacle_cones``. Tracker records go out as ``gate_track`` events.

    Blackboard:
        reads: ``observations``, ``observation_clear_request``, ``pose``, ``lost``, ``kidnapped``,
            ``relocalization_needed``, ``obstacle_cones``
        writes: ``gate_tracks``
    """

    NAME = "track gates"
    READS = ("observations", "observation_clear_request", "pose", "lost", "kidnapped",
             "relocalization_needed", "obstacle_cones")
    WRITES = ("gate_tracks",)

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        cfg = self.config.waypoints
        params = TrackParams(gate_radius=cfg.track_association_m, confirm_after=max(1, cfg.min_observations),
                             max_age_tentative=cfg.observation_max_age_s)
        self.tracker = GateTracker(params, grid=context.grid)
        self._seen: set = set()
        self._seen_queue: Optional[tuple] = None  # the observations tuple _seen was made from
        self._cleared_at = float("-inf")
        self._untrusted_at = float("-inf")
        self._shared: tuple = ((), ())
        self._tracks_key: Optional[tuple] = None  # the tracker's state the cache below is of
        self._entries: dict = {}  # per-track key -> (static entry, rounded cones, rounded gate)
        self._static: list[tuple] = []  # per track: (track, target, direction, anchor, cones, gate)
        self._constraints: tuple = ((), ())
        self._stale = True  # the tracker may have changed since the cache was checked
        self._snap_key: Optional[tuple] = None  # (cache, robot x, y) the snapshot below is of
        self._snap: tuple = ()

    def update(self) -> Status:
        cfg = self.config.waypoints
        now = self.now()
        tracker = self.tracker
        if self.bb.observation_clear_request > self._cleared_at:
            request = self.bb.observation_clear_request
            self._cleared_at = request
            cut = request if self.bb.kidnapped else request - cfg.track_silent_rewind_s
            before = len(tracker.tracks)
            tracker.clear(keep_passed_before=cut)
            self._stale = True
            self.context.event("gate_track", event="cleared", kept=len(tracker.tracks),
                               dropped=before - len(tracker.tracks), passed_before=round(cut, 3))
        estimate = self.bb.pose
        trusted = (estimate is not None and not self.bb.lost and not self.bb.kidnapped
                   and not self.bb.relocalization_needed)
        if not trusted:
            self._untrusted_at = now
        observations = self.bb.observations
        new = []
        if observations is not self._seen_queue:  # the same tuple as last tick holds nothing new
            keys = set()
            for obs in observations:
                key = (obs.stamp, obs.target.x, obs.target.y, obs.direction)
                keys.add(key)
                if key not in self._seen and trusted and obs.stamp > self._untrusted_at:
                    new.append(obs)
            self._seen, self._seen_queue = keys, observations
        if new:
            tracker.update(new)
            self._stale = True
        count = len(tracker.tracks)
        tracker.prune(now)
        if len(tracker.tracks) != count:
            self._stale = True
        if trusted:
            if tracker.observe_robot(now, estimate.pose):
                self._stale = True
        else:
            tracker.reset_robot()
        for record in tracker.drain_events():
            self.context.emit(record)
        if self._stale:
            self._refresh_static()
            self._stale = False
        self.bb.gate_tracks = self._snapshot(None if estimate is None else estimate.pose)
        cones, gates = self._constraints
        cones = cones + self.bb.obstacle_cones
        if (cones, gates) != self._shared:
            self.robot.set_planning_constraints(PlanningConstraints(cones=cones, gates=gates))
            self._shared = (cones, gates)
        return Status.SUCCESS

    def _refresh_static(self) -> None:
        """What the tracks are (target, direction, anchor, cones, gate) and the planner's
        constraints (the tracker's ``planning_constraints``, rounded), recomputed only for a
        track that was made, updated, confirmed, judged or passed since (the tracker changes a
        track only in ``update``, ``prune``, ``clear`` and ``observe_robot``, and its ``n_obs``
        or flags with it: ``update`` only looks again after one of those did something)."""
        tracks = self.tracker.tracks
        key = tuple((id(tr), tr.n_obs, tr.confirmed, tr.legal, tr.passed) for tr in tracks)
        if key == self._tracks_key:
            return
        held, entries = self._entries, {}  # an entry holds its track, so that its id stays its own
        cones: list = []
        gates: list = []
        for tr, track_key in zip(tracks, key):
            entry = held.get(track_key)
            if entry is None:
                gate = tr.gate() if tr.kind == TrackKind.GATE else None
                own = tuple(tr.cones())
                entry = ((tr, tr.target, tr.direction, tr.anchor, own, gate), tuple(_rounded(c) for c in own),
                         None if gate is None else Gate(_rounded(gate.left), _rounded(gate.right)))
            entries[track_key] = entry
            if self.tracker.constrains(tr):
                cones.extend(entry[1])
                if entry[2] is not None:
                    gates.append(entry[2])
        self._tracks_key, self._entries = key, entries
        self._static = [entries[k][0] for k in key]
        self._constraints = (tuple(cones), tuple(gates))

    def _snapshot(self, pose) -> tuple:
        """The TrackedGates from the estimated ``pose`` (``selectable``: the tracker's
        ``targets_ahead``, judged on the cached geometry); the last tuple again when neither the
        tracks nor the robot's position changed."""
        snap_key = (self._tracks_key, None if pose is None else (pose.x, pose.y))
        if snap_key == self._snap_key:
            return self._snap
        out = []
        for tr, target, direction, anchor, cones, gate in self._static:
            if pose is not None:
                distance = math.hypot(target.x - pose.x, target.y - pose.y)
                ahead = selectable(tr, pose, target, direction, anchor)
            else:
                distance, ahead = float("inf"), False
            out.append(TrackedGate(
                track_id=tr.id, kind=tr.kind, point=target, direction=direction,
                confirmed=tr.confirmed, legal=tr.legal, passed=tr.passed, selectable=ahead,
                distance=distance, observations=tr.n_obs, cones=cones, gate=gate))
        out.sort(key=lambda g: g.track_id)
        self._snap_key, self._snap = snap_key, tuple(out)
        return self._snap

"""Simulated navigation server with Nav2 ``NavigateToPose`` semantics (SPEC sections 4-5).

Owns goal life cycles (pending -> active -> succeeded | failed | canceled; a new goal preempts
the running one, which ends CANCELED; results by goal id), global planning with
``planning.plan_path`` on ``planning.build_costmap`` (the map + the known cones and gates,
one-way passages -- gate doors and the sides of single cones, planning.passages -- closed as
seen from the estimated pose) plus the lidar's local obstacles,
replanning at ``replan_hz`` when something changed -- also when a person walking along the
way (head-on or from behind) is heading onto the plan ahead, so that the new plan steps aside
while they are still metres away -- and at once when blocked, a regulated
pure-pursuit follower with rotate-to-heading, Nav2's goal checker (xy tolerance, yaw
ignored) and progress checker (``progress_min_m`` within ``progress_window_s``).

A safety layer (:mod:`mission.sim.nav_safety`) keeps the robot clear of what it senses: each
command is rolled out over a short horizon against the last scan's hits and the known cones (slow down, else stop and
replan around the obstacle), and against tracked *moving* clusters predicted at constant
velocity (wait; when even standing still is unsafe, pick the evasive command with the best
predicted clearance). It uses only the map, the scans, the odometry and the estimated pose:
never the true world.

Frames: plans and goals in the map frame of the *estimated* pose (m, rad); commands in
base_link (m/s, rad/s); all times are sim time (s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from behaviours.robot import GoalState, GoalStatus, PlanningConstraints
from localization.scan import Scan
from mission.sim.kinematics import clamp
from mission.sim.local_obstacles import ClusterTracker, LocalObstacleLayer, ScanView, from_frame, to_frame
from mission.sim.nav_safety import SafetyLayer, Surroundings
from mission.sim.params import BaseParams, NavParams
from mission.sim.world import StaticMap
from planning.costmap import build_costmap
from planning.geometry import Pose2D
from planning.passages import (PassageState, crosses_against, distance_to_passage, one_way_passages,
                               passage_points)
from planning.planner import plan_path
from planning.rules import CONE_BASE_RADIUS_M


@dataclass
class _Goal:
    gid: int
    goal: Pose2D
    sent: float
    status: GoalStatus = GoalStatus.PENDING
    reason: str = ""
    distance_remaining: Optional[float] = None
    progress_xy: tuple = (0.0, 0.0)
    progress_t: float = 0.0
    plan_fail_since: Optional[float] = None


def _length(points: np.ndarray) -> float:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0


class NavigationServer:
    """One robot's navigation stack; the backend calls :meth:`on_scan` and :meth:`command`."""

    def __init__(self, grid, params: NavParams, base: BaseParams, robot_radius: float = 0.17) -> None:
        self.grid = grid
        self.map = StaticMap(grid)   # what the robot knows: the map itself
        self.p = params
        self.base = base
        self.radius = robot_radius
        self.goals: dict[int, _Goal] = {}
        self.active: Optional[_Goal] = None
        self._next_id = 1
        self.constraints = PlanningConstraints()
        self._cversion = 0
        self._cm = None
        self._cm_key = None
        self.tracker = ClusterTracker(self.map, gap=params.cluster_gap, speed_min=params.moving_speed_min)
        self.layer = LocalObstacleLayer(self.map, params.obstacle_range, params.local_decay_s)
        self.view: Optional[ScanView] = None
        self.current_plan: Optional[np.ndarray] = None
        self._plan_s: Optional[np.ndarray] = None
        self._near = 0
        self._plan_key = None
        self._last_plan_t = -math.inf
        self.blocked = False
        self.mode = "idle"            # idle | following | rotating | slowing | blocked | waiting | evading
        self.events: list[dict] = []
        self.plans_made = 0
        self.plan_failures = 0
        self._odom_pose = Pose2D(0.0, 0.0, 0.0)
        self._checked_layer = -1
        self._checked_view: Optional[ScanView] = None
        self._doors_cache = None
        self._passages_cache = None
        self._door_state = PassageState(params.door_margin_m)
        self._cone_xy = np.zeros((0, 2))
        self.safety = SafetyLayer(params, base, robot_radius)
        self._plan_cones = self._cone_xy
        self._plan_counts = (0, 0)
        self._path_blocked = False
        self._walkway: list[tuple[float, np.ndarray]] = []  # (stamp, odom points) of moving tracks

    # -- goals -----------------------------------------------------------------------------
    def navigate_to(self, goal: Pose2D, t: float) -> int:
        if self.active is not None:
            self._finish(self.active, GoalStatus.CANCELED, "preempted", t)
        gid = self._next_id
        self._next_id += 1
        g = _Goal(gid, goal, t)
        self.goals[gid] = g
        self.events.append({"t": t, "type": "goal_sent", "goal_id": gid,
                            "goal": [round(goal.x, 4), round(goal.y, 4), round(goal.yaw, 4)]})
        if not all(math.isfinite(float(v)) for v in (goal.x, goal.y, goal.yaw)):
            self._finish(g, GoalStatus.FAILED, "invalid_goal", t)  # rejected, as Nav2 would
            return gid
        self.active = g
        self.safety.stop_evading()
        return gid

    def cancel(self, gid: int, t: float) -> None:
        g = self.goals.get(gid)
        if g is not None and not g.status.done:
            self._finish(g, GoalStatus.CANCELED, "canceled", t)

    def reject(self, goal: Pose2D, t: float, reason: str = "rejected") -> int:
        """A goal the server does not accept: it fails at once; the running goal goes on."""
        gid = self._next_id
        self._next_id += 1
        g = _Goal(gid, goal, t)
        self.goals[gid] = g
        self.events.append({"t": t, "type": "goal_sent", "goal_id": gid,
                            "goal": [round(goal.x, 4), round(goal.y, 4), round(goal.yaw, 4)]})
        self._finish(g, GoalStatus.FAILED, reason, t)
        return gid

    def abort(self, gid: int, t: float, reason: str = "aborted") -> None:
        """The server gives up on goal ``gid`` (FAILED), if it is still running."""
        g = self.goals.get(gid)
        if g is not None and not g.status.done:
            self._finish(g, GoalStatus.FAILED, reason, t)

    def goal_state(self, gid: int) -> GoalState:
        g = self.goals.get(gid)
        if g is None:
            return GoalState(gid, GoalStatus.UNKNOWN)
        return GoalState(gid, g.status, g.distance_remaining)

    def goal_reason(self, gid: int) -> str:
        g = self.goals.get(gid)
        return "" if g is None else g.reason

    @property
    def busy(self) -> bool:
        """True while a goal is pending or active (cmd_vel from outside is then ignored)."""
        return self.active is not None

    def _finish(self, g: _Goal, status: GoalStatus, reason: str, t: float) -> None:
        g.status = status
        g.reason = reason
        self.events.append({"t": t, "type": "goal_result", "goal_id": g.gid, "status": status.value,
                            "reason": reason})
        if self.active is g:
            self.active = None
            self.current_plan = None
            self._plan_s = None
            self.blocked = False
            self.mode = "idle"

    # -- inputs -------------------------------------------------------------------------------
    def set_constraints(self, c: PlanningConstraints) -> None:
        new = PlanningConstraints(cones=tuple(c.cones), gates=tuple(c.gates))
        if (new.cones, new.gates) != (tuple(self.constraints.cones), tuple(self.constraints.gates)):
            self.constraints = new
            self._cversion += 1
            self._cone_xy = self._known_cone_points()

    def _known_cone_points(self) -> np.ndarray:
        pts = [(c.x, c.y) for c in self.constraints.cones]
        for gt in self.constraints.gates:
            pts.extend([(gt.left.x, gt.left.y), (gt.right.x, gt.right.y)])
        return np.asarray(pts, dtype=float).reshape(-1, 2)

    def clear_local(self) -> None:
        self.layer.clear()
        self._walkway = []

    def on_scan(self, scan: Scan, odom_pose: Pose2D, est_pose: Pose2D) -> None:
        self.view = self.tracker.update(scan, odom_pose, est_pose)
        self.layer.update(scan, est_pose, self.view)
        keep = scan.stamp - self.p.walkway_memory_s
        self._walkway = [(t, pts) for t, pts in self._walkway if t >= keep]
        for tr in self.tracker.tracks:
            if tr.moving(self.p.moving_speed_min):
                self._walkway.append((scan.stamp, tr.points))

    def _walkway_bounded(self, t: float) -> bool:
        """Whether every moving obstacle seen now was seen turning round before: people
        walked (``walkway_min_age_s`` or longer ago) ahead of it along its way. Only then is its
        strip known to end, and a plan around the strip's end does not lead into its way."""
        tracks = [tr for tr in self.tracker.tracks if tr.moving(self.p.moving_speed_min)]
        older = [p for ts, p in self._walkway if ts <= t - self.p.walkway_min_age_s]
        if not tracks or not older:
            return False
        w = np.vstack(older)
        for tr in tracks:
            u = tr.velocity / max(float(np.hypot(*tr.velocity)), 1e-9)
            rel = w - tr.centroid
            along = rel @ u
            lateral = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
            if not np.any((lateral < 0.4) & (along > -0.05)):
                return False
        return True

    def _walkway_points(self, est: Pose2D) -> np.ndarray:
        """Map-frame points where moving obstacles (people) walked in the last
        ``walkway_memory_s``: a person crossing the way walks back and forth there, so plans
        go around that strip where a short detour exists (a person who leaves passing room)."""
        if not self._walkway:
            return np.zeros((0, 2))
        pts = np.vstack([p for _, p in self._walkway])
        return to_frame(est, from_frame(self._odom_pose, pts))

    # -- planning -----------------------------------------------------------------------------
    def _passages(self) -> list:
        """The one-way passages of the known cones and gates (planning.passages), per
        constraints version."""
        if self._passages_cache is None or self._passages_cache[0] != self._cversion:
            c = self.constraints
            self._passages_cache = (self._cversion, one_way_passages(c.cones, c.gates, self.grid))
        return self._passages_cache[1]

    def _doors(self, xy) -> tuple:
        """Which one-way passages (gate doors, halves of single cones' cuts) are closed now: a
        passage closes once the robot is more than ``door_margin_m`` beyond its line on the
        exit side, and opens again only once the robot is that far back on the entry side
        (hysteresis: a passage never closes on the robot while it passes through)."""
        passages = self._passages()
        if not passages:
            return ()
        ck = (self._cversion, round(xy[0], 2), round(xy[1], 2))
        if self._doors_cache is not None and self._doors_cache[0] == ck:
            return self._doors_cache[1]
        out = tuple(self._door_state.update(passages, xy))
        self._doors_cache = (ck, out)
        return out

    def _costmap_key(self, xy) -> tuple:
        """What the global costmap depends on: the constraints and which one-way doors are
        closed; cheap, computed every step."""
        return (self._cversion, self._doors(xy))

    def _global_costmap(self, xy):
        key = self._costmap_key(xy)
        if key != self._cm_key:
            self._cm = self._rules_costmap(key[1])
            self._cm_key = key
        return self._cm, key

    def _rules_costmap(self, closed) -> object:
        """The map's costmap with the known cones and gates, and the passages ``closed``
        (one flag per :meth:`_passages` entry) as obstacles."""
        cm = build_costmap(self.grid, self.constraints.cones, list(self.constraints.gates), robot_xy=None)
        if any(closed):
            cm = cm.with_obstacle_points(passage_points(self._passages(), closed, 0.25 * self.map.res))
        return cm

    def local_costmap(self, xy):
        """The planner's costmap now: global (map + rules) plus the local obstacle cells."""
        cm, _ = self._global_costmap(xy)
        if self.layer.cells.size:
            cm = cm.with_obstacle_points(self.layer.points())
        return cm

    def _replan(self, g: _Goal, est: Pose2D, t: float) -> bool:
        xy = (est.x, est.y)
        cm, key = self._global_costmap(xy)
        if self.layer.cells.size:
            cm = cm.with_obstacle_points(self.layer.points())
        self._last_plan_t = t
        self._plan_key = (key, self.layer.version)
        self._plan_cones = self._cone_xy.copy()
        self._plan_counts = (len(self.constraints.cones), len(self.constraints.gates))
        goal_xy = (g.goal.x, g.goal.y)
        plan, cm = self._legal_plan(cm, xy, goal_xy, key[1])
        walkway = self._walkway_points(est) if self._walkway_bounded(t) else np.zeros((0, 2))
        swept = self._moving_swept_points(est)
        if walkway.shape[0]:
            # a person walking back and forth: keep off the whole strip, where they walked and
            # where they head now (a crossing person too: never around the end they walk to)
            swept = np.vstack([swept, walkway, self._moving_swept_points(est, crossing=True)])
        if plan is not None and swept.shape[0]:
            # re-route around where moving obstacles are heading, if that costs little
            alt = self._plan(cm.with_obstacle_points(swept), xy, goal_xy)
            if alt is not None and _length(alt.points) <= _length(plan.points) + self.p.moving_detour_max_m:
                plan = alt
        if plan is None or len(plan.points) == 0:
            self.plan_failures += 1
            return False
        pts = np.array(plan.points, dtype=float).reshape(-1, 2)
        if len(pts) == 1:
            pts = np.vstack([pts, pts])
        self.current_plan = pts
        seg = np.hypot(*np.diff(pts, axis=0).T)
        self._plan_s = np.concatenate([[0.0], np.cumsum(seg)])
        self._near = 0
        self.blocked = False
        self._path_blocked = False
        self.plans_made += 1
        return True

    def _legal_plan(self, cm, xy, goal_xy, closed: tuple):
        """(plan, costmap it was made on): a plan that crosses no one-way door against its
        direction, or (None, cm). Which side of a door the robot is on is judged by the
        door's line, which says little far from the door: in a loop of corridors a door may be
        open although the way to it comes round to its exit side, or closed although the robot
        can come round to its entry side. So a plan that crosses an open door against its
        direction is made again with that door closed; and when there is no plan, the doors the
        line closed farther than ``far_door_m`` from the robot are opened (once), under the
        same check."""
        passages = self._passages()
        plan = self._plan(cm, xy, goal_xy)
        if not passages or (plan is not None and not self._crossed_against(plan, passages, closed)):
            return plan, cm
        state, opened_far = list(closed), False
        for _ in range(len(passages) + 2):
            if plan is None:
                far = [i for i, (p, shut) in enumerate(zip(passages, closed))
                       if shut and distance_to_passage(p, xy[0], xy[1]) > self.p.far_door_m]
                if opened_far or not far:
                    return None, cm
                opened_far = True
                for i in far:
                    state[i] = False
            else:
                against = self._crossed_against(plan, passages, state)
                if not against:
                    return plan, cm
                for i in against:
                    state[i] = True
            cm = self._rules_costmap(state)
            if self.layer.cells.size:
                cm = cm.with_obstacle_points(self.layer.points())
            plan = self._plan(cm, xy, goal_xy)
        return None, cm

    @staticmethod
    def _crossed_against(plan, passages, closed) -> list:
        """Indices of the open passages that ``plan`` crosses against their direction."""
        pts = np.asarray(plan.points, dtype=float).reshape(-1, 2)
        return [i for i, p in enumerate(passages) if not closed[i] and crosses_against(p, pts)]

    def _constraints_matter(self, cm_key: tuple, near: int) -> bool:
        """Whether new constraints call for a new plan: other cones or gates, a one-way door
        that changed, a cone moved more than ``cone_replan_m`` since the plan, or a cone near
        the path ahead that moved more than a few centimetres."""
        old_key = self._plan_key[0]
        if cm_key[1] != old_key[1] or self._plan_counts != (len(self.constraints.cones), len(self.constraints.gates)):
            return True
        if self._cone_xy.shape != self._plan_cones.shape:
            return True
        if self._cone_xy.shape[0] == 0:
            return False
        moved = np.hypot(*(self._cone_xy - self._plan_cones).T)
        if float(moved.max()) > self.p.cone_replan_m:
            return True
        s = self._plan_s
        end = int(np.searchsorted(s, s[near] + self.p.blocked_check_m))
        ahead = self.current_plan[near:end + 1]
        d2 = (ahead[:, None, 0] - self._cone_xy[None, :, 0]) ** 2 + (ahead[:, None, 1] - self._cone_xy[None, :, 1]) ** 2
        lim = self.radius + CONE_BASE_RADIUS_M + 0.25
        close = d2.min(axis=0) < lim * lim
        return bool(np.any(close & (moved > 0.03)))

    def _local_blocks_path(self, near: int) -> bool:
        """Whether a local obstacle cell lies on the plan's next ``lookahead_check_m``."""
        if self.layer.cells.size == 0 or self.current_plan is None:
            return False
        s = self._plan_s
        end = int(np.searchsorted(s, s[near] + self.p.blocked_check_m))
        ahead = self.current_plan[near:end + 1]
        pts = self.layer.points()
        d2 = (ahead[:, None, 0] - pts[None, :, 0]) ** 2 + (ahead[:, None, 1] - pts[None, :, 1]) ** 2
        lim = self.radius + 0.71 * self.map.res + self.p.safety_margin
        return bool(d2.min() < lim * lim)

    def _moving_blocks_path(self, near: int, est: Pose2D) -> bool:
        """Whether a person walking along the way (head-on or from behind) is heading onto
        the plan's next ``blocked_check_m``: their sweep over ``moving_predict_s`` comes within
        the robot's radius and the safety margin of it."""
        if self.current_plan is None:
            return False
        swept = self._moving_swept_points(est)
        if swept.shape[0] == 0:
            return False
        s = self._plan_s
        end = int(np.searchsorted(s, s[near] + self.p.blocked_check_m))
        ahead = self.current_plan[near:end + 1]
        d2 = (ahead[:, None, 0] - swept[None, :, 0]) ** 2 + (ahead[:, None, 1] - swept[None, :, 1]) ** 2
        lim = self.radius + self.p.safety_margin
        return bool(d2.min() < lim * lim)

    def _plan(self, cm, xy, goal_xy):
        try:
            return plan_path(cm, xy, goal_xy, tolerance=self.p.plan_tolerance, use_astar=self.p.use_astar)
        except ValueError:  # non-finite input: no plan (counted by the caller)
            return None

    def _moving_swept_points(self, est: Pose2D, crossing: bool = False) -> np.ndarray:
        """Map-frame points where tracked moving obstacles that travel ALONG the way (head-on
        or from behind) will be over the next ``moving_predict_s``: their last hits shifted
        along their velocity. Obstacles that cross the way are left to the wait rule: a
        crossing obstacle turns around out of sight, and a plan around its sweep would lead
        into where it comes from."""
        tracks = [tr for tr in self.tracker.tracks if tr.moving(self.p.moving_speed_min)]
        if not tracks or self.view is None:
            return np.zeros((0, 2))
        c, s = math.cos(self._odom_pose.yaw), math.sin(self._odom_pose.yaw)
        ce, se = math.cos(est.yaw), math.sin(est.yaw)
        taus = np.arange(0.0, self.p.moving_predict_s + 1e-9, 0.5)
        chunks = []
        for tr in tracks:
            # velocity and centroid in the map frame (through base_link)
            vb = (c * tr.velocity[0] + s * tr.velocity[1], -s * tr.velocity[0] + c * tr.velocity[1])
            vm = np.array([ce * vb[0] - se * vb[1], se * vb[0] + ce * vb[1]])
            cm = to_frame(est, from_frame(self._odom_pose, tr.centroid[None, :]))[0]
            way = self._way_direction(cm, est)
            speed = float(np.hypot(*vm))
            if speed <= 0.0 or (not crossing and abs(float(vm @ way)) / speed < self.p.along_cos_min):
                continue
            pts = to_frame(est, from_frame(self._odom_pose, tr.points))
            chunks.extend(pts + vm * tau for tau in taus)
        return np.vstack(chunks) if chunks else np.zeros((0, 2))

    def _way_direction(self, xy: np.ndarray, est: Pose2D) -> np.ndarray:
        """Unit direction of the current plan near ``xy`` (map frame), else the robot's heading."""
        pts = self.current_plan
        if pts is not None and len(pts) >= 2:
            k = int(np.argmin(np.hypot(pts[:, 0] - xy[0], pts[:, 1] - xy[1])))
            a, b = pts[max(k - 3, 0)], pts[min(k + 3, len(pts) - 1)]
            d = b - a
            n = float(np.hypot(*d))
            if n > 1e-6:
                return d / n
        return np.array([math.cos(est.yaw), math.sin(est.yaw)])

    def _nearest(self, est: Pose2D) -> tuple[int, float]:
        pts = self.current_plan
        lo = self._near
        hi = min(len(pts), lo + 60)
        d = np.hypot(pts[lo:hi, 0] - est.x, pts[lo:hi, 1] - est.y)
        k = int(np.argmin(d))
        self._near = lo + k
        return self._near, float(d[k])

    # -- the controller ------------------------------------------------------------------------
    def command(self, t: float, est: Pose2D, odom_pose: Pose2D, v_now: float,
                w_now: float = 0.0) -> Optional[tuple[float, float]]:
        """Velocity command for this step, or None when no goal is active. ``v_now``, ``w_now``:
        the base's velocities (the wheel encoders')."""
        g = self.active
        if g is None:
            return None
        self._odom_pose = odom_pose
        if g.status is GoalStatus.PENDING:
            g.status = GoalStatus.ACTIVE
            g.progress_xy, g.progress_t = (est.x, est.y), t
            if not self._replan(g, est, t):
                self._finish(g, GoalStatus.FAILED, "no_path", t)
                return (0.0, 0.0)
        dist_goal = math.hypot(g.goal.x - est.x, g.goal.y - est.y)
        if dist_goal <= self.p.xy_goal_tolerance:
            g.distance_remaining = dist_goal
            self._finish(g, GoalStatus.SUCCEEDED, "goal_reached", t)
            return (0.0, 0.0)
        # progress checker
        if math.hypot(est.x - g.progress_xy[0], est.y - g.progress_xy[1]) >= self.p.progress_min_m:
            g.progress_xy, g.progress_t = (est.x, est.y), t
        elif t - g.progress_t > self.p.progress_window_s:
            self._finish(g, GoalStatus.FAILED, "no_progress", t)
            return (0.0, 0.0)
        # replanning: at most replan_hz, and only when something changed that matters
        near, off = self._nearest(est)
        cm_key = self._costmap_key((est.x, est.y))
        if self.layer.version != self._checked_layer:
            self._checked_layer = self.layer.version
            self._path_blocked = self._path_blocked or self._local_blocks_path(near)
        if self.view is not self._checked_view:
            self._checked_view = self.view
            self._path_blocked = self._path_blocked or self._moving_blocks_path(near, est)
        since = t - self._last_plan_t
        period = 1.0 / self.p.replan_hz
        if cm_key != self._plan_key[0] and not self._constraints_matter(cm_key, near):
            self._plan_key = (cm_key, self._plan_key[1])  # small shifts away from the path: keep it
        need = cm_key != self._plan_key[0] or off > 0.5 or self._path_blocked
        stale = self.layer.version != self._plan_key[1] and since >= self.p.local_replan_s
        if (self.blocked and since >= 0.5) or ((need or stale) and since >= period):
            if self._replan(g, est, t):
                g.plan_fail_since = None
                near, off = self._nearest(est)
            else:
                g.plan_fail_since = t if g.plan_fail_since is None else g.plan_fail_since
                if t - g.plan_fail_since >= self.p.replan_fail_s:
                    self._finish(g, GoalStatus.FAILED, "no_path", t)
                    return (0.0, 0.0)
        s = self._plan_s
        g.distance_remaining = off + float(s[-1] - s[near])
        v, w = self._pure_pursuit(est, near, v_now, g)
        older = [p for ts, p in self._walkway if ts <= t - self.p.walkway_min_age_s]
        walkway = np.vstack(older) if older else None
        return self._safe(Surroundings(t, self.view, est, odom_pose, self._cone_xy, v_now, w_now, walkway), v, w)

    def footprint_free(self, t: float, est: Pose2D, odom_pose: Pose2D, xy_base: np.ndarray,
                       margin: float) -> bool:
        """The manoeuvres' collision check (see :meth:`SafetyLayer.footprint_free`)."""
        surroundings = Surroundings(t, self.view, est, odom_pose, self._cone_xy, 0.0, 0.0)
        return self.safety.footprint_free(surroundings, xy_base, margin)

    def _safe(self, surroundings: Surroundings, v: float, w: float) -> tuple[float, float]:
        """The safety layer's verdict on the follower's command, its mode and blocked flag applied."""
        safe = self.safety.check(surroundings, v, w)
        if safe.mode is not None:
            self.mode = safe.mode
        if safe.blocked:
            self.blocked = True
        return float(safe.v), float(safe.w)

    def _pure_pursuit(self, est: Pose2D, near: int, v_now: float, g: _Goal) -> tuple[float, float]:
        p = self.p
        pts, s = self.current_plan, self._plan_s
        look = clamp(abs(v_now) * p.lookahead_time, p.lookahead_min, p.lookahead_max)
        target_s = s[near] + look
        k = int(np.searchsorted(s, target_s))
        remaining = float(s[-1] - s[near])
        if k >= len(pts) - 1:
            tx, ty = pts[-1]
        else:
            tx, ty = pts[k]
        c, sn = math.cos(est.yaw), math.sin(est.yaw)
        dx, dy = tx - est.x, ty - est.y
        lx, ly = c * dx + sn * dy, -sn * dx + c * dy
        alpha = math.atan2(ly, lx)
        max_v, max_w = self.base.max_v, self.base.max_w
        if abs(alpha) > p.rotate_to_heading_angle:
            self.mode = "rotating"
            w = math.copysign(min(max_w, max(0.4, p.rotate_gain * abs(alpha))), alpha)
            return 0.0, w
        d2 = lx * lx + ly * ly
        curv = 2.0 * ly / d2 if d2 > 1e-9 else 0.0
        v = max_v
        if abs(curv) > 1e-9 and 1.0 / abs(curv) < p.min_curvature_radius:
            v *= (1.0 / abs(curv)) / p.min_curvature_radius
        dist_end = min(remaining, math.hypot(g.goal.x - est.x, g.goal.y - est.y))
        if dist_end < p.approach_dist:
            v = min(v, max(max_v * dist_end / p.approach_dist, p.min_approach_v))
        clear = self.safety.nearest_clearance(self.view, self._odom_pose, est, self._cone_xy)
        if clear < p.slow_near_obstacle_m:
            v = min(v, max(max_v * clear / p.slow_near_obstacle_m, p.min_v_near_obstacle))
        w = v * curv
        if abs(w) > max_w:
            v *= max_w / abs(w)
            w = math.copysign(max_w, w)
        self.mode = "following"
        return v, w

"""The navigation server's safety layer: keeps each velocity command clear of what the robot senses.

A command is rolled out over ``safety_horizon_s`` under the base's acceleration limits against
the last scan's static hits and the known cones (slow down to 1/2 or 1/4, else stop: the
server replans around the obstacle), and over ``evade_horizon_s`` against the tracked
*moving* clusters predicted at constant velocity (wait; when even standing still is unsafe,
commit for ``evade_commit_s`` to the evasive command with the best predicted clearance).
It uses only the scans, the odometry, the estimated pose and the known cones: never the
true world.

Frames: obstacle points and rollouts in base_link of now (m); scan hits come in the odom
frame, cones in the map frame of the estimated pose; velocities m/s, rad/s; times sim time (s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np

from mission.sim.local_obstacles import ScanView, from_frame
from mission.sim.params import BaseParams, NavParams
from planning.geometry import Pose2D
from planning.rules import CONE_BASE_RADIUS_M


class Surroundings(NamedTuple):
    """What the safety layer sees at sim time ``t``: the last scan's view (or None), the
    estimated pose (map) and the odometry pose (odom), the known cones (N, 2) in the map
    frame and the base's velocities now (m/s, rad/s)."""

    t: float
    view: Optional[ScanView]
    est: Pose2D
    odom_pose: Pose2D
    cone_xy: np.ndarray
    v_now: float
    w_now: float
    walkway: Optional[np.ndarray] = None  # (K, 2) odom-frame points where people walked on earlier passes


@dataclass(frozen=True)
class SafeCommand:
    """The command to send (m/s, rad/s); ``mode`` the server's new mode (None: keep the
    follower's), ``blocked``: ask the server to replan soon."""

    v: float
    w: float
    mode: Optional[str] = None
    blocked: bool = False


class SafetyLayer:
    """Rollout checks of velocity commands against sensed static and moving obstacles."""

    def __init__(self, params: NavParams, base: BaseParams, radius: float) -> None:
        self.p = params
        self.base = base
        self.radius = radius
        self._near_scan: Optional[ScanView] = None
        self._near_dist = math.inf
        self._evade_cmd = (0.0, 0.0)
        self._evade_until = -math.inf

    def stop_evading(self) -> None:
        """Forget a running evasive move (a new goal)."""
        self._evade_until = -math.inf

    def nearest_clearance(self, view: Optional[ScanView], odom_pose: Pose2D, est: Pose2D,
                          cone_xy: np.ndarray) -> float:
        """Gap (m) between the robot disc and the nearest sensed hit or known cone."""
        best = math.inf
        if view is not None and view.points_odom.shape[0]:
            # nearest hit at scan time, less the distance driven since (odom frame)
            if self._near_scan is not view:
                d = np.hypot(view.points_odom[:, 0] - view.odom_pose.x, view.points_odom[:, 1] - view.odom_pose.y)
                self._near_scan, self._near_dist = view, float(d.min())
            op = odom_pose
            best = self._near_dist - math.hypot(op.x - view.odom_pose.x, op.y - view.odom_pose.y) - self.radius
        if cone_xy.shape[0]:
            d = np.hypot(cone_xy[:, 0] - est.x, cone_xy[:, 1] - est.y)
            best = min(best, float(d.min()) - CONE_BASE_RADIUS_M - self.radius)
        return best

    def obstacles(self, s: Surroundings, reach: float, reach_moving: float):
        """Static points (base frame) within ``reach`` with their radii, moving points
        within ``reach_moving`` and their velocities (base frame)."""
        empty = np.zeros((0, 2))
        s_pts, s_rad, m_pts, m_vel = empty, np.zeros(0), empty, empty
        odom_pose = s.odom_pose
        if s.view is not None and s.view.points_odom.shape[0]:
            v = s.view
            po = v.points_odom
            d2 = (po[:, 0] - odom_pose.x) ** 2 + (po[:, 1] - odom_pose.y) ** 2
            stat = (d2 <= reach * reach) & ~v.moving_mask
            s_pts = from_frame(odom_pose, po[stat])
            s_rad = np.zeros(s_pts.shape[0])
            mov = v.moving_mask & (d2 <= reach_moving * reach_moving)
            if mov.any():
                c, sn = math.cos(odom_pose.yaw), math.sin(odom_pose.yaw)
                vel = v.moving_velocity[mov]
                vb = np.stack([c * vel[:, 0] + sn * vel[:, 1], -sn * vel[:, 0] + c * vel[:, 1]], axis=1)
                now_odom = v.points_odom[mov] + vel * (s.t - v.stamp)
                m_pts = from_frame(odom_pose, now_odom)
                m_vel = vb
        if s.cone_xy.shape[0]:
            cb = from_frame(s.est, s.cone_xy)
            near = np.hypot(cb[:, 0], cb[:, 1]) <= reach + CONE_BASE_RADIUS_M
            s_pts = np.vstack([s_pts, cb[near]])
            s_rad = np.concatenate([s_rad, np.full(int(near.sum()), CONE_BASE_RADIUS_M)])
        return s_pts, s_rad, m_pts, m_vel, self._reach(s, m_pts, m_vel)

    def _reach(self, s: Surroundings, m_pts: np.ndarray, m_vel: np.ndarray) -> np.ndarray:
        """Per moving point: how far (m) it is predicted to go on along its velocity. A person
        seen walking back and forth turns where they turned before: where people walked on an
        earlier pass (``walkway``: points at least ``walkway_min_age_s`` old) reaches ahead of
        the point along its way, the prediction ends ``0.05`` m beyond the farthest such
        point; where nobody walked ahead before, it does not end (inf)."""
        out = np.full(m_pts.shape[0], np.inf)
        if s.walkway is None or s.walkway.shape[0] == 0 or m_pts.shape[0] == 0:
            return out
        w = from_frame(s.odom_pose, s.walkway)
        speed = np.hypot(m_vel[:, 0], m_vel[:, 1])
        for i in np.nonzero(speed > 1e-6)[0]:
            u = m_vel[i] / speed[i]
            rel = w - m_pts[i]
            along = rel @ u
            lateral = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
            ahead = along[(lateral < 0.4) & (along > -0.05)]
            if ahead.size:
                out[i] = max(float(ahead.max()), 0.0) + 0.05
        return out

    @staticmethod
    def passes_cone_backing(cmd_v: float, travel_s: float, cone_base: np.ndarray) -> bool:
        """Would backing at ``cmd_v`` (< 0) for ``travel_s`` pass a known cone (base-frame
        points, behind the robot within the 1.5 m pass range, SPEC 1)? Backing past a cone is
        a pass like any other: evasive back-ups keep short of them."""
        if cmd_v >= 0.0 or cone_base.shape[0] == 0:
            return False
        travel = abs(cmd_v) * travel_s + 0.15
        behind = -cone_base[:, 0]
        return bool(np.any((behind > -0.15) & (behind < travel) & (np.abs(cone_base[:, 1]) < 1.6)))

    def footprint_free(self, s: Surroundings, xy_base: np.ndarray, margin: float) -> bool:
        """Whether the robot disc at the base-frame positions ``xy_base`` (K, 2) keeps ``margin``
        (m) from every sensed hit (moving obstacles where they are now) and known cone: the
        collision check of the behavior server's manoeuvres."""
        xy = np.asarray(xy_base, dtype=float).reshape(-1, 2)
        if xy.shape[0] == 0:
            return True
        reach = float(np.hypot(xy[:, 0], xy[:, 1]).max()) + self.radius + margin + 0.1
        s_pts, s_rad, m_pts, _, _ = self.obstacles(s, reach, reach)
        pts = np.vstack([s_pts, m_pts])
        if pts.shape[0] == 0:
            return True
        rad = np.concatenate([s_rad, np.zeros(m_pts.shape[0])])
        d = np.hypot(xy[:, None, 0] - pts[None, :, 0], xy[:, None, 1] - pts[None, :, 1]) - rad[None, :]
        return bool(d.min() - self.radius >= margin)

    def rollout(self, v: float, w: float, ts: np.ndarray, v0: float = None, w0: float = None) -> np.ndarray:
        """Robot positions (base frame of now), (K, 2), at times ``ts`` (0, dt, 2 dt, ...)
        commanding (v, w) from the velocities (v0, w0) under the acceleration limits."""
        if v0 is None:
            v0, w0 = v, w
        dt = float(ts[1] - ts[0]) if ts.shape[0] > 1 else 0.1
        a, al = self.base.max_acc * dt, self.base.max_alpha * dt
        k1 = np.arange(1, ts.shape[0], dtype=np.float64)  # velocity over step k: ramped k+1 times
        lv, lw = a * k1, al * k1
        vk = v0 + np.minimum(np.maximum(v - v0, -lv), lv)  # np.clip's values, without its overhead
        wk = w0 + np.minimum(np.maximum(w - w0, -lw), lw)
        out = np.zeros((ts.shape[0], 2))
        th = np.cumsum(wk * dt) - wk * dt
        out[1:, 0] = np.cumsum(vk * np.cos(th)) * dt
        out[1:, 1] = np.cumsum(vk * np.sin(th)) * dt
        return out

    def clearances(self, v, w, ts, s_pts, s_rad, m_pts, m_vel, m_reach=None, v0=None, w0=None):
        """Per time: gap to static things and to predicted moving things (m; inf if none);
        ``m_reach``: how far each moving point goes on (m, see :meth:`_reach`)."""
        xy = self.rollout(v, w, ts, v0, w0)
        if s_pts.shape[0]:
            d = np.hypot(xy[:, 0:1] - s_pts[None, :, 0], xy[:, 1:2] - s_pts[None, :, 1]) - s_rad[None, :]
            ds = d.min(axis=1) - self.radius
        else:
            ds = np.full(ts.shape, np.inf)
        if m_pts.shape[0]:
            tt = ts[:, None] * np.ones((1, m_pts.shape[0]))
            if m_reach is not None:
                speed = np.maximum(np.hypot(m_vel[:, 0], m_vel[:, 1]), 1e-9)
                tt = np.minimum(tt, (m_reach / speed)[None, :])
            px = m_pts[None, :, 0] + m_vel[None, :, 0] * tt
            py = m_pts[None, :, 1] + m_vel[None, :, 1] * tt
            dm = np.hypot(xy[:, 0:1] - px, xy[:, 1:2] - py).min(axis=1) - self.radius
        else:
            dm = np.full(ts.shape, np.inf)
        return ds, dm

    def check(self, s: Surroundings, v: float, w: float) -> SafeCommand:
        """The follower's command ``(v, w)`` made safe (see module doc)."""
        p = self.p
        if s.view is None:
            return SafeCommand(v, w)
        h, he = p.safety_horizon_s, p.evade_horizon_s
        reach = max(abs(v), abs(s.v_now)) * h + self.radius + p.safety_margin + 0.05
        reach_m = self.base.max_v * he + self.radius + 1.5
        obs = self.obstacles(s, reach, reach_m)
        if obs[0].shape[0] == 0 and obs[2].shape[0] == 0:
            return SafeCommand(v, w)
        ts = np.arange(0.0, h + 1e-9, 0.1)
        d0s, _ = self.clearances(0.0, 0.0, ts[:1], *obs)
        now_static = float(d0s[0])
        v0, w0 = s.v_now, s.w_now

        def static_ok(ds) -> bool:
            worst = float(ds.min())
            return worst >= p.safety_margin or worst >= now_static - 1e-4

        # still carrying out an evasive move?
        if self._evade_until > s.t:
            cv, cw = self._evade_cmd
            ds, dm = self.clearances(cv, cw, ts, *obs, v0, w0)
            if static_ok(ds):
                return SafeCommand(cv, cw, "evading")
        mode, blocked = None, False
        cmd = None
        for f in (1.0, 0.5, 0.25):
            ds, _ = self.clearances(v * f, w * f, ts, *obs, v0, w0)
            if static_ok(ds):
                cmd = (v * f, w * f)
                break
        if cmd is None:
            # blocked by something static in the way: stand (turning in place is always free)
            blocked, mode = True, "blocked"
            cmd = (0.0, 0.0)
        elif cmd[0] != v:
            mode = "slowing"
        if obs[2].shape[0] == 0:
            return SafeCommand(cmd[0], cmd[1], mode, blocked)
        return self._mind_moving(s, cmd, mode, blocked, obs, static_ok)

    def _mind_moving(self, s: Surroundings, cmd, mode, blocked, obs, static_ok) -> SafeCommand:
        """Moving obstacles: the command held for the longer horizon must keep clear of them;
        else wait, else evade."""
        p = self.p
        he = p.evade_horizon_s
        max_v, max_w = self.base.max_v, self.base.max_w
        te = np.arange(0.0, he + 1e-9, 0.1)
        v0, w0 = s.v_now, s.w_now
        _, dm = self.clearances(cmd[0], cmd[1], te, *obs, v0, w0)
        if float(dm.min()) >= p.moving_margin:
            return SafeCommand(cmd[0], cmd[1], mode, blocked)
        # replan soon: maybe around where the obstacle is going
        _, dm_stop = self.clearances(0.0, 0.0, te, *obs, v0, w0)
        if float(dm_stop.min()) >= p.moving_margin:
            return SafeCommand(0.0, 0.0, "waiting", True)
        # even standing is unsafe: the evasive command with the best predicted clearance
        best, best_score = (0.0, 0.0), -math.inf
        obs = self.obstacles(s, max_v * he + self.radius + 0.1, self.base.max_v * he + self.radius + 1.5)
        cones = from_frame(s.est, s.cone_xy) if s.cone_xy.shape[0] else np.zeros((0, 2))
        for cv in (0.0, -0.5 * max_v, 0.5 * max_v, -max_v, max_v):
            if self.passes_cone_backing(cv, p.evade_commit_s * 2.0, cones):
                continue  # backs away only where that passes no cone
            for cw in (0.0, -0.5 * max_w, 0.5 * max_w, -max_w, max_w):
                ds, dm = self.clearances(cv, cw, te, *obs, v0, w0)
                if not static_ok(ds):
                    continue
                score = min(float(dm.min()) - p.moving_margin, float(ds.min()) - p.safety_margin + 0.3)
                if score > best_score + 1e-6:
                    best, best_score = (cv, cw), score
        self._evade_cmd = best
        self._evade_until = s.t + p.evade_commit_s
        return SafeCommand(best[0], best[1], "evading", True)

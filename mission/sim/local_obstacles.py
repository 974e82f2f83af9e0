"""What the navigation server knows of obstacles that are not on the map, from the lidar alone.

Owns two pieces of the simulated Nav2 stack:

* :class:`ClusterTracker` groups scan hits that the map does not explain into clusters
  (consecutive beams closer than a gap) and tracks their centroids from scan to scan in the
  **odom** frame (smooth, never jumps with a relocalization), giving each a velocity; a
  small cluster that keeps moving is a *moving obstacle*.
* :class:`LocalObstacleLayer` keeps the cells of the other (static) unexplained hits within
  ``obstacle_range`` in the **map** frame, like Nav2's obstacle layer: marked when hit,
  cleared when a later beam passes through them (raytrace clearing), forgotten after
  ``decay_s`` unseen, emptied by ``clear()``.

Neither reads the true world: only scans, the odometry and the estimated pose.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from localization.scan import Scan
from mission.sim.world import StaticMap
from planning.geometry import Pose2D


def to_frame(pose: Pose2D, pts_base: np.ndarray) -> np.ndarray:
    """Points (N,2) in base_link -> the pose's parent frame."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    x = pose.x + c * pts_base[:, 0] - s * pts_base[:, 1]
    y = pose.y + s * pts_base[:, 0] + c * pts_base[:, 1]
    return _columns(x, y)


def from_frame(pose: Pose2D, pts: np.ndarray) -> np.ndarray:
    """Points (N,2) in the pose's parent frame -> base_link."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx, dy = pts[:, 0] - pose.x, pts[:, 1] - pose.y
    return _columns(c * dx + s * dy, -s * dx + c * dy)


def _columns(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``np.stack([x, y], axis=1)`` (the same array, dtype included) for 1-D x, y of one
    length, filled by column: np.stack costs several microseconds a call in Python."""
    out = np.empty((x.shape[0], 2), dtype=np.result_type(x, y))
    out[:, 0] = x
    out[:, 1] = y
    return out


@dataclass
class Track:
    """A tracked cluster (odom frame): centroid (m), velocity (m/s), points of the last scan."""

    tid: int
    centroid: np.ndarray
    velocity: np.ndarray
    points: np.ndarray
    stamp: float
    age: int = 1
    moving_scans: int = 0
    extent: float = 0.0

    def moving(self, speed_min: float) -> bool:
        return self.moving_scans >= 2 and float(np.hypot(*self.velocity)) >= speed_min


@dataclass
class ScanView:
    """One scan split for the navigation server (odom frame points)."""

    stamp: float
    odom_pose: Pose2D
    points_odom: np.ndarray                 # all valid hits
    moving_mask: np.ndarray                 # hits that belong to moving tracks
    moving_velocity: np.ndarray             # (N,2) velocity of each hit (0 for static)
    unexplained_mask: np.ndarray            # hits the map does not explain


class ClusterTracker:
    """Clusters of unexplained scan hits, tracked in the odom frame."""

    def __init__(self, map_geometry: StaticMap, gap: float = 0.15, explained_m: float = 0.25,
                 track_range: float = 4.0, max_extent: float = 1.0, speed_min: float = 0.08,
                 gate_m: float = 0.45) -> None:
        self.map = map_geometry
        self.gap = gap
        self.explained_m = explained_m
        self.track_range = track_range
        self.max_extent = max_extent
        self.speed_min = speed_min
        self.gate_m = gate_m
        self.tracks: list[Track] = []
        self._next_id = 1

    def reset(self) -> None:
        self.tracks = []

    def update(self, scan: Scan, odom_pose: Pose2D, est_pose: Pose2D,
               explained_m: Optional[float] = None) -> ScanView:
        ok = scan.valid()
        beam = np.nonzero(ok)[0]
        a = scan.angles[ok]
        r = scan.ranges[ok]
        base = scan.points_base()  # the same valid beams, in order
        odom = to_frame(odom_pose, base)
        in_map = to_frame(est_pose, base)
        thr = self.explained_m if explained_m is None else explained_m
        unexplained = self.map.distance_hint(in_map[:, 0], in_map[:, 1], outside=0.0) > thr
        n = base.shape[0]
        moving_mask = np.zeros(n, dtype=bool)
        vel = np.zeros((n, 2))
        cand = np.nonzero(unexplained & (r <= self.track_range))[0]
        clusters: list[np.ndarray] = []
        if cand.size:
            pts = odom[cand]
            jump = np.hypot(*np.diff(pts, axis=0).T) > np.maximum(self.gap, 2.5 * r[cand][1:] * scan.angle_increment)
            jump |= np.diff(beam[cand]) > 1
            starts = np.concatenate([[0], np.nonzero(jump)[0] + 1])
            ends = np.concatenate([starts[1:], [cand.size]])
            clusters = [cand[s:e] for s, e in zip(starts, ends)]
            # wrap around between the last and the first beam
            nb = scan.ranges.shape[0]
            if len(clusters) > 1:
                first, last = clusters[0], clusters[-1]
                if beam[first[0]] == 0 and beam[last[-1]] == nb - 1 and \
                        math.hypot(*(odom[first[0]] - odom[last[-1]])) <= self.gap:
                    clusters = [np.concatenate([last, first])] + clusters[1:-1]
        new_tracks: list[Track] = []
        used = set()
        for members in clusters:
            if members.size < 2:
                continue
            pts = odom[members]
            extent = float(np.hypot(*(pts.max(axis=0) - pts.min(axis=0))))
            if extent > self.max_extent:
                continue
            c = pts.mean(axis=0)
            best, best_d = None, self.gate_m
            for k, tr in enumerate(self.tracks):
                if k in used:
                    continue
                pred = tr.centroid + tr.velocity * (scan.stamp - tr.stamp)
                d = float(np.hypot(*(c - pred)))
                if d < best_d:
                    best, best_d = k, d
            if best is None:
                tr = Track(self._next_id, c, np.zeros(2), pts, scan.stamp, extent=extent)
                self._next_id += 1
            else:
                used.add(best)
                old = self.tracks[best]
                dt = max(scan.stamp - old.stamp, 1e-3)
                v_new = (c - old.centroid) / dt
                v = 0.5 * old.velocity + 0.5 * v_new
                fast = float(np.hypot(*v)) >= self.speed_min
                tr = Track(old.tid, c, v, pts, scan.stamp, old.age + 1,
                           old.moving_scans + 1 if fast else 0, extent)
            new_tracks.append(tr)
            if tr.moving(self.speed_min):
                moving_mask[members] = True
                vel[members] = tr.velocity
        self.tracks = new_tracks
        return ScanView(scan.stamp, odom_pose, odom, moving_mask, vel, unexplained)


class LocalObstacleLayer:
    """Cells (map frame) of static obstacles seen by the lidar and not on the map."""

    def __init__(self, map_geometry: StaticMap, obstacle_range: float = 2.5, decay_s: float = 3.0) -> None:
        self.map = map_geometry
        self.obstacle_range = obstacle_range
        self.decay_s = decay_s
        self.cells = np.zeros(0, dtype=np.int64)      # flat cell index iy * width + ix
        self.seen = np.zeros(0)
        self.version = 0

    def clear(self) -> None:
        if self.cells.size:
            self.version += 1
        self.cells = np.zeros(0, dtype=np.int64)
        self.seen = np.zeros(0)

    def points(self) -> np.ndarray:
        """Cell centres (N,2), map frame."""
        w = self.map.width
        iy, ix = np.divmod(self.cells, w)
        res = self.map.res
        return np.stack([self.map.x0 + (ix + 0.5) * res, self.map.y0 + (iy + 0.5) * res], axis=1)

    def update(self, scan: Scan, est_pose: Pose2D, view: ScanView) -> None:
        m = self.map
        before = self.cells
        # raytrace clearing and decay of what is stored
        if self.cells.size:
            pts = self.points()
            rel = pts - np.array([est_pose.x, est_pose.y])
            dist = np.hypot(rel[:, 0], rel[:, 1])
            bearing = np.arctan2(rel[:, 1], rel[:, 0]) - est_pose.yaw
            k = np.round((bearing - scan.angle_min) / scan.angle_increment).astype(np.int64) % scan.ranges.shape[0]
            rng = scan.ranges[k]
            passed = np.isfinite(rng) & (rng > dist + 0.15)
            passed |= ~np.isfinite(rng) & (dist < scan.range_max * 0.5)  # no return: open space
            keep = ~passed & (self.seen >= scan.stamp - self.decay_s)
            self.cells, self.seen = self.cells[keep], self.seen[keep]
        # marking
        sel = view.unexplained_mask & ~view.moving_mask
        if sel.any():
            base = from_frame(view.odom_pose, view.points_odom[sel])
            near = np.hypot(base[:, 0], base[:, 1]) <= self.obstacle_range
            if near.any():
                pts = to_frame(est_pose, base[near])
                ix, iy = m.cell(pts[:, 0], pts[:, 1])
                inb = (ix >= 0) & (ix < m.width) & (iy >= 0) & (iy < m.height)
                new = np.unique(iy[inb] * m.width + ix[inb])
            if near.any() and new.size:
                cells = np.concatenate([self.cells, new])
                seen = np.concatenate([self.seen, np.full(new.size, scan.stamp)])
                # keep one entry per cell, the newest
                order = np.lexsort((-seen, cells))
                cells, seen = cells[order], seen[order]
                first = np.concatenate([[True], cells[1:] != cells[:-1]])
                self.cells, self.seen = cells[first], seen[first]
        if before.shape != self.cells.shape or not np.array_equal(np.sort(before), np.sort(self.cells)):
            self.version += 1

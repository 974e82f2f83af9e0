"""Geometric OAK-D camera and the perception path that turns its frames into gate observations.

Owns :class:`GeometricCamera`: at ``rate_hz`` of sim time it takes a frame from the TRUE
camera pose (base pose + mount, ``mount_z`` above the floor, looking along base +x). A cone
(0.15 m base, 0.18 m tall) is seen when its projected box lies inside the image, its centre
is ``min_range``-``max_range`` from the camera and the line of sight is not blocked by a wall
or an obstacle (obstacles are taller than the camera; cones do not hide each other). Each
seen cone becomes a ``perception.detection.Detection``: the bounding box of the projected
cone (base circle and apex) with Gaussian pixel noise, its colour, and ``depth_m``, the
depth (along the optical axis) of the cone's surface at the box centre plus noise; a seen
cone is missed with probability ``dropout``.

The frame then goes through the robot's own perception pipeline,
``perception.manager.PerceptionManager.process_detections`` (its waypoint stage:
``compute_gates`` and ``gate_to_map`` with the ESTIMATED pose at the image stamp, and its
drop-when-busy rule on sim time: busy for ``processing_s`` after taking a frame), and the
observations come out ``latency_s`` after the stamp (sim time). Frames that arrive while the
pipeline is busy are dropped before any detection work is done.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from mission.sim.params import CameraSimParams
from mission.sim.world import World
from perception.camera import CameraModel
from perception.detection import Detection
from perception.observation import ConeObservation, GateObservation
from planning.geometry import Pose2D

from perception.manager import PerceptionManager, PerceptionResult

_N_RIM = 16
_RIM = np.stack([np.cos(np.linspace(0, 2 * math.pi, _N_RIM, endpoint=False)),
                 np.sin(np.linspace(0, 2 * math.pi, _N_RIM, endpoint=False))], axis=1)


@dataclass
class CameraStats:
    frames: int = 0
    processed: int = 0
    dropped_busy: int = 0
    detections: int = 0
    observations: int = 0
    errors: int = 0


class GeometricCamera:
    """Frames on sim time -> detections -> gate observations after the latency."""

    def __init__(self, params: CameraSimParams, model: Optional[CameraModel] = None,
                 rng: Optional[np.random.Generator] = None) -> None:
        self.p = params
        self.model = model or CameraModel()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.pipeline = PerceptionManager(camera=self.model, processing_time_s=float(params.processing_s))
        self.pending: list[tuple[float, GateObservation]] = []
        self.pending_cones: list[tuple[float, ConeObservation]] = []
        self.stats = CameraStats()
        self.last_detections: list[Detection] = []
        m = self.model
        self._half_fov = math.atan2(max(m.cx, m.width - m.cx), m.fx) + 0.1
        #: mission.sim.faults.FaultInjector (or None): corrupts each frame's detections
        self.fault_hook = None

    # -- geometry -------------------------------------------------------------------------
    def camera_pose(self, base: Pose2D) -> Pose2D:
        m = self.model
        p = base.transform_point(m.mount_x, m.mount_y)
        return Pose2D(p.x, p.y, base.yaw)

    def project_cone(self, X: float, Y: float) -> tuple[float, float, float, float]:
        """Pixel box (x1, y1, x2, y2) of a cone whose centre is at camera-frame (X, Y) on the floor."""
        m = self.model
        rb = self.p.cone_base_radius
        xs = np.append(X + rb * _RIM[:, 0], X)
        ys = np.append(Y + rb * _RIM[:, 1], Y)
        zs = np.append(np.full(_N_RIM, -m.mount_z), self.p.cone_height - m.mount_z)
        u, v = m.project(xs, ys, zs)
        return float(u.min()), float(v.min()), float(u.max()), float(v.max())

    def visible_cones(self, world: World, true_base: Pose2D) -> list[tuple[int, float, float]]:
        """(cone index, X, Y) of the cones in view, unoccluded (camera frame, m)."""
        if world.cone_xy.size == 0:
            return []
        p, m = self.p, self.model
        cam = self.camera_pose(true_base)
        c, s = math.cos(cam.yaw), math.sin(cam.yaw)
        dx = world.cone_xy[:, 0] - cam.x
        dy = world.cone_xy[:, 1] - cam.y
        X = c * dx + s * dy
        Y = -s * dx + c * dy
        dist = np.hypot(dx, dy)
        cand = np.nonzero((X > 0.05) & (dist >= p.min_range) & (dist <= p.max_range)
                          & (np.abs(np.arctan2(Y, X)) <= self._half_fov))[0]
        out = []
        for k in cand:
            x1, y1, x2, y2 = self.project_cone(float(X[k]), float(Y[k]))
            if x1 < 0.0 or y1 < 0.0 or x2 > m.width or y2 > m.height:
                continue
            if not world.line_of_sight(cam.x, cam.y, float(world.cone_xy[k, 0]), float(world.cone_xy[k, 1]),
                                       stop_short=p.cone_base_radius + 0.01):
                continue
            out.append((int(k), float(X[k]), float(Y[k])))
        return out

    def detect(self, world: World, true_base: Pose2D) -> list[Detection]:
        """One frame's detections (noisy boxes, colour, depth) from the true pose."""
        p = self.p
        dets = []
        for k, X, Y in self.visible_cones(world, true_base):
            if p.dropout > 0.0 and self.rng.random() < p.dropout:
                continue
            box = np.array(self.project_cone(X, Y))
            if p.box_noise_px > 0.0:
                box = box + self.rng.standard_normal(4) * p.box_noise_px
            x1, x2 = sorted((float(box[0]), float(box[2])))
            y1, y2 = sorted((float(box[1]), float(box[3])))
            dist = math.hypot(X, Y)
            r_mid = 0.5 * p.cone_base_radius  # the cone's radius at the box centre's height
            depth = (dist - r_mid) * X / dist
            sigma = p.depth_sigma_m + p.depth_sigma_per_m2 * depth * depth
            depth += self.rng.standard_normal() * sigma
            dets.append(Detection((x1, y1, x2, y2), world.cones[k].colour, 1.0, float(depth)))
        return dets

    # -- pipeline on sim time ---------------------------------------------------------------
    def frame(self, world: World, true_base: Pose2D, est_base: Optional[Pose2D], t: float) -> None:
        """A frame arrives at sim time ``t``; ``est_base``: the estimated pose at that stamp."""
        self.stats.frames += 1
        pipe = self.pipeline
        if pipe.busy(t):
            pipe.offer(t)  # counted as dropped by the pipeline
            self.stats.dropped_busy += 1
            return
        dets = self.detect(world, true_base)
        if self.fault_hook is not None:
            dets = self.fault_hook.camera_detections(dets, t, self)
        self.last_detections = dets
        self.stats.detections += len(dets)
        result = pipe.process_detections(dets, stamp=t, now=t, base_pose=est_base)
        if result is None:
            self.stats.errors += 1
            return
        self.stats.processed += 1
        self.queue(result, t)

    def queue(self, result: PerceptionResult, t: float) -> None:
        """Hold a frame's gate and rule-free cone observations until its latency has passed."""
        obs = list(result.observations)
        if self.p.gates_per_frame > 0:
            obs = obs[: self.p.gates_per_frame]
        ready = max(t + self.p.latency_s, result.ready_at)
        for o in obs:
            self.pending.append((ready, o))
        for c in result.obstacles:
            self.pending_cones.append((ready, c))

    def ready_cones(self, t: float) -> list[ConeObservation]:
        """Rule-free (green) cone observations whose latency has passed by sim time ``t``."""
        out, self.pending_cones = _take_due(self.pending_cones, t)
        return out

    def ready(self, t: float) -> list[GateObservation]:
        """Observations whose latency has passed by sim time ``t``, oldest first."""
        out, self.pending = _take_due(self.pending, t)
        self.stats.observations += len(out)
        return out


def _take_due(pending: list, t: float) -> tuple[list, list]:
    """(the items of ``pending`` ((ready time, item) pairs) due by sim time ``t``, oldest first;
    the pairs still waiting) -- the same list object back when nothing is due."""
    if not pending:
        return [], pending
    due = [o for r, o in pending if r <= t + 1e-9]
    if not due:
        return [], pending
    return due, [(r, o) for r, o in pending if r > t + 1e-9]

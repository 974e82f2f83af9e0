"""Rendered OAK-D camera: images of the sim world through the robot's own perception pipeline.

Owns :class:`RenderedCamera` (``cone-mission sim --camera rendered``), a drop-in for
:class:`mission.sim.camera.GeometricCamera` with the same ``frame(world, true_base,
est_base, t)`` / ``ready(t)`` interface and ``stats``. At ``rate_hz`` of sim time a frame
arrives; the pipeline (``perception.manager.PerceptionManager``, the same code as on the
robot: detector -> colour -> depth -> gates) decides first whether it is busy. Only a frame
it accepts is rendered (:func:`mission.sim.render.render_rgbd`: 400 x 400 BGR and the
aligned 1280 x 720 uint16 mm depth, from the TRUE pose of ``base_link``, obstacles where
they are at ``t``), then processed with the ESTIMATED pose of ``base_link`` at the image
stamp ``t``; its gate observations come out at ``max(t + latency_s, t + processing_s)``.

Timing is a model on sim time, never the wall clock: the pipeline is busy for
``CameraSimParams.processing_s`` (0.12 s, inside the seed's measured 150-800 ms delays)
after each accepted frame, so at 10 fps every other frame is dropped. Measured stage times
go to the manager's statistics only. All image noise comes from the Generator handed in
(the backend spawns one for the camera alone): same seed => same images => same run.

Never stops the mission on bad data: a frame the renderer cannot draw is counted
(``stats.render_errors``) and skipped before the pipeline sees it; a frame that makes a
stage raise (detector, colour, waypoint) is counted by the manager and in ``stats.errors``.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Optional

import numpy as np

from mission.sim.camera import CameraStats, GeometricCamera
from mission.sim.params import CameraSimParams
from mission.sim.render import DEFAULT_RENDER_PARAMS, RenderParams, render_rgbd
from mission.sim.world import World
from perception.camera import CameraModel
from perception.detectors.base import Detector
from perception.manager import PerceptionManager
from planning.geometry import Pose2D

LOG = logging.getLogger("mission.sim.rendered_camera")


@dataclass
class RenderedCameraStats(CameraStats):
    """CameraStats plus: frames rendered, frames the renderer failed on."""

    rendered: int = 0
    render_errors: int = 0


class RenderedCamera(GeometricCamera):
    """Frames on sim time -> render (lazily) -> perception.manager -> gate observations."""

    def __init__(self, params: CameraSimParams, grid, model: Optional[CameraModel] = None,
                 rng: Optional[np.random.Generator] = None, render_params: Optional[RenderParams] = None,
                 detector: Optional[Detector] = None, colour: str = "auto") -> None:
        """``grid``: the map (walls = occupied cells, planning.maps.OccupancyGrid);
        ``detector``: the pipeline's detector (default ``make_detector()``: DEFAULT_DETECTOR);
        ``colour``: the manager's colour mode."""
        super().__init__(params, model, rng)
        self.grid = grid
        self.render_params = render_params or DEFAULT_RENDER_PARAMS
        self.pipeline = PerceptionManager(detector=detector, camera=self.model, colour=colour,
                                          processing_time_s=float(params.processing_s))
        self.stats = RenderedCameraStats()
        self.last_frame: Optional[tuple[np.ndarray, np.ndarray]] = None

    @staticmethod
    def obstacles_now(world: World) -> list[tuple[str, tuple[float, ...]]]:
        """The world's obstacles where they are now, as render_rgbd's ``(kind, params)`` list."""
        out = [("box", tuple(float(v) for v in b)) for b in world.boxes]
        out += [("circle", tuple(float(v) for v in c)) for c in world.circles]
        return out

    def render(self, world: World, true_base: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        """One (bgr uint8 (H, W, 3), depth uint16 mm (DH, DW)) frame from the TRUE base pose."""
        return render_rgbd(self.grid, world.cones, self.obstacles_now(world), true_base, self.model,
                           self.rng, self.render_params)

    def frame(self, world: World, true_base: Pose2D, est_base: Optional[Pose2D], t: float) -> None:
        """A frame arrives at sim time ``t``; ``est_base``: the estimated pose at that stamp."""
        self.stats.frames += 1
        pipe = self.pipeline
        if pipe.busy(t):
            pipe.offer(t)  # counted as dropped by the pipeline; never rendered
            self.stats.dropped_busy += 1
            return
        try:
            bgr, depth = self.render(world, true_base)
        except Exception as err:   # noqa: BLE001 - a frame the renderer cannot draw is skipped
            self.stats.render_errors += 1
            if self.stats.render_errors <= 3 or self.stats.render_errors % 100 == 0:
                LOG.warning("rendered camera: frame at t=%.2f s skipped (%s: %s)", t, type(err).__name__, err)
            return
        self.stats.rendered += 1
        if self.fault_hook is not None:
            frame = self.fault_hook.camera_images(bgr, depth, t)
            if frame is None:
                return
            bgr, depth = frame
        self.last_frame = (bgr, depth)
        result = pipe.process(bgr, depth, stamp=t, now=t, base_pose=est_base)
        if result is None:
            self.stats.errors += 1
            return
        self.stats.processed += 1
        self.last_detections = list(result.detections)
        self.stats.detections += len(result.detections)
        self.queue(result, t)


__all__ = ["RenderedCamera", "RenderedCameraStats"]

"""Fault injection in the simulator: the scenario's ``faults:`` (mission/faults.py) made real.

:class:`FaultInjector` sits between the simulated robot's parts and what they deliver, and
the backend (mission/sim/backend.py) asks it at a few named points:

- camera frames (:meth:`camera_detections` for the geometric camera, :meth:`camera_images`
  for the rendered one): a dropped frame loses every detection; a depth hole (a rectangle
  of NaN depth) takes the depth of the cones inside it; a false detection adds a phantom
  cone off the route (well to the side of the line of sight; geometric camera only);
- navigation goals (:meth:`reject_goal`, :meth:`schedule_abort`, :meth:`aborts_due`);
- service calls (:meth:`call_times_out`: a clear-costmap call that never answers;
  :meth:`call_fails`: a relocalization call answering with a failure);
- the lidar (:meth:`scan_lost`: outages of ``lidar_outage_s``, so that the lost fraction is
  ``lidar_dropout``; localization and the local costmap get no scan then);
- the pose estimate (:meth:`pose`): ``pose_late_s`` old, or none at all during outages.

Every draw comes from the injector's own Generator, spawned from the run's seed, and only
for faults that are switched on: a scenario without faults runs as if this did not exist.
``counts`` tells how often each fault struck (the run's summary shows it as ``faults``).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from typing import Any, Optional

import numpy as np

from mission.faults import Faults
from perception.detection import Detection

PHANTOM_COLOURS = ("red", "orange", "yellow", "blue")
ABORT_AFTER_S = (2.0, 10.0)  # an aborted goal ends this long after it was accepted (uniform)


class _Outages:
    """On/off outages of fixed length whose long-run share of the time is ``fraction``."""

    def __init__(self, fraction: float, length_s: float):
        self.fraction = float(fraction)
        self.length_s = float(length_s)
        self.until = -math.inf
        self.last_t: Optional[float] = None
        self.starts = 0  # outages begun so far

    def active(self, t: float, rng: np.random.Generator) -> bool:
        """Whether an outage covers sim time ``t`` (draws once per new ``t``)."""
        if self.fraction <= 0.0:
            return False
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        self.last_t = t
        if t < self.until - 1e-9:
            return True
        if self.fraction >= 1.0:
            self.until = math.inf
            self.starts += 1
            return True
        # starts per second so that on / (on + off) = fraction for outages of length_s
        rate = self.fraction / (self.length_s * (1.0 - self.fraction))
        if dt > 0.0 and rng.random() < 1.0 - math.exp(-rate * dt):
            self.until = t + self.length_s
            self.starts += 1
            return True
        return False


class FaultInjector:
    """The faults of one run (see module doc); inert when ``faults.any`` is false."""

    def __init__(self, faults: Optional[Faults], rng: np.random.Generator):
        self.f = faults or Faults()
        self._active = self.f.any          # Faults is frozen: decided once
        self.rng = rng
        self.counts: dict[str, int] = {}
        self._lidar = _Outages(self.f.lidar_dropout, self.f.lidar_outage_s)
        self._pose_out = _Outages(self.f.pose_missing, self.f.pose_outage_s)
        self._poses: deque = deque()
        self._aborts: dict[int, float] = {}
        self.events: list[dict] = []

    @property
    def active(self) -> bool:
        """Whether anything is injected at all (``Faults.any``)."""
        return self._active

    def _hit(self, name: str, t: float, **info: Any) -> None:
        self.counts[name] = self.counts.get(name, 0) + 1
        self.events.append({"t": round(float(t), 4), "type": "fault", "fault": name, **info})

    def _chance(self, p: float) -> bool:
        return p > 0.0 and (p >= 1.0 or self.rng.random() < p)

    # ------------------------------------------------------------------------ camera
    def camera_detections(self, dets: list[Detection], t: float, camera: Any) -> list[Detection]:
        """One geometric frame's detections after drop-out, depth holes and phantoms."""
        f = self.f
        if self._chance(f.detector_dropout):
            self._hit("detector_dropout", t, lost=len(dets))
            return []
        if self._chance(f.depth_holes):
            x0, y0, x1, y1 = self._hole(camera.model.width, camera.model.height)
            holed = []
            for d in dets:
                u, v = (d.bbox[0] + d.bbox[2]) / 2.0, (d.bbox[1] + d.bbox[3]) / 2.0
                inside = x0 <= u <= x1 and y0 <= v <= y1
                holed.append(replace(d, depth_m=float("nan")) if inside else d)
            self._hit("depth_holes", t, cones_hit=sum(1 for a, b in zip(dets, holed) if a is not b))
            dets = holed
        if self._chance(f.false_detections):
            phantom = self._phantom(camera)
            if phantom is not None:
                self._hit("false_detections", t, colour=phantom.colour)
                dets = [*dets, phantom]
        return dets

    def camera_images(self, bgr: np.ndarray, depth: np.ndarray, t: float):
        """One rendered frame: None when it is dropped, else (bgr, depth) with a depth hole
        (0 = no depth in the uint16 image) when one strikes."""
        f = self.f
        if self._chance(f.detector_dropout):
            self._hit("detector_dropout", t)
            return None
        if self._chance(f.depth_holes):
            h, w = depth.shape[:2]
            x0, y0, x1, y1 = (int(round(v)) for v in self._hole(w, h))
            depth = depth.copy()
            depth[y0:y1, x0:x1] = 0
            self._hit("depth_holes", t)
        return bgr, depth

    def _hole(self, width: int, height: int) -> tuple[float, float, float, float]:
        """A rectangle of 20-50 % of the image's width and height (pixels)."""
        w = width * self.rng.uniform(0.2, 0.5)
        h = height * self.rng.uniform(0.2, 0.5)
        x0 = self.rng.uniform(0.0, width - w)
        y0 = self.rng.uniform(0.0, height - h)
        return x0, y0, x0 + w, y0 + h

    def _phantom(self, camera: Any) -> Optional[Detection]:
        """A cone that is not there, 2.5-6 m ahead and at least 1 m to the side of the line of
        sight (off the route), with a box and depth as the camera would measure them."""
        m = camera.model
        half_fov = math.atan2(m.cx, m.fx)
        for _ in range(8):
            X = self.rng.uniform(2.5, 6.0)
            reach = X * math.tan(half_fov) * 0.85
            if reach <= 1.0:
                continue
            Y = self.rng.uniform(1.0, reach) * (1.0 if self.rng.random() < 0.5 else -1.0)
            x1, y1, x2, y2 = camera.project_cone(X, Y)
            if x1 < 0.0 or y1 < 0.0 or x2 > m.width or y2 > m.height:
                continue
            colour = PHANTOM_COLOURS[int(self.rng.integers(len(PHANTOM_COLOURS)))]
            return Detection((x1, y1, x2, y2), colour, 1.0, float(X))
        return None

    # ------------------------------------------------------------------------ navigation
    def reject_goal(self, t: float) -> bool:
        """Whether the navigation server rejects the goal sent now."""
        if self._chance(self.f.nav_goal_rejected):
            self._hit("nav_goal_rejected", t)
            return True
        return False

    def schedule_abort(self, goal_id: int, t: float) -> None:
        """An accepted goal: maybe abort it ``ABORT_AFTER_S`` later."""
        if self._chance(self.f.nav_goal_aborted):
            self._aborts[goal_id] = t + float(self.rng.uniform(*ABORT_AFTER_S))

    def aborts_due(self, t: float) -> list[int]:
        """Goals to abort now (each once)."""
        due = [gid for gid, at in self._aborts.items() if at <= t + 1e-9]
        for gid in due:
            del self._aborts[gid]
            self._hit("nav_goal_aborted", t, goal_id=gid)
        return due

    # ------------------------------------------------------------------------ services
    def call_times_out(self, name: str, t: float) -> bool:
        """Whether this call of service ``name`` never answers (clear_costmap)."""
        if name == "clear_costmap" and self._chance(self.f.clear_costmap_timeout):
            self._hit("clear_costmap_timeout", t)
            return True
        return False

    def call_fails(self, name: str, t: float) -> bool:
        """Whether this call of service ``name`` answers with a failure (relocalization)."""
        if name == "relocalization" and self._chance(self.f.relocalization_fails):
            self._hit("relocalization_fails", t)
            return True
        return False

    # ------------------------------------------------------------------------ sensors
    def scan_lost(self, t: float) -> bool:
        """Whether the scan taken at ``t`` is lost (a lidar outage)."""
        if self._lidar.active(t, self.rng):
            self.counts["lidar_dropout"] = self.counts.get("lidar_dropout", 0) + 1
            return True
        return False

    def pose(self, t: float, estimate: Any) -> Any:
        """The pose estimate the robot gets at ``t``: late by ``pose_late_s``, None in an outage."""
        f = self.f
        if f.pose_late_s > 0.0:
            if not self._poses or self._poses[-1][0] < t:
                self._poses.append((t, estimate))
            while len(self._poses) > 1 and self._poses[1][0] <= t - f.pose_late_s + 1e-9:
                self._poses.popleft()
            first_t, first = self._poses[0]
            estimate = first if first_t <= t - f.pose_late_s + 1e-9 else None
        if f.pose_missing > 0.0 and self._pose_out.active(t, self.rng):
            if self._pose_out.starts > self.counts.get("pose_missing", 0):
                self._hit("pose_missing", t, for_s=f.pose_outage_s)
            return None
        return estimate

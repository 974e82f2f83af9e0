"""The perception pipeline of one camera: frame -> detect -> colour -> gates, with the
seed manager's drop-when-busy rule (report 3.3) and the acquisition node's statistics.

Time comes from the caller: every call passes ``now`` (s) on the backend clock (sim time in
the simulator, the ROS clock on the robot). "Busy" is a function of that clock: after a
frame started at ``now`` the pipeline stays busy until ``now + processing time``, where the
processing time is a model (``processing_time_s``: a number of seconds, or a callable of the
measured stage times; or ``"measured"``, the measured seconds themselves, for a backend whose
clock is wall time). A frame offered while busy is dropped and counted. A threaded backend
may split the call: ``offer(now)`` (False = dropped) then ``run(...)`` in its worker; the
pipeline is busy from the offer until ``run`` returns and the modelled time has passed.
A camera that already knows its boxes (the simulator's geometric camera: boxes, colours and
``depth_m``) calls ``process_detections``: same busy rule, waypoint stage and statistics.

Never raises on bad data: a frame of the wrong shape or encoding, an empty frame, a bad
stamp, or an exception inside a stage is counted, logged (rate-limited) and skipped.
Stage timings use ``time.perf_counter`` for statistics only; no decision reads them unless
``processing_time_s="measured"`` was asked for.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np

from perception.camera import CameraModel
from perception.colour import classify_colour, seed_colour
from perception.detection import UNKNOWN, Detection
from perception.detectors import make_detector
from perception.detectors.base import Detector
from perception.observation import ConeObservation, GateObservation
from perception.waypoint import (DEFAULT_PARAMS, CameraGate, WaypointParams, compute_gates, cone_to_map, gate_to_map,
                                 obstacle_cones)
from planning.geometry import Pose2D
from planning.rules import DEFAULT_SIDES, Side

LOG = logging.getLogger("perception.manager")

COLOUR_MODES = ("auto", "robust", "seed", "detector")
STAGES = ("detect", "colour", "waypoint", "total")

ProcessingTime = Union[float, str, Callable[[Dict[str, float]], float]]


@dataclass
class StageStats:
    """Count, mean, min and max of a delay (s)."""

    count: int = 0
    total: float = 0.0
    min: float = math.inf
    max: float = 0.0

    def add(self, value: float) -> None:
        self.count += 1
        self.total += value
        self.min = min(self.min, value)
        self.max = max(self.max, value)

    @property
    def mean(self) -> float:
        return self.total / self.count if self.count else 0.0

    def as_dict(self) -> Dict[str, float]:
        return {"count": self.count, "mean_s": self.mean,
                "min_s": self.min if self.count else 0.0, "max_s": self.max}


@dataclass
class PerceptionResult:
    """What one processed frame produced.

    stamp: the image's backend time (s); started: ``now`` when processing began;
    ready_at: when the modelled processing ends (deliver the result then);
    observations: the gates in the map frame, when a base pose was given;
    obstacles: the cones with no side rule (green) in the map frame, likewise;
    timings: measured seconds per stage (statistics only).
    """

    stamp: float
    started: float
    ready_at: float
    detections: List[Detection]
    gates: List[CameraGate]
    observations: List[GateObservation] = field(default_factory=list)
    timings: Dict[str, float] = field(default_factory=dict)
    obstacles: List[ConeObservation] = field(default_factory=list)


def apply_colour(bgr: np.ndarray, dets: List[Detection], mode: str = "auto") -> List[Detection]:
    """Colour the detections: "auto" classifies only those the detector left "unknown",
    "robust" reclassifies all with ``classify_colour``, "seed" with ``seed_colour``,
    "detector" keeps the detector's colours."""
    if mode not in COLOUR_MODES:
        raise ValueError(f"colour mode must be one of {COLOUR_MODES}, got {mode!r}")
    if mode == "detector" or not dets:
        return list(dets)
    if mode == "seed":
        return [d.with_colour(seed_colour(bgr, d.bbox)) for d in dets]
    if mode == "auto" and all(d.colour != UNKNOWN for d in dets):
        return list(dets)
    # each box converts only its own region to HSV: cheaper than the whole frame for a few boxes
    return [d.with_colour(classify_colour(bgr, d.bbox)) if (mode == "robust" or d.colour == UNKNOWN)
            else d for d in dets]


class BadFrame(Exception):
    """Internal: a frame that cannot be processed (reason in args[0])."""


class PerceptionManager:
    """One camera's pipeline. See the module docstring for the clock and busy rules."""

    def __init__(self, detector: Optional[Detector] = None, camera: Optional[CameraModel] = None,
                 params: WaypointParams = DEFAULT_PARAMS, sides: Mapping[str, Side] = DEFAULT_SIDES,
                 colour: str = "auto", processing_time_s: ProcessingTime = 0.0,
                 check_rgb_size: bool = True, logger: Optional[logging.Logger] = None,
                 log_every: int = 100):
        if colour not in COLOUR_MODES:
            raise ValueError(f"colour must be one of {COLOUR_MODES}, got {colour!r}")
        if isinstance(processing_time_s, str) and processing_time_s != "measured":
            raise ValueError("processing_time_s must be seconds, a callable or 'measured'")
        self.detector = detector if detector is not None else make_detector()   # DEFAULT_DETECTOR
        self.camera = camera if camera is not None else CameraModel()
        self.params, self.sides, self.colour_mode = params, sides, colour
        self.processing_time_s = processing_time_s
        self.check_rgb_size = check_rgb_size
        self.log = logger or LOG
        self.log_every = max(1, int(log_every))
        self._lock = threading.Lock()
        self._busy_until = -math.inf
        self._in_progress = False
        self.reset_stats()

    # -- statistics ---------------------------------------------------------------------------
    def reset_stats(self) -> None:
        self.frames_in = 0
        self.frames_processed = 0
        self.frames_dropped = 0
        self.errors = 0
        self.bad_frames = 0
        self.error_reasons: Counter = Counter()
        self.stage_stats: Dict[str, StageStats] = {s: StageStats() for s in STAGES}
        self.latency = StageStats()       # now - stamp at the start of processing (backend clock)
        self.modelled = StageStats()      # modelled processing time (backend clock)

    def stats(self) -> Dict[str, object]:
        """Counters and per-stage delay statistics (seconds)."""
        return {
            "frames_in": self.frames_in, "frames_processed": self.frames_processed,
            "frames_dropped": self.frames_dropped, "errors": self.errors, "bad_frames": self.bad_frames,
            "error_reasons": dict(self.error_reasons),
            "stages": {k: v.as_dict() for k, v in self.stage_stats.items()},
            "latency": self.latency.as_dict(), "modelled_processing": self.modelled.as_dict(),
        }

    def summary(self) -> str:
        """A few lines like the seed acquisition node's statistics."""
        lines = [f"frames in {self.frames_in}, processed {self.frames_processed}, "
                 f"dropped (busy) {self.frames_dropped}, errors {self.errors} (bad frames {self.bad_frames})"]
        for name, st in list(self.stage_stats.items()) + [("latency", self.latency)]:
            if st.count:
                lines.append(f"  {name:9s} mean {1e3 * st.mean:8.2f} ms  min {1e3 * st.min:8.2f} ms  "
                             f"max {1e3 * st.max:8.2f} ms  (n={st.count})")
        return "\n".join(lines)

    # -- busy ---------------------------------------------------------------------------------
    def busy(self, now: float) -> bool:
        """Whether a frame arriving at ``now`` would be dropped."""
        with self._lock:
            return self._in_progress or now < self._busy_until

    def offer(self, now: float) -> bool:
        """A frame arrives at ``now``: True = accepted (call ``run`` next), False = dropped."""
        with self._lock:
            self.frames_in += 1
            if self._in_progress or now < self._busy_until:
                self.frames_dropped += 1
                return False
            self._in_progress = True
            return True

    def process(self, rgb: np.ndarray, depth: Optional[np.ndarray], stamp: float, now: float,
                base_pose: Optional[Pose2D] = None) -> Optional[PerceptionResult]:
        """Offer and run one frame; None when it was dropped or could not be processed."""
        if not self.offer(now):
            return None
        return self.run(rgb, depth, stamp, now, base_pose)

    def process_detections(self, detections: Sequence[Detection], stamp: float, now: float,
                           base_pose: Optional[Pose2D] = None,
                           depth: Optional[np.ndarray] = None) -> Optional[PerceptionResult]:
        """Offer and run a frame whose detections are already known (the simulator's geometric
        camera: boxes with colour and ``depth_m``): the same busy rule, waypoint stage and
        statistics as ``process``, without the detect and colour stages."""
        if not self.offer(now):
            return None
        return self.run(None, depth, stamp, now, base_pose, detections=detections)

    # -- the work -------------------------------------------------------------------------------
    def run(self, rgb: Optional[np.ndarray], depth: Optional[np.ndarray], stamp: float, now: float,
            base_pose: Optional[Pose2D] = None,
            detections: Optional[Sequence[Detection]] = None) -> Optional[PerceptionResult]:
        """Process an accepted frame (after ``offer``). Never raises on bad data. With
        ``detections`` the detect and colour stages are skipped (``rgb`` may be None)."""
        timings: Dict[str, float] = {}
        result: Optional[PerceptionResult] = None
        try:
            if detections is None:
                self._check_frame(rgb, depth, stamp, now)
            else:
                self._check_detections(detections, depth, stamp, now)
            t0 = time.perf_counter()
            if detections is None:
                dets = list(self.detector.detect(rgb))
                t1 = time.perf_counter()
                dets = self._colour(rgb, dets)
            else:
                dets = list(detections)
                t1 = time.perf_counter()
            t2 = time.perf_counter()
            gates = compute_gates(dets, self.camera, depth, self.params, self.sides)
            obs = ([gate_to_map(g, base_pose, self.camera, stamp) for g in gates]
                   if base_pose is not None else [])
            free = ([cone_to_map(c, base_pose, self.camera, stamp)
                     for c in obstacle_cones(dets, self.camera, depth, self.params, self.sides)]
                    if base_pose is not None else [])
            t3 = time.perf_counter()
            timings = {"detect": t1 - t0, "colour": t2 - t1, "waypoint": t3 - t2, "total": t3 - t0}
            busy_for = self._modelled_time(timings)
            result = PerceptionResult(float(stamp), float(now), float(now) + busy_for, dets, gates, obs, timings,
                                      free)
        except BadFrame as err:
            self._count_error("bad_frame", str(err), bad=True)
        except Exception as err:   # noqa: BLE001 - a stage must never stop the pipeline
            self._count_error(type(err).__name__, str(err), exc=True)
        with self._lock:
            self._in_progress = False
            if result is not None:
                self._busy_until = result.ready_at
                self.frames_processed += 1
                for k, v in timings.items():
                    self.stage_stats[k].add(v)
                self.latency.add(max(0.0, float(now) - float(stamp)))
                self.modelled.add(result.ready_at - result.started)
        return result

    def _modelled_time(self, timings: Dict[str, float]) -> float:
        model = self.processing_time_s
        if model == "measured":
            value = timings["total"]
        elif callable(model):
            value = float(model(timings))
        else:
            value = float(model)
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"processing time model gave {value!r}")
        return value

    def _colour(self, rgb: np.ndarray, dets: List[Detection]) -> List[Detection]:
        return apply_colour(rgb, dets, self.colour_mode)

    def _check_detections(self, detections, depth, stamp, now) -> None:
        for d in detections:
            if not isinstance(d, Detection):
                raise BadFrame(f"detection is {type(d).__name__}, not a Detection")
            if len(d.bbox) != 4 or not all(math.isfinite(float(c)) for c in d.bbox):
                raise BadFrame(f"detection box {d.bbox!r} is not 4 finite numbers")
        if depth is not None:
            self._check_depth(depth)
        self._check_stamp(stamp, now)

    def _check_frame(self, rgb, depth, stamp, now) -> None:
        if not isinstance(rgb, np.ndarray):
            raise BadFrame(f"rgb is {type(rgb).__name__}, not an image array")
        if rgb.size == 0:
            raise BadFrame("rgb is empty")
        if rgb.dtype != np.uint8:
            raise BadFrame(f"rgb encoding {rgb.dtype}, expected uint8 bgr8")
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise BadFrame(f"rgb shape {rgb.shape}, expected (H, W, 3)")
        cam = self.camera
        if self.check_rgb_size and rgb.shape[:2] != (cam.height, cam.width):
            raise BadFrame(f"rgb size {rgb.shape[1]}x{rgb.shape[0]}, camera model is {cam.width}x{cam.height}")
        if depth is not None:
            self._check_depth(depth)
        self._check_stamp(stamp, now)

    def _check_depth(self, depth) -> None:
        cam = self.camera
        if not isinstance(depth, np.ndarray):
            raise BadFrame(f"depth is {type(depth).__name__}, not an image array")
        if depth.size == 0:
            raise BadFrame("depth is empty")
        if depth.dtype != np.uint16 and not np.issubdtype(depth.dtype, np.floating):
            raise BadFrame(f"depth encoding {depth.dtype}, expected uint16 mm (16UC1) or float m (32FC1)")
        if depth.shape != (cam.depth_height, cam.depth_width):
            raise BadFrame(f"depth shape {depth.shape}, expected ({cam.depth_height}, {cam.depth_width})")

    @staticmethod
    def _check_stamp(stamp, now) -> None:
        try:
            ok = math.isfinite(float(stamp)) and math.isfinite(float(now))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise BadFrame(f"bad stamp {stamp!r} or clock {now!r}")

    def _count_error(self, kind: str, message: str, bad: bool = False, exc: bool = False) -> None:
        with self._lock:
            self.errors += 1
            if bad:
                self.bad_frames += 1
            self.error_reasons[kind] += 1
            n = self.error_reasons[kind]
        if n <= 3 or n % self.log_every == 0:
            self.log.warning("perception: frame skipped (%s #%d): %s", kind, n, message, exc_info=exc)

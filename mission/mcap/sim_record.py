"""A simulated run as ROS 2 messages: what run.mcap and the live view carry.

:class:`SimRecording` turns the simulator's state into the topics of
:mod:`mission.mcap.topics`, stamped and logged at sim time, and hands them to its sinks
(:class:`mission.mcap.writer.McapSink` for run.mcap, :class:`mission.mcap.live.LiveSink`).
The run loop calls :meth:`start` once, :meth:`step` after every sim step, :meth:`tick` after
every tree tick, :meth:`event` for each event and :meth:`close` at the end.

What goes out, and when (sim time):

- at the start: ``/tf_static`` (base_link -> rplidar_link, base_link ->
  oakd_rgb_camera_frame -> oakd_rgb_camera_optical_frame), ``/map`` (latched), the scenario's
  cones by colour and static obstacles (``/cone_mission/sim/cones``, latched);
- every step: ``/clock``, ``/tf`` (odom -> base_link from the odometry, map -> odom from the
  estimate, map -> truth the true pose), ``/odom`` (pose and body velocity);
- at each scan: ``/scan`` (in rplidar_link, whose TF carries the sim lidar's mount) and
  ``/amcl_pose`` (the estimate; covariance of the particle filter's best cluster, or, without
  one, std = (1 - health) x 0.5 m / rad as the ROS sim node reports it);
- moving obstacles at ``obstacle_hz`` (``/cone_mission/sim/obstacles``); a new global plan
  (``/plan``); every tick the tree text (``/cone_mission/tree``); every event as JSON
  (``/cone_mission/events``); the gate tracks after each ``gate_track`` event
  (``/cone_mission/gate_tracks``: tentative grey ring, confirmed green ring, passed filled
  green disc, direction arrow, label);
- with the rendered camera: the rendered RGB preview (bgr8) with its camera_info and the
  aligned depth (16UC1, mm) at ``image_hz`` (default 1 Hz of the frames rendered; None =
  every rendered frame).
"""
from __future__ import annotations

import json
import math
from typing import Any, Iterable, Optional

import numpy as np

from mission.mcap import cdr
from mission.mcap import topics as T
from mission.mcap.writer import Fanout, Sink

#: marker colours of the cone colours (r, g, b in 0..1)
CONE_RGB = {"red": (0.9, 0.05, 0.05), "orange": (1.0, 0.5, 0.0), "yellow": (1.0, 0.9, 0.0),
            "blue": (0.05, 0.25, 1.0), "green": (0.0, 0.75, 0.1)}
CONE_HEIGHT_M = 0.18
OBSTACLE_HEIGHT_M = 0.4
LIDAR_HEIGHT_M = 0.19
#: std of the reported estimate when the filter gives no covariance: (1 - health) x this
FALLBACK_STD = 0.5
#: default rate of images written with the rendered camera (Hz of sim time)
DEFAULT_IMAGE_HZ = 1.0
#: optical frame in the x-forward camera frame: z forward, x right, y down
_OPTICAL_Q = (-0.5, 0.5, -0.5, 0.5)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def event_json(event: dict) -> str:
    """An event as one compact JSON object (numpy values as numbers)."""
    return json.dumps(event, default=_json_default, separators=(",", ":"))


def cells_of(grid) -> np.ndarray:
    """The grid's cells as map_server publishes them (int8: 0 free, 100 occupied, -1 unknown)."""
    occ = getattr(grid, "occupancy", None)
    if occ is not None:
        return np.asarray(occ, dtype=np.int8)
    return np.where(grid.occupied, 100, np.where(grid.free, 0, -1)).astype(np.int8)


class SimRecording:
    """The run's messages to ``sinks`` (see module doc). Never raises into the run loop from a
    sink: a sink that fails is dropped and its error kept in :attr:`errors`."""

    def __init__(self, sinks: Iterable[Sink], scenario, grid,
                 image_hz: Optional[float] = DEFAULT_IMAGE_HZ, obstacle_hz: float = 10.0):
        self.out = Fanout(sinks)
        self.scenario, self.grid = scenario, grid
        self.image_hz = image_hz
        self.obstacle_hz = float(obstacle_hz)
        self._last_scan = None
        self._last_plan = None
        self._last_frame = None
        self._next_image = 0.0
        self._next_obstacles = 0.0
        self._tracks: dict[int, dict] = {}
        self._closed = False

    @property
    def errors(self) -> list[str]:
        return self.out.errors

    # ------------------------------------------------------------------ start
    def start(self, backend) -> None:
        """Latched topics at t = 0 (static TF, map, the scenario's cones and obstacles)."""
        t = float(backend.time)
        lidar = getattr(getattr(backend, "params", None), "lidar", None)
        cam = getattr(getattr(backend, "camera", None), "model", None)
        statics = [(T.BASE_FRAME, T.LASER_FRAME, t, float(getattr(lidar, "mount_x", 0.0)), 0.0,
                    LIDAR_HEIGHT_M, 0.0, 0.0, 0.0, 1.0)]
        if cam is not None:
            statics.append((T.BASE_FRAME, T.CAMERA_FRAME, t, float(cam.mount_x), float(cam.mount_y),
                            float(cam.mount_z), 0.0, 0.0, 0.0, 1.0))
            statics.append((T.CAMERA_FRAME, T.OPTICAL_FRAME, t, 0.0, 0.0, 0.0, *_OPTICAL_Q))
        self.out.publish(T.TF_STATIC, t, cdr.tf_message(statics))
        g = self.grid
        cells = cells_of(g)
        self.out.publish(T.MAP, t, cdr.occupancy_grid(t, T.MAP_FRAME, g.resolution, cells.shape[1],
                                                      cells.shape[0], g.origin[0], g.origin[1], cells))
        self.out.publish(T.CONES, t, cdr.marker_array(self._world_markers(t)))

    def _world_markers(self, t: float) -> list[dict]:
        out = []
        for i, c in enumerate(self.scenario.cones):
            r, g, b = CONE_RGB.get(c.colour, (0.6, 0.6, 0.6))
            out.append({"t": t, "ns": "cones", "id": i, "type": cdr.CYLINDER,
                        "position": (c.x, c.y, CONE_HEIGHT_M / 2), "scale": (0.15, 0.15, CONE_HEIGHT_M),
                        "color": (r, g, b, 1.0)})
        for i, o in enumerate(self.scenario.obstacles):
            if getattr(o, "moving", False):
                continue
            if getattr(o, "box", None) is not None:
                x0, y0, x1, y1 = (float(v) for v in o.box)
                out.append({"t": t, "ns": "obstacles", "id": i, "type": cdr.CUBE,
                            "position": ((x0 + x1) / 2, (y0 + y1) / 2, OBSTACLE_HEIGHT_M / 2),
                            "scale": (x1 - x0, y1 - y0, OBSTACLE_HEIGHT_M), "color": (0.45, 0.45, 0.5, 0.9)})
            elif getattr(o, "circle", None) is not None:
                x, y, r = (float(v) for v in o.circle)
                out.append({"t": t, "ns": "obstacles", "id": i, "type": cdr.CYLINDER,
                            "position": (x, y, OBSTACLE_HEIGHT_M / 2), "scale": (2 * r, 2 * r, OBSTACLE_HEIGHT_M),
                            "color": (0.45, 0.45, 0.5, 0.9)})
        return out

    # ------------------------------------------------------------------ every step
    def step(self, backend) -> None:
        """The state after a sim step (see module doc)."""
        out = self.out
        if not out.sinks:
            return
        t = float(backend.time)
        out.publish(T.CLOCK, t, cdr.clock(t))
        odom = backend.odom_pose() if callable(backend.odom_pose) else backend.odom_pose
        truth = backend.true_pose
        est = backend.pose_estimate()
        tfs = [cdr.planar_transform(T.ODOM_FRAME, T.BASE_FRAME, t, odom.x, odom.y, odom.yaw)]
        if est is not None:
            # map -> odom = estimate o odom^-1 (planar)
            e = est.pose
            a = e.yaw - odom.yaw
            c, s = math.cos(a), math.sin(a)
            tfs.append(cdr.planar_transform(T.MAP_FRAME, T.ODOM_FRAME, t, e.x - (c * odom.x - s * odom.y),
                                            e.y - (s * odom.x + c * odom.y), a))
        tfs.append(cdr.planar_transform(T.MAP_FRAME, T.TRUTH_FRAME, t, truth.x, truth.y, truth.yaw))
        out.publish(T.TF, t, cdr.tf_message(tfs))
        v, w = backend.velocity if not callable(backend.velocity) else backend.velocity()
        out.publish(T.ODOM, t, cdr.odometry(t, T.ODOM_FRAME, T.BASE_FRAME, odom.x, odom.y, odom.yaw, v, w))
        scan = getattr(backend, "last_scan", None)
        if scan is not None and scan is not self._last_scan:
            self._last_scan = scan
            st = float(scan.stamp)
            out.publish(T.SCAN, t, cdr.laser_scan(st, T.LASER_FRAME, scan.angle_min, scan.angle_increment,
                                                  scan.ranges, scan.range_min, scan.range_max,
                                                  scan_time=1.0 / self._lidar_rate(backend)))
            if est is not None:
                out.publish(T.AMCL_POSE, t, cdr.pose_with_covariance_stamped(
                    t, T.MAP_FRAME, est.pose.x, est.pose.y, est.pose.yaw, self._covariance(backend, est)))
        if t >= self._next_obstacles - 1e-9:
            states = backend.obstacle_states()
            if states:
                self._next_obstacles = t + 1.0 / self.obstacle_hz
                out.publish(T.OBSTACLES, t, cdr.marker_array([
                    {"t": t, "ns": "moving", "id": int(oid), "type": cdr.CYLINDER,
                     "position": (ox, oy, OBSTACLE_HEIGHT_M / 2), "scale": (2 * r, 2 * r, OBSTACLE_HEIGHT_M),
                     "color": (0.8, 0.3, 0.8, 0.9)} for oid, ox, oy, r in states]))
            else:
                self._next_obstacles = math.inf
        plan = getattr(backend, "current_plan", None)
        if plan is not None and plan is not self._last_plan:
            self._last_plan = plan
            out.publish(T.PLAN, t, cdr.path(t, T.MAP_FRAME, np.asarray(plan)))
        self._camera(backend, t)

    @staticmethod
    def _lidar_rate(backend) -> float:
        lidar = getattr(getattr(backend, "params", None), "lidar", None)
        rate = float(getattr(lidar, "rate_hz", 5.0) or 5.0)
        return rate if rate > 0 else 5.0

    @staticmethod
    def _covariance(backend, est) -> list[float]:
        cov = np.zeros((6, 6))
        mcl = getattr(getattr(backend, "localizer", None), "mcl", None)
        c3 = getattr(getattr(mcl, "estimate", None), "cov", None)
        if c3 is not None and np.shape(c3) == (3, 3) and np.all(np.isfinite(c3)):
            c3 = np.asarray(c3, dtype=float)
            idx = (0, 1, 5)
            for i in range(3):
                for j in range(3):
                    cov[idx[i], idx[j]] = c3[i, j]
        else:
            std = max(0.02, (1.0 - float(est.health)) * FALLBACK_STD)
            cov[0, 0] = cov[1, 1] = cov[5, 5] = std * std
        return cov.reshape(-1).tolist()

    def _camera(self, backend, t: float) -> None:
        cam = getattr(backend, "camera", None)
        frame = getattr(cam, "last_frame", None)
        if frame is None or frame is self._last_frame:
            return
        self._last_frame = frame
        if self.image_hz is not None:
            if self.image_hz <= 0 or t < self._next_image - 1e-9:
                return
            self._next_image = t + 1.0 / self.image_hz
        bgr, depth = frame
        m = cam.model
        self.out.publish(T.RGB_INFO, t, cdr.camera_info(t, T.OPTICAL_FRAME, int(bgr.shape[1]), int(bgr.shape[0]),
                                                        m.fx, m.fy, m.cx, m.cy))
        self.out.publish(T.RGB, t, cdr.image(t, T.OPTICAL_FRAME, bgr, "bgr8"))
        self.out.publish(T.DEPTH, t, cdr.image(t, T.OPTICAL_FRAME, np.asarray(depth, dtype=np.uint16), "16UC1"))

    # ------------------------------------------------------------------ ticks and events
    def tick(self, t: float, runner) -> None:
        """The tree as it stands after a tick: ``runner.tree_text()``, the text the robot
        publishes every tick. (Caching it by node statuses and feedback saves nothing: in the
        default mission a feedback message changes on three ticks of four.)"""
        if self.out.sinks:
            self.out.publish(T.TREE, t, cdr.string(runner.tree_text()))

    def event(self, event: dict) -> None:
        """One event (events.jsonl's record); gate_track events redraw the gate tracks."""
        if not self.out.sinks:
            return
        t = float(event.get("t", 0.0) or 0.0)
        self.out.publish(T.EVENTS, t, cdr.string(event_json(event)))
        if event.get("type") == "gate_track" and "id" in event and "target" in event:
            self._track_event(t, event)

    def _track_event(self, t: float, ev: dict) -> None:
        tid = int(ev["id"])
        what = ev.get("event")
        tr = self._tracks.setdefault(tid, {"state": "tentative"})
        tr.update(x=float(ev["target"][0]), y=float(ev["target"][1]),
                  direction=float(ev.get("direction", 0.0)), kind=str(ev.get("kind", "gate")))
        if what in ("rejected", "dropped"):
            self._tracks.pop(tid, None)
            markers = [{"t": t, "ns": ns, "id": tid, "action": cdr.DELETE} for ns in ("gate", "direction", "label")]
        else:
            if what == "passed":
                tr["state"] = "passed"
            elif what == "confirmed" and tr["state"] != "passed":
                tr["state"] = "confirmed"
            markers = self._track_markers(t, tid, tr)
        self.out.publish(T.GATE_TRACKS, t, cdr.marker_array(markers))

    @staticmethod
    def _track_markers(t: float, tid: int, tr: dict) -> list[dict]:
        state = tr["state"]
        green = (0.1, 0.8, 0.2)
        x, y, d = tr["x"], tr["y"], tr["direction"]
        if state == "passed":
            gate = {"t": t, "ns": "gate", "id": tid, "type": cdr.CYLINDER, "position": (x, y, 0.01),
                    "scale": (0.3, 0.3, 0.02), "color": (*green, 0.9)}
        else:
            ring = [(x + 0.15 * math.cos(a), y + 0.15 * math.sin(a), 0.01)
                    for a in np.linspace(0.0, 2 * math.pi, 17)]
            rgb = green if state == "confirmed" else (0.6, 0.6, 0.6)
            gate = {"t": t, "ns": "gate", "id": tid, "type": cdr.LINE_STRIP, "points": ring,
                    "scale": (0.02, 0.0, 0.0), "color": (*rgb, 0.9)}
        arrow = {"t": t, "ns": "direction", "id": tid, "type": cdr.ARROW, "position": (x, y, 0.02),
                 "yaw": d, "scale": (0.4, 0.04, 0.04), "color": (*green, 0.9 if state != "tentative" else 0.4)}
        label = {"t": t, "ns": "label", "id": tid, "type": cdr.TEXT_VIEW_FACING, "position": (x, y, 0.3),
                 "scale": (0.0, 0.0, 0.15), "color": (1.0, 1.0, 1.0, 0.9),
                 "text": f"T{tid} {tr['kind']} {state}"}
        return [gate, arrow, label]

    # ------------------------------------------------------------------ end
    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.out.close()

"""The run folder of a simulated mission (shared/SPEC.md section 3) and its writer.

:class:`RunRecorder` streams ``trajectory.csv`` (true pose every sim step), ``obstacles.csv``
(moving obstacles every sim step), ``events.jsonl`` and ``ticks.jsonl`` to disk while the run
goes on, writes ``scenario.yaml`` (map path absolute, seed filled in) at the start, and at
:meth:`RunRecorder.finish` judges the run (mission.judge), writes ``summary.json`` and draws
``mission.png``. Besides the SPEC files it writes ``estimate.csv`` (the estimated pose
every sim step: ``t,est_x,est_y,est_yaw,health,localized``), so that the localization error
can be computed afterwards against ``trajectory.csv``. mission.png shows the estimated path
beside the true one, the particle clouds recorded with :meth:`RunRecorder.record_particles`
(at a kidnap, at re-initialisation, at recovery) and the gate tracks of the ``gate_track``
events (confirmed ones, passed ones filled). Numbers are written with fixed formats
(``%.4f``) so equal runs give byte-identical files. Map frame, metres, radians, sim seconds
throughout.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence, Union

import numpy as np

from mission.judge import JUMP_M, OBSTACLES_HEADER, TRAJECTORY_HEADER, Verdict, judge_run, read_csv_table
from mission.runner import Reason
from mission.scenario import Scenario, scenario_to_yaml
from planning.geometry import Pose2D

#: summary.json keys in SPEC order; extra keys follow them.
SUMMARY_KEYS = ("success", "reason", "sim_time_s", "wall_time_s", "path_length_m", "collisions",
                "cone_violations", "gates_passed", "kidnaps", "ticks", "seed")
REASONS = tuple(r.value for r in Reason if r is not Reason.RUNNING)
RUN_FILES = ("summary.json", "trajectory.csv", "obstacles.csv", "events.jsonl", "ticks.jsonl",
             "scenario.yaml", "mission.png")
#: estimate.csv (beside trajectory.csv, whose header is fixed): the estimated pose every sim
#: step where the backend had one; health in [0, 1], localized 0/1 (the backend's verdict).
ESTIMATE_HEADER = "t,est_x,est_y,est_yaw,health,localized"
#: particle clouds kept for mission.png: at most this many particles each
CLOUD_MAX_POINTS = 600


def _json_default(obj: Any) -> Any:
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Pose2D):
        return [obj.x, obj.y, obj.yaw]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "value") and hasattr(obj, "name"):  # enums (py_trees Status, ...)
        return obj.value if isinstance(obj.value, (str, int, float)) else obj.name
    return str(obj)


def _dumps(obj: dict) -> str:
    return json.dumps(obj, default=_json_default, separators=(",", ":"))


def _pose_of(p: Any) -> Optional[Pose2D]:
    """A Pose2D from a Pose2D, a PoseEstimate (``.pose``), a (x, y, yaw) sequence or None."""
    if p is None:
        return None
    if isinstance(p, Pose2D):
        return p
    inner = getattr(p, "pose", None)
    if isinstance(inner, Pose2D):
        return inner
    x, y, *rest = p
    return Pose2D(float(x), float(y), float(rest[0]) if rest else 0.0)


class RunRecorder:
    """Writes one run folder. Call :meth:`record_step` every sim step, the other record_*
    methods as things happen, and :meth:`finish` once at the end (it returns the summary)."""

    def __init__(self, out_dir: Union[str, Path], scenario: Scenario, grid: Any,
                 draw: bool = True):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.scenario = scenario
        self.grid = grid
        self.draw = draw
        self._t0 = time.perf_counter()
        self._traj = open(self.out_dir / "trajectory.csv", "w", encoding="utf-8", newline="\n",
                          buffering=1 << 16)
        self._traj.write(TRAJECTORY_HEADER + "\n")
        self._obs = open(self.out_dir / "obstacles.csv", "w", encoding="utf-8", newline="\n",
                         buffering=1 << 16)
        self._obs.write(OBSTACLES_HEADER + "\n")
        self._events = open(self.out_dir / "events.jsonl", "w", encoding="utf-8", newline="\n")
        self._ticks = open(self.out_dir / "ticks.jsonl", "w", encoding="utf-8", newline="\n",
                           buffering=1 << 16)
        self._estf = open(self.out_dir / "estimate.csv", "w", encoding="utf-8", newline="\n",
                          buffering=1 << 16)
        self._estf.write(ESTIMATE_HEADER + "\n")
        self._clouds: list[tuple[float, str, np.ndarray]] = []
        self._tracks: dict[int, dict] = {}
        (self.out_dir / "scenario.yaml").write_text(scenario_to_yaml(scenario, map_abs=True),
                                                    encoding="utf-8")
        self.steps = 0
        self.ticks = 0
        self.n_events = 0
        self.last_t = 0.0
        self._est: list[tuple[float, float]] = []  # decimated estimated path (for the drawing)
        self._est_last: Optional[tuple[float, float]] = None
        self._plans: list[tuple[float, np.ndarray]] = []
        self._waypoints: list[tuple[float, float, float, str]] = []
        self._judge_events: list[dict] = []
        self._closed = False

    # -------------------------------------------------------------------- streaming
    def record_step(self, t: float, true_pose: Any, est_pose: Any = None,
                    obstacles: Iterable[Sequence[float]] = ()) -> None:
        """One sim step: true pose, estimated pose (Pose2D/PoseEstimate/None) and the moving
        obstacles as ``(id, x, y, r)`` (SimBackend.obstacle_states())."""
        p = _pose_of(true_pose)
        self._traj.write("%.4f,%.4f,%.4f,%.4f\n" % (t, p.x, p.y, p.yaw))
        if obstacles:
            self._obs.write("".join("%.4f,%d,%.4f,%.4f,%.4f\n" % (t, int(o[0]), o[1], o[2], o[3])
                                    for o in obstacles))
        e = _pose_of(est_pose)
        if e is not None:
            health = getattr(est_pose, "health", None)
            localized = getattr(est_pose, "localized", None)
            self._estf.write("%.4f,%.4f,%.4f,%.4f,%s,%s\n" % (
                t, e.x, e.y, e.yaw, "" if health is None else "%.4f" % float(health),
                "" if localized is None else int(bool(localized))))
            last = self._est_last
            if last is None or (e.x - last[0]) ** 2 + (e.y - last[1]) ** 2 >= 0.0004:
                self._est.append((e.x, e.y))
                self._est_last = (e.x, e.y)
        self.steps += 1
        self.last_t = t

    def record_event(self, event: dict) -> None:
        """One event (dict with ``t`` and ``type``), appended to events.jsonl. ``waypoint``
        events with ``x``/``y`` also go on the drawing."""
        self._events.write(_dumps(event) + "\n")
        self.n_events += 1
        kind = event.get("type")
        if event.get("source") == "judge":
            self._judge_events.append(event)
        elif kind == "waypoint" and "x" in event and "y" in event:
            self._waypoints.append((float(event.get("t", self.last_t)), float(event["x"]),
                                    float(event["y"]), "waypoint"))
        elif kind in ("goal_requested", "goal_sent") and "x" in event and "y" in event:
            self._waypoints.append((float(event.get("t", self.last_t)), float(event["x"]),
                                    float(event["y"]), "target"))
        elif kind == "gate_track" and "id" in event and "target" in event:
            tr = self._tracks.setdefault(int(event["id"]), {"confirmed": False, "passed": False})
            tr.update(x=float(event["target"][0]), y=float(event["target"][1]),
                      direction=float(event.get("direction", 0.0)), kind=event.get("kind", "gate"))
            what = event.get("event")
            if what == "confirmed":
                tr["confirmed"] = True
            elif what == "passed":
                tr["passed"] = tr["confirmed"] = True
            elif what in ("rejected", "dropped"):
                tr["confirmed"] = False

    def record_tick(self, tick: dict) -> None:
        """One tree tick (``t``, ``tick``, node statuses, active branch, blackboard values)."""
        self._ticks.write(_dumps(tick) + "\n")
        self.ticks += 1

    def record_plan(self, t: float, points: Any) -> None:
        """A global plan (N, 2 map-frame points) made at sim time ``t``, for mission.png."""
        if points is None:
            return
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 2)
        if len(pts) >= 2:
            self._plans.append((float(t), pts))

    def record_particles(self, t: float, label: str, particles: Any) -> None:
        """A particle cloud ((N, >= 2) map-frame x, y[, ...]) at sim time ``t`` for mission.png
        (``label``: kidnap | reinit | recovered); evenly thinned to CLOUD_MAX_POINTS."""
        pts = np.asarray(particles, dtype=float)
        if pts.ndim != 2 or pts.shape[1] < 2 or not len(pts):
            return
        step = max(1, int(math.ceil(len(pts) / CLOUD_MAX_POINTS)))
        self._clouds.append((float(t), str(label), pts[::step, :2].astype(np.float32)))

    def record_waypoint(self, t: float, x: float, y: float, kind: str = "waypoint") -> None:
        """A waypoint / navigation target at (x, y) for mission.png (``kind``: waypoint|target)."""
        self._waypoints.append((float(t), float(x), float(y), kind))

    # -------------------------------------------------------------------- finish
    def close(self) -> None:
        if not self._closed:
            for fh in (self._traj, self._obs, self._events, self._ticks, self._estf):
                fh.close()
            self._closed = True

    def finish(self, summary: dict, judge: Optional[bool] = None) -> dict:
        """Close the streams, write summary.json (SPEC keys first, extras after) and mission.png.

        ``judge``: judge the run from the written trajectory.csv / obstacles.csv (mission.judge)
        and take ``collisions``, ``cone_violations`` and ``gates_passed`` from it, adding its
        events to events.jsonl (the caller's differing values are kept as ``sim_*`` extras).
        None (default): judge only when the summary lacks one of those three keys; a caller
        that judged already and recorded the judge's events (``source: "judge"``) is trusted.
        Missing ``path_length_m``, ``ticks``, ``seed``, ``kidnaps``, ``sim_time_s`` and
        ``wall_time_s`` are filled in. events.jsonl ends up in time order (stable).
        Returns the summary written."""
        self.close()
        traj = read_csv_table(self.out_dir / "trajectory.csv", TRAJECTORY_HEADER)
        obst = read_csv_table(self.out_dir / "obstacles.csv", OBSTACLES_HEADER)
        if judge is None:
            judge = not all(k in summary for k in ("collisions", "cone_violations", "gates_passed"))
        verdict: Optional[Verdict] = None
        if judge:
            verdict = judge_run(traj, self.scenario, self.grid, obst)
            marks = verdict.events
        else:
            marks = self._judge_events
        self._sort_events(verdict.events if verdict is not None else [])
        out = self._summary(summary, traj, verdict)
        (self.out_dir / "summary.json").write_text(json.dumps(out, indent=2, default=_json_default) + "\n",
                                                   encoding="utf-8")
        if self.draw:
            draw_mission(self.out_dir / "mission.png", self.scenario, self.grid, traj,
                         np.asarray(self._est, dtype=float).reshape(-1, 2), obst, self._plans,
                         self._waypoints, marks, out, clouds=self._clouds,
                         tracks=[dict(v, id=k) for k, v in sorted(self._tracks.items()) if "x" in v])
        return out

    def _sort_events(self, judge_events: list[dict]) -> None:
        """Add the judge's events and put events.jsonl in time order (stable: same-time events
        keep their order, the judge's after the run's)."""
        path = self.out_dir / "events.jsonl"
        lines = [line for line in path.read_text(encoding="utf-8").splitlines() if line]
        own = [(float(json.loads(line).get("t", 0.0)), 0, i, line) for i, line in enumerate(lines)]
        extra = [(float(e["t"]), 1, i, _dumps(e)) for i, e in enumerate(judge_events)]
        merged = own + extra
        if not extra and all(a[0] <= b[0] for a, b in zip(own, own[1:])):
            return  # already in order
        merged.sort(key=lambda r: (r[0], r[1], r[2]))
        path.write_text("".join(r[3] + "\n" for r in merged), encoding="utf-8")

    def _summary(self, given: dict, traj: np.ndarray, verdict: Optional[Verdict]) -> dict:
        given = dict(given)
        out: dict = {}
        xy = traj[:, 1:3] if len(traj) else np.zeros((0, 2))
        steps = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
        defaults = {
            "success": False,
            "reason": "error",
            "sim_time_s": round(float(traj[-1, 0]), 4) if len(traj) else 0.0,
            "wall_time_s": round(time.perf_counter() - self._t0, 3),
            "path_length_m": round(float(steps[steps <= JUMP_M].sum()), 4),
            "collisions": 0,
            "cone_violations": 0,
            "gates_passed": 0,
            "kidnaps": sum(1 for k in self.scenario.kidnaps if k.at <= (traj[-1, 0] if len(traj) else 0.0)),
            "ticks": self.ticks,
            "seed": int(self.scenario.seed),
        }
        judged = {}
        if verdict is not None:
            judged = {"collisions": verdict.collisions, "cone_violations": verdict.cone_violations,
                      "gates_passed": verdict.gates_passed}
        for key in SUMMARY_KEYS:
            if key in judged:
                if key in given and given[key] != judged[key]:
                    out_extra_key = f"sim_{key}"
                    given[out_extra_key] = given[key]
                given.pop(key, None)
                out[key] = judged[key]
            elif key in given:
                out[key] = given.pop(key)
            else:
                out[key] = defaults[key]
        out["success"] = bool(out["success"])
        out.update(given)
        return out


def read_summary(run_dir: Union[str, Path]) -> dict:
    """summary.json of a run folder."""
    return json.loads((Path(run_dir) / "summary.json").read_text(encoding="utf-8"))


# ------------------------------------------------------------------------------ mission.png
# BGR colours
_CONE_BGR = {"red": (40, 40, 220), "orange": (0, 140, 255), "yellow": (0, 215, 235),
             "blue": (210, 110, 0), "green": (40, 170, 40)}
_TRUE_BGR = (140, 40, 0)
_EST_BGR = (200, 0, 200)
_PLAN_BGR = (160, 225, 160)
_LAST_PLAN_BGR = (0, 150, 0)
_WAYPOINT_BGR = (120, 0, 80)
_TARGET_BGR = (0, 110, 160)
_OBST_BGR = (90, 90, 90)
_TRACK_BGR = (110, 110, 250)
_KIDNAP_BGR = (0, 0, 200)
_CONTACT_BGR = (0, 0, 255)
_CLOUD_BGR = {"kidnap": (0, 0, 230), "reinit": (0, 165, 255), "recovered": (0, 170, 0)}
_GATE_TRACK_BGR = (160, 120, 0)
_MAX_SIDE_PX = 1800
_SHIFT = 4  # sub-pixel bits for cv2 drawing


class _Canvas:
    """World (map frame, m) -> image pixels for a crop of the grid at an integer-ish scale."""

    def __init__(self, grid: Any, points: np.ndarray):
        import cv2
        self.cv2 = cv2
        res = float(grid.resolution) if grid is not None else 0.05
        if grid is not None:
            occ = np.asarray(grid.occupied, dtype=bool)
            free = np.asarray(grid.free, dtype=bool)
            h, w = occ.shape
            ox, oy = float(grid.origin[0]), float(grid.origin[1])
            known = occ | free
            ys, xs = np.nonzero(known)
            if len(xs):
                bx0, bx1, by0, by1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
            else:
                bx0, bx1, by0, by1 = 0, w, 0, h
        else:
            ox = float(points[:, 0].min()) - 2.0 if len(points) else -5.0
            oy = float(points[:, 1].min()) - 2.0 if len(points) else -5.0
            w = int(math.ceil(((points[:, 0].max() + 2.0 - ox) if len(points) else 10.0) / res))
            h = int(math.ceil(((points[:, 1].max() + 2.0 - oy) if len(points) else 10.0) / res))
            occ = np.zeros((h, w), bool)
            free = np.ones((h, w), bool)
            bx0, bx1, by0, by1 = 0, w, 0, h
        margin = int(round(1.0 / res))
        if len(points):  # the part of the map around everything drawn (+ 3 m)
            pix = np.floor((points - [ox, oy]) / res).astype(int)
            pad = int(round(3.0 / res))
            cx0, cx1 = max(bx0, pix[:, 0].min() - pad), min(bx1, pix[:, 0].max() + 1 + pad)
            cy0, cy1 = max(by0, pix[:, 1].min() - pad), min(by1, pix[:, 1].max() + 1 + pad)
            if cx1 > cx0 and cy1 > cy0:  # else everything drawn lies off the map: show it all
                bx0, bx1, by0, by1 = cx0, cx1, cy0, cy1
        bx0, by0 = max(bx0 - margin, 0), max(by0 - margin, 0)
        bx1, by1 = min(bx1 + margin, w), min(by1 + margin, h)
        self.res, self.ox, self.oy = res, ox, oy
        self.bx0, self.by0, self.ch = bx0, by0, by1 - by0
        cw = bx1 - bx0
        self.scale = float(max(1, min(8, _MAX_SIDE_PX // max(cw, self.ch, 1))))
        if max(cw, self.ch) > _MAX_SIDE_PX:
            self.scale = _MAX_SIDE_PX / max(cw, self.ch)
        img = np.full((self.ch, cw, 3), 185, np.uint8)  # unknown: grey
        crop_free = free[by0:by1, bx0:bx1]
        crop_occ = occ[by0:by1, bx0:bx1]
        img[crop_free] = (255, 255, 255)
        img[crop_occ] = (45, 45, 45)
        img = img[::-1]  # row 0 of the grid is the bottom
        size = (max(1, int(round(cw * self.scale))), max(1, int(round(self.ch * self.scale))))
        self.img = cv2.resize(img, size, interpolation=cv2.INTER_NEAREST if self.scale >= 1 else cv2.INTER_AREA)
        self.px_per_m = self.scale / res

    def px(self, xy: np.ndarray) -> np.ndarray:
        """Fixed-point pixel coordinates (for cv2 ``shift``) of (N, 2) map points."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        u = ((xy[:, 0] - self.ox) / self.res - self.bx0) * self.scale
        v = (self.ch - ((xy[:, 1] - self.oy) / self.res - self.by0)) * self.scale
        return np.round(np.stack([u, v], axis=1) * (1 << _SHIFT)).astype(np.int32)

    def ipx(self, x: float, y: float) -> tuple[int, int]:
        p = self.px(np.array([[x, y]]))[0] >> _SHIFT
        return int(p[0]), int(p[1])

    def polyline(self, xy: np.ndarray, colour, thickness: int = 1) -> None:
        if len(xy) >= 2:
            self.cv2.polylines(self.img, [self.px(xy)], False, colour, thickness, self.cv2.LINE_AA, _SHIFT)

    def circle(self, x: float, y: float, r_px: float, colour, thickness: int = -1) -> None:
        c = self.px(np.array([[x, y]]))[0]
        self.cv2.circle(self.img, (int(c[0]), int(c[1])), int(round(r_px * (1 << _SHIFT))), colour,
                        thickness, self.cv2.LINE_AA, _SHIFT)

    def cross(self, x: float, y: float, size: int, colour, thickness: int = 1) -> None:
        u, v = self.ipx(x, y)
        self.cv2.line(self.img, (u - size, v - size), (u + size, v + size), colour, thickness, self.cv2.LINE_AA)
        self.cv2.line(self.img, (u - size, v + size), (u + size, v - size), colour, thickness, self.cv2.LINE_AA)

    def text(self, x: float, y: float, s: str, colour, scale: float = 0.4) -> None:
        u, v = self.ipx(x, y)
        self.cv2.putText(self.img, s, (u + 5, v - 5), self.cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1,
                         self.cv2.LINE_AA)


def _split_jumps(xy: np.ndarray) -> list[np.ndarray]:
    """Split a path at teleports (kidnaps) so no line is drawn across them."""
    if len(xy) < 2:
        return [xy]
    cut = np.nonzero(np.hypot(*np.diff(xy, axis=0).T) > JUMP_M)[0] + 1
    return np.split(xy, cut)


def _decimate(xy: np.ndarray, min_step: float) -> np.ndarray:
    if len(xy) < 3:
        return xy
    keep = [0]
    last = xy[0]
    d2 = min_step * min_step
    for i in range(1, len(xy) - 1):
        if (xy[i, 0] - last[0]) ** 2 + (xy[i, 1] - last[1]) ** 2 >= d2:
            keep.append(i)
            last = xy[i]
    keep.append(len(xy) - 1)
    return xy[keep]


def draw_mission(path: Union[str, Path], scenario: Scenario, grid: Any, traj: np.ndarray,
                 est_xy: np.ndarray, obstacles_track: Optional[np.ndarray],
                 plans: Sequence[tuple[float, np.ndarray]] = (),
                 waypoints: Sequence[tuple[float, float, float, str]] = (),
                 marks: Sequence[dict] = (), summary: Optional[dict] = None,
                 clouds: Sequence[tuple[float, str, np.ndarray]] = (),
                 tracks: Sequence[dict] = ()) -> None:
    """Draw mission.png: map, cones by colour (gates joined), obstacles (static filled, moving
    tracks), plans, waypoints/targets, particle clouds ((t, label, (N, 2) xy): small dots),
    gate tracks (dicts with id, x, y, direction, confirmed, passed: confirmed ones as squares
    with their direction, passed ones filled), estimated and true trajectory, kidnaps, contacts
    and violations, start/goal, a legend and a title line."""
    import cv2

    from mission.judge import pair_gates

    traj = np.asarray(traj, dtype=float).reshape(-1, 4)
    pts = [traj[:, 1:3], np.asarray(est_xy, dtype=float).reshape(-1, 2),
           np.array([[scenario.start.x, scenario.start.y], [scenario.goal.x, scenario.goal.y]]),
           np.array([[c.x, c.y] for c in scenario.cones]).reshape(-1, 2)]
    cv = _Canvas(grid, np.vstack(pts))
    ppm = cv.px_per_m

    # plans (old ones faint, the last one darker)
    for i, (_, p) in enumerate(plans):
        cv.polyline(_decimate(p.astype(float), 0.05), _LAST_PLAN_BGR if i == len(plans) - 1 else _PLAN_BGR, 1)
    # static obstacles
    for k, ob in enumerate(scenario.obstacles):
        if ob.box is not None:
            x0, y0, x1, y1 = ob.box
            a, b = cv.px(np.array([[x0, y1], [x1, y0]])) >> _SHIFT
            cv2.rectangle(cv.img, tuple(int(v) for v in a), tuple(int(v) for v in b), _OBST_BGR, -1)
            cv.text(x1, y1, f"O{k}", (60, 60, 60))
        elif not ob.moving:
            cv.circle(ob.circle[0], ob.circle[1], max(ob.circle[2] * ppm, 2), _OBST_BGR, -1)
            cv.text(ob.circle[0], ob.circle[1], f"O{k}", (60, 60, 60))
    # moving obstacles: track, first and last position
    if obstacles_track is not None and len(obstacles_track):
        for oid in np.unique(obstacles_track[:, 1]):
            rows = obstacles_track[obstacles_track[:, 1] == oid]
            cv.polyline(_decimate(rows[:, 2:4], 0.05), _TRACK_BGR, 1)
            r = max(rows[0, 4] * ppm, 2)
            cv.circle(rows[0, 2], rows[0, 3], r, _TRACK_BGR, 1)
            cv.circle(rows[-1, 2], rows[-1, 3], r, _TRACK_BGR, -1)
            cv.text(rows[-1, 2], rows[-1, 3], f"M{int(oid)}", (60, 60, 200))
    else:
        for k, ob in enumerate(scenario.obstacles):
            if ob.moving:
                cv.polyline(np.array([ob.circle[:2], *ob.path]), _TRACK_BGR, 1)
                cv.circle(ob.circle[0], ob.circle[1], max(ob.circle[2] * ppm, 2), _TRACK_BGR, 1)
    # gates and cones
    for _, _, g in pair_gates(scenario.cones):
        cv.polyline(np.array([[g.left.x, g.left.y], [g.right.x, g.right.y]]), (150, 150, 150), 1)
        m = g.midpoint
        tip = (m.x + 0.35 * math.cos(g.direction), m.y + 0.35 * math.sin(g.direction))
        a, b = cv.ipx(m.x, m.y), cv.ipx(*tip)
        cv2.arrowedLine(cv.img, a, b, (150, 150, 150), 1, cv2.LINE_AA, tipLength=0.35)
    cone_r = max(0.075 * ppm, 4.0)
    for c in scenario.cones:
        cv.circle(c.x, c.y, cone_r, _CONE_BGR.get(c.colour, (0, 0, 0)), -1)
        cv.circle(c.x, c.y, cone_r, (0, 0, 0), 1)
    # waypoints and targets
    for _, x, y, kind in waypoints:
        if kind == "target":
            cv.circle(x, y, 4, _TARGET_BGR, 1)
        else:
            cv.cross(x, y, 4, _WAYPOINT_BGR, 1)
    # particle clouds: one small dot per (thinned) particle
    for _, label, pts in clouds:
        colour = _CLOUD_BGR.get(label, (120, 120, 120))
        for u, v in cv.px(pts) >> _SHIFT:
            cv2.circle(cv.img, (int(u), int(v)), 1, colour, -1)
    # gate tracks: confirmed ones (square + direction), passed ones filled
    for tr in tracks:
        if not tr.get("confirmed"):
            continue
        u, v = cv.ipx(tr["x"], tr["y"])
        cv2.rectangle(cv.img, (u - 5, v - 5), (u + 5, v + 5), _GATE_TRACK_BGR, -1 if tr.get("passed") else 1)
        d = float(tr.get("direction", 0.0))
        cv2.arrowedLine(cv.img, (u, v), cv.ipx(tr["x"] + 0.5 * math.cos(d), tr["y"] + 0.5 * math.sin(d)),
                        _GATE_TRACK_BGR, 1, cv2.LINE_AA, tipLength=0.3)
        cv.text(tr["x"], tr["y"], f"T{tr['id']}{' passed' if tr.get('passed') else ''}", _GATE_TRACK_BGR, 0.35)
    # trajectories: the estimate drawn thin over the true one, so that both show
    true_xy = _decimate(traj[:, 1:3], 0.02) if len(traj) else np.zeros((0, 2))
    for seg in _split_jumps(true_xy):
        cv.polyline(seg, _TRUE_BGR, 2)
    for seg in _split_jumps(np.asarray(est_xy, dtype=float).reshape(-1, 2)):
        cv.polyline(seg, _EST_BGR, 1)
    # kidnaps: lift point X, dashed line to the landing point
    if len(traj) > 1:
        xy = traj[:, 1:3]
        for j in np.nonzero(np.hypot(*np.diff(xy, axis=0).T) > JUMP_M)[0]:
            (x0, y0), (x1, y1) = xy[j], xy[j + 1]
            n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.3))
            for i in range(0, n, 2):
                a = np.array([[x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n],
                              [x0 + (x1 - x0) * (i + 1) / n, y0 + (y1 - y0) * (i + 1) / n]])
                cv.polyline(a, _KIDNAP_BGR, 1)
            cv.cross(x0, y0, 7, _KIDNAP_BGR, 2)
            cv.circle(x1, y1, 7, _KIDNAP_BGR, 2)
            cv.text(x1, y1, f"K t={traj[j, 0]:.0f}s", _KIDNAP_BGR)
    # judge findings
    for e in marks:
        if "x" in e and "y" in e:
            if e["type"] == "contact":
                cv.circle(e["x"], e["y"], 10, _CONTACT_BGR, 2)
            elif e["type"] == "violation":
                cv.circle(e["x"], e["y"], 9, (0, 120, 255), 2)
                cv.text(e["x"], e["y"], "!", (0, 0, 255), 0.6)
    # start and goal
    for pose, label, colour in ((scenario.start, "S", (0, 160, 0)), (scenario.goal, "G", (0, 0, 200))):
        cv.circle(pose.x, pose.y, 8, colour, 2)
        tip = (pose.x + 0.5 * math.cos(pose.yaw), pose.y + 0.5 * math.sin(pose.yaw))
        cv2.arrowedLine(cv.img, cv.ipx(pose.x, pose.y), cv.ipx(*tip), colour, 2, cv2.LINE_AA, tipLength=0.3)
        cv.text(pose.x, pose.y, label, colour, 0.6)

    # legend and title on a band above the map
    entries = [("true trajectory", "line", _TRUE_BGR, 2), ("estimated", "line", _EST_BGR, 1),
               ("plans (last darker)", "line", _LAST_PLAN_BGR, 1), ("moving obstacle", "line", _TRACK_BGR, 1),
               ("static obstacle", "box", _OBST_BGR, -1), ("waypoint", "x", _WAYPOINT_BGR, 1),
               ("nav target", "o", _TARGET_BGR, 1), ("kidnap", "x", _KIDNAP_BGR, 2),
               ("contact", "o", _CONTACT_BGR, 2), ("violation", "o", (0, 120, 255), 2),
               ("track (filled=passed)", "box", _GATE_TRACK_BGR, 1),
               ("particles: kidnap", "dot", _CLOUD_BGR["kidnap"], -1),
               ("particles: reinit", "dot", _CLOUD_BGR["reinit"], -1),
               ("particles: recovered", "dot", _CLOUD_BGR["recovered"], -1)]
    entries += [(f"{name} cone", "dot", bgr, -1) for name, bgr in _CONE_BGR.items()]
    width = max(cv.img.shape[1], 900)
    per_row = max(1, width // 175)
    rows = (len(entries) + per_row - 1) // per_row
    band_h = 30 + rows * 20 + 6
    out = np.full((band_h + cv.img.shape[0], width, 3), 255, np.uint8)
    out[band_h:, :cv.img.shape[1]] = cv.img
    title = scenario.source.name if scenario.source else "scenario"
    if summary:
        title += (f"  |  {'SUCCESS' if summary.get('success') else 'FAILED'} ({summary.get('reason')})"
                  f"  sim {float(summary.get('sim_time_s', 0.0)):.1f} s  path {float(summary.get('path_length_m', 0.0)):.1f} m"
                  f"  violations {summary.get('cone_violations')}  collisions {summary.get('collisions')}"
                  f"  gates {summary.get('gates_passed')}  kidnaps {summary.get('kidnaps')}  seed {summary.get('seed')}")
    cv2.putText(out, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for i, (label, kind, bgr, th) in enumerate(entries):
        x = 8 + (i % per_row) * 175
        y = 30 + (i // per_row) * 20 + 10
        if kind == "line":
            cv2.line(out, (x, y), (x + 22, y), bgr, th, cv2.LINE_AA)
        elif kind == "box":
            cv2.rectangle(out, (x + 4, y - 6), (x + 18, y + 6), bgr, th)
        elif kind == "x":
            cv2.line(out, (x + 6, y - 5), (x + 16, y + 5), bgr, th, cv2.LINE_AA)
            cv2.line(out, (x + 6, y + 5), (x + 16, y - 5), bgr, th, cv2.LINE_AA)
        elif kind == "o":
            cv2.circle(out, (x + 11, y), 6, bgr, th, cv2.LINE_AA)
        else:
            cv2.circle(out, (x + 11, y), 5, bgr, -1, cv2.LINE_AA)
            cv2.circle(out, (x + 11, y), 5, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(out, label, (x + 28, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), out)

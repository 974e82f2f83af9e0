"""The run folder of a simulated mission (shared/SPEC.md section 3) and its writer.

:class:`RunRecorder` streams ``trajectory.csv`` (true pose every sim step), ``obstacles.csv``
(moving obstacles every sim step), ``events.jsonl`` and ``ticks.jsonl`` (compact: each line only
what changed since the line before, :class:`TickDelta`; :func:`merge_ticks` reads it) to disk while the run
goes on, writes ``scenario.yaml`` (map path absolute, seed filled in) at the start, and at
:meth:`RunRecorder.finish` judges the run (mission.judge), writes ``summary.json`` and draws
``mission.png`` (mission.drawing). Besides the SPEC files it writes ``estimate.csv`` (the estimated pose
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

from mission.drawing import draw_mission
from mission.judge import JUMP_M, OBSTACLES_HEADER, TRAJECTORY_HEADER, Verdict, judge_run, read_csv_table
from mission.runner import Reason
from mission.scenario import Scenario, scenario_to_yaml
from planning.geometry import Pose2D

#: summary.json keys in SPEC order; extra keys follow them.
SUMMARY_KEYS = ("success", "reason", "sim_time_s", "wall_time_s", "path_length_m", "collisions",
                "cone_violations", "gates_total", "gates_passed", "gates_skipped_by_kidnap", "kidnaps", "ticks",
                "seed")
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


#: the parts of a tick record (MissionRunner.tick_record) written only when they changed
TICK_DELTA_KEYS = ("status", "blackboard")


class TickDelta:
    """Compact tick records for ``ticks.jsonl``: every record keeps ``t`` and ``tick``; of
    ``status`` (node name -> status) and ``blackboard`` (key -> value) it keeps only the
    entries that differ from the previous record, and ``active_branch`` only when it changed
    (the first record is complete). A full record is a delta that changes everything, so
    :func:`merge_ticks` reads both forms."""

    def __init__(self) -> None:
        self._last: dict = {}

    def compact(self, tick: dict) -> dict:
        last = self._last
        out = {}
        for key, value in tick.items():
            if key in TICK_DELTA_KEYS and isinstance(value, dict):
                before = last.get(key)
                if before is None:
                    out[key] = value
                else:
                    changed = {k: v for k, v in value.items() if k not in before or before[k] != v}
                    if changed:
                        out[key] = changed
            elif key in ("t", "tick") or key not in last or last[key] != value:
                out[key] = value
        self._last = tick
        return out


def merge_ticks(state: dict, record: dict) -> dict:
    """``state`` (the tree as it stood) updated by one ``ticks.jsonl`` record, full or compact."""
    out = dict(state)
    for key, value in record.items():
        if key in TICK_DELTA_KEYS and isinstance(value, dict):
            out[key] = {**state.get(key, {}), **value}
        else:
            out[key] = value
    return out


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
        self._tick_delta = TickDelta()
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
        """One tree tick (``t``, ``tick``, node statuses, active branch, blackboard values),
        written compactly (:func:`compact_tick`: only what changed since the last tick).
        Every stream is flushed here, so a killed run loses at most one tick's records."""
        self._ticks.write(_dumps(self._tick_delta.compact(tick)) + "\n")
        self.ticks += 1
        self.flush()

    def flush(self) -> None:
        """Hand every stream's buffered lines to the operating system."""
        if not self._closed:
            for fh in (self._traj, self._obs, self._events, self._ticks, self._estf):
                fh.flush()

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

    def finish(self, summary: dict, judge: Optional[bool] = None, wall_start: Optional[float] = None) -> dict:
        """Close the streams, write summary.json (SPEC keys first, extras after) and mission.png.

        ``judge``: judge the run from the written trajectory.csv / obstacles.csv (mission.judge)
        and take ``collisions``, ``cone_violations`` and ``gates_passed`` from it, adding its
        events to events.jsonl (the caller's differing values are kept as ``sim_*`` extras).
        None (default): judge only when the summary lacks one of those three keys; a caller
        that judged already and recorded the judge's events (``source: "judge"``) is trusted.
        Missing ``path_length_m``, ``ticks``, ``seed``, ``kidnaps``, ``sim_time_s`` and
        ``wall_time_s`` are filled in. events.jsonl ends up in time order (stable).
        ``wall_start``: ``time.perf_counter()`` at the run's start; ``wall_time_s`` is then
        the whole run's, mission.png included (it is drawn before summary.json is written).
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
        if self.draw:
            draw_mission(self.out_dir / "mission.png", self.scenario, self.grid, traj,
                         np.asarray(self._est, dtype=float).reshape(-1, 2), obst, self._plans,
                         self._waypoints, marks, out, clouds=self._clouds,
                         tracks=[dict(v, id=k) for k, v in sorted(self._tracks.items()) if "x" in v])
        if wall_start is not None:
            out["wall_time_s"] = round(time.perf_counter() - wall_start, 3)
        tmp = self.out_dir / ".summary.json.tmp"
        tmp.write_text(json.dumps(out, indent=2, default=_json_default) + "\n", encoding="utf-8")
        tmp.replace(self.out_dir / "summary.json")  # never a half-written summary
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
            "gates_total": 0,
            "gates_passed": 0,
            "gates_skipped_by_kidnap": 0,
            "kidnaps": sum(1 for k in self.scenario.kidnaps if k.at <= (traj[-1, 0] if len(traj) else 0.0)),
            "ticks": self.ticks,
            "seed": int(self.scenario.seed),
        }
        judged = {}
        if verdict is not None:
            judged = {"collisions": verdict.collisions, "cone_violations": verdict.cone_violations,
                      "gates_total": verdict.gates_total, "gates_passed": verdict.gates_passed,
                      "gates_skipped_by_kidnap": verdict.gates_skipped_by_kidnap}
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

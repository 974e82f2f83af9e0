"""Relocalization after kidnaps through the REAL mission tree and simulator (MCL localization).

    python benchmarks/bench_relocalization_tree.py                       # 100 trials per map
    python benchmarks/bench_relocalization_tree.py --trials 10 --jobs 2  # a quick look
    python benchmarks/bench_relocalization_tree.py --maps default --kind silent
    python benchmarks/bench_relocalization_tree.py --diem PATH/diem_map.yaml --keep runs/reloc
    python benchmarks/bench_relocalization_tree.py --kind person --trials 50   # no kidnap at all

Each trial is a short scenario run by ``mission.sim.run.run_scenario`` (``cone-mission sim``
with its defaults: MCL localization, the simulator's odometry noise alpha1-4 = 0.2 with its
variance growing linearly with the motion (``--odom-segment-m`` to make it harsher), lidar
sigma 0.03 m; no cones, no obstacles): the robot starts at the map's mission start and drives
towards its goal; at a random time between 5 and 10 s it is kidnapped to a random free pose
(clearance >= 0.4 m, in the start's connected free space, random heading), either *sensed*
(lifted for 3 s with the kidnap flag) or *silent* (moved instantly, no flag: the health value
must notice). The tree then does what it always does (kidnap guard, relocalize branch, then the
mission goes on). A trial stops once the estimate is relocalized and the tree has released its
relocalization latch, or 60 s after set-down (``run_scenario(..., RunOptions(stop_when=...))``).

Measured afterwards from the run folder (``trajectory.csv``: true pose; ``estimate.csv``:
estimated pose and the backend's ``localized`` verdict, every 0.05 s step):

* time to relocalize: from set-down (end of the lift; the teleport for a silent kidnap) to
  the start of the first stretch of at least ``--hold`` s (1 s) in which the estimate's
  position error is < 0.2 m and its yaw error < 10 deg;
* the success rate within 30 s (default map; target >= 95 %) and 60 s (DIEM; >= 90 %), the
  time distribution (median, p90, max) overall and per kind;
* health exceptions: trials in which the health verdict said *localized* while the position
  error exceeded 0.5 m after the loss was noticed (the verdict had once said "not localized"
  since set-down), and silent kidnaps never noticed at all; the detection delay of silent
  kidnaps (set-down -> first "not localized") and the time with "localized" and error > 0.5 m
  before detection are printed too.

* lies: trials in which the tree's relocalize branch reported "relocalized" while the position
  error then stayed above ``BAD_M`` (0.5 m) for more than ``LIE_S`` (5 s) (target: 0);
* ``--kind person``: no kidnap; a person (a 0.25 m disc at ``PERSON_SPEED`` 0.3 m/s) crosses the
  robot's way, ping-pong, 1.5-3.5 m ahead of its start, for ``PERSON_RUN_S`` (40 s) of the
  mission; counted are false losses: trials with any step where the health verdict said *not
  localized* while the estimate was within ``CLOSE_M`` (0.15 m) and ``CLOSE_YAW`` (3 deg) of the
  truth (target: 0).

Sim time only (wall time is printed for information, with the machine). The DIEM map is
``<repo>/../shared/maps/diem_map.yaml`` (``--diem`` to point elsewhere); skipped with a
message when absent.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_mcl import machine  # noqa: E402
from mission.scenario import Kidnap, Obstacle, Scenario, default_scenario  # noqa: E402
from planning.geometry import Pose2D, wrap_angle  # noqa: E402

POS_TOL_M = 0.2
YAW_TOL_RAD = math.radians(10.0)
BAD_M = 0.5
LIFT_S = 3.0
MAX_AFTER_S = 60.0
LANDING_CLEARANCE_M = 0.4
LIE_S = 5.0
CLOSE_M = 0.15
CLOSE_YAW = math.radians(3.0)
PERSON_SPEED = 0.3
PERSON_RUN_S = 40.0
DIEM_START = Pose2D(-19.5, 0.0, 0.0)          # the seed's mission (path_config.txt)
DIEM_GOAL = Pose2D(11.8, -9.81, 0.0)


@dataclasses.dataclass(frozen=True)
class Trial:
    map_name: str
    map_path: Optional[str]
    index: int
    seed: int
    sensed: bool
    kidnap_at: float
    to: tuple[float, float, float]
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    person: Optional[tuple[float, float, float, float]] = None   # from (x, y) to (x, y), no kidnap


# ------------------------------------------------------------------------------ trials
def landing_cells(grid, start: Pose2D) -> np.ndarray:
    """(N, 2) centres of coarse cells with clearance >= LANDING_CLEARANCE_M that lie in the
    start's connected free space (8-connected on the generator's passable grid)."""
    import cv2

    from planning.freespace import FreeSpace

    fs = FreeSpace(grid)
    n, labels = cv2.connectedComponents(fs.passable.astype(np.uint8), connectivity=8)
    sx, sy = fs.to_coarse(start.x, start.y)
    lab = labels[sy, sx]
    if lab == 0:
        raise SystemExit(f"the start {start} is not in free space")
    iy, ix = np.nonzero(labels == lab)
    cx, cy = fs.coarse_centre(ix, iy)
    xy = np.stack([cx, cy], axis=1)
    return xy[fs.clearance_at(xy) >= LANDING_CLEARANCE_M]


def make_trials(map_name: str, map_path: Optional[str], grid, start: Pose2D, goal: Pose2D, n: int,
                base_seed: int, kind: str) -> list[Trial]:
    if kind == "person":
        return person_trials(map_name, map_path, grid, start, goal, n, base_seed)
    cells = landing_cells(grid, start)
    out = []
    for i in range(n):
        rng = np.random.default_rng([base_seed, 0 if map_name == "default" else 1, i])
        x, y = cells[rng.integers(len(cells))] + rng.uniform(-0.05, 0.05, 2)
        yaw = float(rng.uniform(-math.pi, math.pi))
        sensed = {"sensed": True, "silent": False}.get(kind, bool(i % 2 == 0))
        out.append(Trial(map_name, map_path, i, int(rng.integers(1, 2**31 - 1)), sensed,
                         round(float(rng.uniform(5.0, 10.0)), 2), (float(x), float(y), yaw),
                         (start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw)))
    return out


def person_trials(map_name: str, map_path: Optional[str], grid, start: Pose2D, goal: Pose2D, n: int,
                  base_seed: int) -> list[Trial]:
    """A person crossing the way 1.5-3.5 m ahead of the start, from one side to the other
    (both ends in free space, 0.3 m clear of walls)."""
    from localization.field import DistanceField

    field = DistanceField(grid)
    out = []
    for i in range(n):
        rng = np.random.default_rng([base_seed, 2 if map_name == "default" else 3, i])
        for _ in range(200):
            ahead, side, drift = rng.uniform(1.5, 3.5), rng.uniform(0.8, 2.0), rng.uniform(-0.5, 0.5)
            c, s_ = math.cos(start.yaw), math.sin(start.yaw)
            a = (start.x + c * ahead - s_ * side, start.y + s_ * ahead + c * side)
            b = (start.x + c * (ahead + drift) + s_ * side, start.y + s_ * (ahead + drift) - c * side)
            if rng.random() < 0.5:
                a, b = b, a
            xs, ys = np.array([a[0], b[0]]), np.array([a[1], b[1]])
            if np.all(field.is_free(xs, ys)) and np.all(field.distance(xs, ys) >= 0.3):
                break
        out.append(Trial(map_name, map_path, i, int(rng.integers(1, 2**31 - 1)), False, -1.0,
                         (start.x, start.y, start.yaw), (start.x, start.y, start.yaw),
                         (goal.x, goal.y, goal.yaw), (a[0], a[1], b[0], b[1])))
    return out


def scenario_of(t: Trial) -> Scenario:
    base = default_scenario()
    if t.person is not None:
        x0, y0, x1, y1 = t.person
        return dataclasses.replace(
            base, map_path=None if t.map_path is None else Path(t.map_path), start=Pose2D(*t.start),
            goal=Pose2D(*t.goal), cones=[], kidnaps=[],
            obstacles=[Obstacle(circle=(x0, y0, 0.25), path=((x1, y1),), speed=PERSON_SPEED)],
            time_limit=PERSON_RUN_S, seed=t.seed, source=Path(f"person-{t.map_name}-{t.index:03d}.yaml"))
    set_down = t.kidnap_at + (LIFT_S if t.sensed else 0.0)
    return dataclasses.replace(
        base, map_path=None if t.map_path is None else Path(t.map_path), start=Pose2D(*t.start),
        goal=Pose2D(*t.goal), cones=[], obstacles=[],
        kidnaps=[Kidnap(at=t.kidnap_at, to=Pose2D(*t.to), sensed=t.sensed, lift_s=LIFT_S if t.sensed else 0.0)],
        time_limit=set_down + MAX_AFTER_S + 1.0, seed=t.seed,
        source=Path(f"reloc-{t.map_name}-{t.index:03d}.yaml"))


# ------------------------------------------------------------------------------ one run
def _stop_predicate(set_down: float, hold: float):
    """Stop once relocalized (live check, for stopping only) and the tree released its latch,
    or MAX_AFTER_S after set-down."""
    from behaviours import blackboard

    state = {"ok_since": None, "latched": False}

    def stop(backend) -> bool:
        t = backend.time
        if t < set_down:
            return False
        if t > set_down + MAX_AFTER_S:
            return True
        if blackboard.read("relocalization_needed") or blackboard.read("lost"):
            state["latched"] = True
        est = backend.pose_estimate()
        tp = backend.true_pose
        ok = est is not None and (math.hypot(est.pose.x - tp.x, est.pose.y - tp.y) < POS_TOL_M
                                  and abs(wrap_angle(est.pose.yaw - tp.yaw)) < YAW_TOL_RAD)
        if not ok:
            state["ok_since"] = None
            return False
        if state["ok_since"] is None:
            state["ok_since"] = t
        released = not (blackboard.read("relocalization_needed") or blackboard.read("lost"))
        return t - state["ok_since"] >= hold and released
    return stop


def read_run(run_dir: Path) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    from mission.judge import TRAJECTORY_HEADER, read_csv_table

    traj = read_csv_table(run_dir / "trajectory.csv", TRAJECTORY_HEADER)
    est = np.genfromtxt(run_dir / "estimate.csv", delimiter=",", names=True, dtype=float)
    est = np.stack([est[k] for k in ("t", "est_x", "est_y", "est_yaw", "health", "localized")], axis=1)
    events = [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines() if line]
    return traj, est.reshape(-1, 6), events


def measure(traj: np.ndarray, est: np.ndarray, events: list[dict], sensed: bool, hold: float) -> dict:
    """The trial's numbers from the run folder's true and estimated poses (see module doc)."""
    kind = "kidnap_end" if sensed else "kidnap"
    set_down = next(float(e["t"]) for e in events if e["type"] == kind)
    # pair each estimate row with the true pose of the same step (both written every step)
    ti = {round(t, 4): i for i, t in enumerate(traj[:, 0])}
    rows = [(i, ti.get(round(t, 4))) for i, t in enumerate(est[:, 0])]
    rows = [(i, j) for i, j in rows if j is not None]
    e = est[[i for i, _ in rows]]
    tr = traj[[j for _, j in rows]]
    after = e[:, 0] >= set_down - 1e-9
    e, tr = e[after], tr[after]
    t = e[:, 0]
    err_xy = np.hypot(e[:, 1] - tr[:, 1], e[:, 2] - tr[:, 2])
    err_yaw = np.abs((e[:, 3] - tr[:, 3] + np.pi) % (2 * np.pi) - np.pi)
    good = (err_xy < POS_TOL_M) & (err_yaw < YAW_TOL_RAD)
    localized = e[:, 5] > 0.5
    reloc = None
    start = None
    for k in range(len(t)):
        if good[k]:
            if start is None:
                start = t[k]
            if t[k] - start >= hold - 1e-9:
                reloc = start - set_down
                break
        else:
            start = None
    not_loc = np.nonzero(~localized)[0]
    detected_at = float(t[not_loc[0]]) if len(not_loc) else None
    bad = localized & (err_xy > BAD_M)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    if detected_at is None:
        exception_s = float(bad.sum() * dt)
        before_s = 0.0
    else:
        exception_s = float((bad & (t > detected_at)).sum() * dt)
        before_s = float((bad & (t <= detected_at)).sum() * dt)
    tree_done = [float(ev["t"]) - set_down for ev in events
                 if ev["type"] == "relocalized" and "attempts" in ev and float(ev["t"]) >= set_down]
    lie_s = longest_bad_after(t, err_xy, [d + set_down for d in tree_done])
    return {"set_down": set_down, "time_s": reloc, "sensed": sensed,
            "detected_after_s": None if detected_at is None else detected_at - set_down,
            "undetected": bool(detected_at is None and bad.any()),
            "exception_s": exception_s, "bad_before_detection_s": before_s,
            "tree_relocalized_s": tree_done[0] if tree_done else None, "lie_s": lie_s,
            "max_err_when_localized_after_detection_m": float(err_xy[localized & (t > (detected_at or t[-1] + 1))].max())
            if detected_at is not None and (localized & (t > detected_at)).any() else 0.0}


def longest_bad_after(t: np.ndarray, err_xy: np.ndarray, reported: list) -> float:
    """Longest stretch (s) with position error > BAD_M that starts at or after one of the
    ``reported`` "relocalized" times (before the error first drops below it again)."""
    worst = 0.0
    for tr in reported:
        k = int(np.searchsorted(t, tr))
        if k >= len(t) or err_xy[k] <= BAD_M:
            continue
        end = k
        while end < len(t) and err_xy[end] > BAD_M:
            end += 1
        worst = max(worst, float(t[min(end, len(t) - 1)] - t[k]))
    return worst


def measure_person(traj: np.ndarray, est: np.ndarray) -> dict:
    """False losses of a trial without a kidnap: steps 'not localized' while the estimate is
    within CLOSE_M and CLOSE_YAW of the truth."""
    ti = {round(t, 4): i for i, t in enumerate(traj[:, 0])}
    rows = [(i, ti.get(round(t, 4))) for i, t in enumerate(est[:, 0])]
    rows = [(i, j) for i, j in rows if j is not None]
    e, tr = est[[i for i, _ in rows]], traj[[j for _, j in rows]]
    err_xy = np.hypot(e[:, 1] - tr[:, 1], e[:, 2] - tr[:, 2])
    err_yaw = np.abs((e[:, 3] - tr[:, 3] + np.pi) % (2 * np.pi) - np.pi)
    close = (err_xy < CLOSE_M) & (err_yaw < CLOSE_YAW)
    false_lost = close & (e[:, 5] < 0.5)
    dt = float(np.median(np.diff(e[:, 0]))) if len(e) > 1 else 0.05
    return {"false_lost_s": float(false_lost.sum() * dt), "min_health": float(e[:, 4].min()),
            "max_err_m": float(err_xy.max()), "time_s": 0.0, "sensed": False, "undetected": False,
            "exception_s": 0.0, "detected_after_s": None, "bad_before_detection_s": 0.0,
            "tree_relocalized_s": None, "lie_s": 0.0}


def run_trial(args: tuple) -> dict:
    trial, hold, keep, segment_m = args
    from mission.sim.params import OdometryParams, SimParams
    from mission.sim.run import RunOptions, run_scenario

    scenario = scenario_of(trial)
    set_down = trial.kidnap_at + (LIFT_S if trial.sensed else 0.0)
    tmp = Path(tempfile.mkdtemp(prefix="reloc-"))
    out = (Path(keep) if keep else tmp) / f"{trial.map_name}-{trial.index:03d}"
    wall = time.perf_counter()
    try:
        params = SimParams() if segment_m is None else SimParams(odom=OdometryParams(segment_m=segment_m))
        stop = None if trial.person is not None else _stop_predicate(set_down, hold)
        summary = run_scenario(scenario, RunOptions(out_dir=out, stop_when=stop, params=params))
        traj, est, events = read_run(out)
        row = measure_person(traj, est) if trial.person is not None else measure(traj, est, events, trial.sensed, hold)
    except Exception as err:  # a crashed trial is a failed trial, reported
        summary = {"reason": "error"}
        row = {"time_s": None, "sensed": trial.sensed, "error": repr(err), "undetected": False,
               "exception_s": 0.0, "detected_after_s": None, "bad_before_detection_s": 0.0,
               "tree_relocalized_s": None}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    row.update(map=trial.map_name, index=trial.index, seed=trial.seed, reason=summary.get("reason"),
               to=trial.to, wall_s=time.perf_counter() - wall,
               collisions=summary.get("collisions"), sim_time_s=summary.get("sim_time_s"))
    return row


# ------------------------------------------------------------------------------ report
def dist(values) -> str:
    v = _values(values)
    if not v:
        return "-"
    return f"median {_median(v):5.1f} s  p90 {_p90(v):5.1f} s  max {_max(v):5.1f} s  (n={len(v)})"


def report_person(name: str, rows: list[dict], wall: float) -> dict:
    n = len(rows)
    false = [r for r in rows if r.get("false_lost_s", 0.0) > 0.0]
    print(f"\n== {name}: {n} trials of a person crossing the way, no kidnap, {wall:.0f} s wall ==")
    print(f"false 'lost' (not localized while within {CLOSE_M} m and {math.degrees(CLOSE_YAW):.0f} deg of the "
          f"truth): {len(false)} trial(s) (target 0)")
    for r in false[:10]:
        print(f"    trial {r['index']} (seed {r['seed']}): {r['false_lost_s']:.1f} s, min health {r['min_health']:.2f}")
    print(f"  min health: {dist(r.get('min_health') for r in rows).replace(' s', '')}")
    print(f"  max position error: {dist(r.get('max_err_m') for r in rows).replace(' s', ' m')}")
    ended: dict = {}
    for r in rows:
        ended[r.get("reason")] = ended.get(r.get("reason"), 0) + 1
    print(f"  runs ended by: {ended}")
    return {"map": name, "trials": n, "false_lost": len(false),
            "contact": sum(1 for r in rows if r.get("collisions")),
            "min_health_median": _median(r.get("min_health") for r in rows),
            "max_err_max": _max(r.get("max_err_m") for r in rows)}


def _values(values) -> list:
    return [float(v) for v in values if v is not None]


def _median(values) -> Optional[float]:
    v = _values(values)
    return float(np.median(v)) if v else None


def _max(values) -> Optional[float]:
    v = _values(values)
    return max(v) if v else None


def _p90(values) -> Optional[float]:
    v = _values(values)
    return float(np.percentile(v, 90)) if v else None


def report(name: str, rows: list[dict], within: float, target: float, wall: float) -> dict:
    n = len(rows)

    def rate(sub, w):
        return sum(1 for r in sub if r["time_s"] is not None and r["time_s"] <= w) / max(len(sub), 1)

    ok = rate(rows, within)
    print(f"\n== {name}: {n} trials ({sum(r['sensed'] for r in rows)} sensed, "
          f"{sum(not r['sensed'] for r in rows)} silent), {wall:.0f} s wall ==")
    print(f"relocalized (err < {POS_TOL_M} m and < {math.degrees(YAW_TOL_RAD):.0f} deg for {ARGS.hold:.0f} s, "
          f"from set-down) within {within:.0f} s: {100 * ok:.1f} %  (target >= {100 * target:.0f} %: "
          f"{'met' if ok >= target else 'NOT met'})")
    other = 60.0 if within < 60.0 else 30.0
    print(f"  within {other:.0f} s: {100 * rate(rows, other):.1f} %")
    for label, sub in (("sensed", [r for r in rows if r["sensed"]]), ("silent", [r for r in rows if not r["sensed"]])):
        if sub:
            print(f"  {label:6s}: within {within:.0f} s {100 * rate(sub, within):5.1f} %   time {dist(r['time_s'] for r in sub)}")
    print(f"  all   : time {dist(r['time_s'] for r in rows)}")
    print(f"  tree's relocalize branch done after set-down: {dist(r['tree_relocalized_s'] for r in rows)}")
    silent = [r for r in rows if not r["sensed"]]
    if silent:
        print(f"  silent kidnaps noticed (health 'not localized') after: {dist(r['detected_after_s'] for r in silent)}; "
              f"'localized' with error > {BAD_M} m before that: {dist(r['bad_before_detection_s'] for r in silent)}")
    exc = [r for r in rows if r["exception_s"] > 0.0]
    und = [r for r in rows if r["undetected"]]
    print(f"health exceptions ('localized' while error > {BAD_M} m, after the loss was noticed): "
          f"{len(exc) - len(und)} trial(s); kidnaps never noticed: {len(und)}")
    for r in exc[:10]:
        print(f"    trial {r['index']} ({'sensed' if r['sensed'] else 'silent'}, seed {r['seed']}): "
              f"{r['exception_s']:.1f} s{' (never noticed)' if r['undetected'] else ''}")
    fails = [r for r in rows if r["time_s"] is None or r["time_s"] > within]
    reasons: dict = {}
    for r in fails:
        reasons[r.get("reason")] = reasons.get(r.get("reason"), 0) + 1
    if fails:
        print(f"  not relocalized within {within:.0f} s: {len(fails)} (run ended by: {reasons})")
        for r in fails[:10]:
            took = "never" if r["time_s"] is None else f"after {r['time_s']:.1f} s"
            print(f"    trial {r['index']} ({'sensed' if r['sensed'] else 'silent'}, seed {r['seed']}, to "
                  f"({r['to'][0]:.2f}, {r['to'][1]:.2f}, {math.degrees(r['to'][2]):.0f} deg)): {took}, "
                  f"run ended {r.get('reason')}{' ' + r['error'] if 'error' in r else ''}")
    ended: dict = {}
    for r in rows:
        ended[r.get("reason")] = ended.get(r.get("reason"), 0) + 1
    print(f"  runs ended by: {ended}  (stopped = relocalized and the tree went back to its mission, or "
          f"{MAX_AFTER_S:.0f} s after set-down; localization_lost = the relocalize branch gave up)")
    gave_up = [r for r in rows if r.get("reason") == "localization_lost"]
    for r in gave_up[:10]:
        took = "never" if r["time_s"] is None else f"{r['time_s']:.1f} s"
        print(f"    trial {r['index']} ({'sensed' if r['sensed'] else 'silent'}, seed {r['seed']}, to "
              f"({r['to'][0]:.2f}, {r['to'][1]:.2f}, {math.degrees(r['to'][2]):.0f} deg)): estimate right after "
              f"{took}, but the health verdict never said localized: the mission ended localization_lost")
    lies = [r for r in rows if r.get("lie_s", 0.0) > LIE_S]
    print(f"lies (tree said 'relocalized', error then > {BAD_M} m for > {LIE_S:.0f} s): {len(lies)} trial(s) (target 0)")
    for r in lies[:10]:
        print(f"    trial {r['index']} ({'sensed' if r['sensed'] else 'silent'}, seed {r['seed']}): {r['lie_s']:.1f} s")
    errors = [r for r in rows if "error" in r]
    if errors:
        print(f"  trials that raised: {len(errors)}")
    collided = [r for r in rows if r.get("collisions")]
    if collided:
        print(f"  trials with a contact: {len(collided)}")
    times = [r["time_s"] for r in rows]
    return {"map": name, "trials": n, "rate": ok, "within_s": within, "target": target,
            "exceptions": len(exc) - len(und), "undetected": len(und), "gave_up": len(gave_up),
            "lies": len(lies), "contact": len(collided), "sensed": sum(r["sensed"] for r in rows),
            "time_median": _median(times), "time_p90": _p90(times), "time_max": _max(times),
            "noticed_median": _median(r["detected_after_s"] for r in silent),
            "noticed_max": _max(r["detected_after_s"] for r in silent)}


def _num(v: Optional[float], fmt: str = "{:.1f}") -> str:
    return "-" if v is None else fmt.format(v)


def readme_table(kind: str, results: list[dict]) -> tuple[str, list[tuple[str, bool]]]:
    """The README's table for one run of this script and its target checks."""
    head = "| | " + " | ".join(r["map"] for r in results) + " |\n|---|" + "---|" * len(results) + "\n"

    def row(label: str, cells) -> str:
        return f"| {label} | " + " | ".join(cells) + " |\n"

    if kind == "person":
        body = (row("trials (a person crossing the way 1.5-3.5 m ahead, no kidnap)", [str(r["trials"]) for r in results])
                + row(f"false 'lost' (within {CLOSE_M} m and {math.degrees(CLOSE_YAW):.0f} deg of the truth)",
                      [str(r["false_lost"]) for r in results])
                + row("min health, median over trials", [_num(r["min_health_median"], "{:.2f}") for r in results])
                + row("max position error (m)", [_num(r["max_err_max"], "{:.2f}") for r in results])
                + row("trials with contact", [str(r["contact"]) for r in results]))
        checks = [(f"{r['map']}: 0 false lost", r["false_lost"] == 0) for r in results]
        return head + body, checks
    body = (row("trials (sensed / silent)", [f"{r['sensed']} / {r['trials'] - r['sensed']}" for r in results])
            + row("relocalized in time", [f"{100 * r['rate']:.0f} % within {r['within_s']:.0f} s "
                                          f"(target >= {100 * r['target']:.0f} %)" for r in results])
            + row("time median / p90 / max (s)", [f"{_num(r['time_median'])} / {_num(r['time_p90'])} / "
                                                  f"{_num(r['time_max'])}" for r in results])
            + row("silent kidnap noticed after, median / max (s)",
                  [f"{_num(r['noticed_median'])} / {_num(r['noticed_max'])}" for r in results])
            + row(f"health 'localized' while error > {BAD_M} m (after detection)",
                  [str(r["exceptions"]) for r in results])
            + row("kidnaps never noticed", [str(r["undetected"]) for r in results])
            + row("relocalize branch gave up", [str(r["gave_up"]) for r in results])
            + row(f"lies ('relocalized', then error > {BAD_M} m for > {LIE_S:.0f} s)", [str(r["lies"]) for r in results])
            + row("trials with contact", [str(r["contact"]) for r in results]))
    checks = [(f"{r['map']}: relocalized >= {100 * r['target']:.0f} %", r["rate"] >= r["target"]) for r in results]
    checks += [(f"{r['map']}: 0 lies", r["lies"] == 0) for r in results]
    return head + body, checks


def write_readme(path: str, kind: str, results: list[dict]) -> None:
    """Write this run's table into ``path`` between the ``relocalization-tree`` (kidnaps) or
    ``relocalization-person`` markers."""
    from benchmarks._readme import replace_section, section_body

    name = "relocalization-person" if kind == "person" else "relocalization-tree"
    table, checks = readme_table(kind, results)
    cmd = (f"benchmarks/bench_relocalization_tree.py --kind {kind} --trials {ARGS.trials} --maps {ARGS.maps} "
           f"--jobs {ARGS.jobs} --seed {ARGS.seed}")
    text = Path(path).read_text()
    Path(path).write_text(replace_section(text, name, section_body(machine(), f"{cmd}\n{table}", checks)))
    print(f"wrote the {name} section of {path}")


ARGS = argparse.Namespace(hold=1.0)


def main(argv=None) -> int:
    global ARGS
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100, help="trials per map (default 100)")
    ap.add_argument("--maps", default="default,diem", help="comma list of default, diem")
    ap.add_argument("--diem", default=str(ROOT.parent / "shared" / "maps" / "diem_map.yaml"),
                    help="DIEM map YAML (default <repo>/../shared/maps/diem_map.yaml)")
    ap.add_argument("--kind", choices=("mixed", "sensed", "silent", "person"), default="mixed",
                    help="kidnap kind: mixed = sensed and silent alternately (default); person = no "
                         "kidnap, a person crossing the way (false losses)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--seed", type=int, default=1, help="base seed of the trials")
    ap.add_argument("--hold", type=float, default=1.0, help="s the error must stay under the tolerance")
    ap.add_argument("--keep", metavar="DIR", help="keep every trial's run folder under DIR")
    ap.add_argument("--json", metavar="FILE", help="write every trial's row to FILE")
    ap.add_argument("--readme", metavar="README.md",
                    help="write the table into README.md between <!-- relocalization-tree:begin/end --> "
                         "(kidnaps) or <!-- relocalization-person:begin/end --> (--kind person)")
    ap.add_argument("--odom-segment-m", type=float, default=None, metavar="M",
                    help="the simulator's odometry noise segment (OdometryParams.segment_m; default its "
                         "1e-5): 0.25 gives AMCL's alpha model over update_min_d = 0.25 m segments")
    ARGS = ap.parse_args(argv)
    from planning.maps import default_map_path, load_map

    print(f"machine: {machine()}")
    from mission.sim.params import SimParams
    sp = SimParams()
    seg = sp.odom.segment_m if ARGS.odom_segment_m is None else ARGS.odom_segment_m
    print(f"jobs: {ARGS.jobs}; sim: MCL localization, odometry alpha1-4 {sp.odom.alpha1:g}/{sp.odom.alpha2:g}/"
          f"{sp.odom.alpha3:g}/{sp.odom.alpha4:g} (segment {seg:g} m), lidar sigma {sp.lidar.sigma:g} m, "
          f"seed {ARGS.seed}, kidnaps {ARGS.kind}")
    plans = []
    for name in [m.strip() for m in ARGS.maps.split(",") if m.strip()]:
        if name == "default":
            sc = default_scenario()
            grid = load_map(default_map_path())
            plans.append((name, None, grid, sc.start, sc.goal, 30.0, 0.95))
        elif name == "diem":
            path = Path(ARGS.diem)
            if not path.is_file():
                print(f"\n== diem: skipped: {path} not found (the shared data lives beside the checkout) ==")
                continue
            plans.append((name, str(path.resolve()), load_map(path), DIEM_START, DIEM_GOAL, 60.0, 0.90))
        else:
            raise SystemExit(f"unknown map {name!r} (default, diem)")
    results, all_rows = [], []
    for name, path, grid, start, goal, within, target in plans:
        trials = make_trials(name, path, grid, start, goal, ARGS.trials, ARGS.seed, ARGS.kind)
        t0 = time.perf_counter()
        rows = []
        work = [(t, ARGS.hold, ARGS.keep, ARGS.odom_segment_m) for t in trials]
        # spawn, not fork: a child forked while OpenCV / OpenBLAS threads of the parent hold a
        # lock can hang for ever
        ctx = mp.get_context("spawn")
        with ctx.Pool(max(1, ARGS.jobs)) as pool:
            for row in pool.imap_unordered(run_trial, work):
                rows.append(row)
                done = len(rows)
                ok = sum(1 for r in rows if r["time_s"] is not None and r["time_s"] <= within)
                tt = "never" if row["time_s"] is None else f"{row['time_s']:.1f} s"
                print(f"[{name} {done:3d}/{len(trials)}] trial {row['index']:3d} "
                      f"{'sensed' if row['sensed'] else 'silent'}: relocalized {tt:>8s}  "
                      f"(ok so far {ok}/{done}; {row['wall_s']:.1f} s wall, "
                      f"{time.perf_counter() - t0:.0f} s total)", flush=True)
        rows.sort(key=lambda r: r["index"])
        all_rows.extend(rows)
        if ARGS.kind == "person":
            results.append(report_person(name, rows, time.perf_counter() - t0))
        else:
            results.append(report(name, rows, within, target, time.perf_counter() - t0))
    if ARGS.json:
        Path(ARGS.json).write_text(json.dumps(all_rows, indent=1, default=float) + "\n")
    if ARGS.readme:
        write_readme(ARGS.readme, ARGS.kind, results)
    if ARGS.kind == "person":
        print("\nsummary: " + "; ".join(f"{r['map']}: {r['trials']} person trials, false lost {r['false_lost']}"
                                       for r in results))
        return 0
    print("\nsummary: " + "; ".join(f"{r['map']}: {100 * r['rate']:.1f} % within {r['within_s']:.0f} s "
                                   f"({r['trials']} trials), health exceptions {r['exceptions']}, "
                                   f"never noticed {r['undetected']}, relocalize branch gave up {r['gave_up']}, "
                                   f"lies {r['lies']}"
                                   for r in results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""One simulated mission: the scenario's world, the simulated TurtleBot4 and the mission tree.

The loop advances the simulator in fixed steps of sim time and ticks the tree every
``1 / tick_rate_hz`` of sim time; nothing reads the wall clock except the reported
``wall_time_s`` and the optional real-time pacing. Same scenario + seed => identical
``trajectory.csv``.
"""
from __future__ import annotations

import dataclasses
import functools
import sys
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from behaviours.config import MissionConfig
from mission.runner import MissionRunner, Reason
from mission.scenario import Scenario

Progress = Callable[[dict], None]


def mission_config_for(scenario: Scenario, base: Optional[MissionConfig] = None) -> MissionConfig:
    """The mission config of a scenario: its start and goal on top of ``base`` (defaults)."""
    base = base or MissionConfig()
    return dataclasses.replace(base, start=scenario.start, goal=scenario.goal)


def load_grid(scenario: Scenario):
    from planning.maps import default_map_path, load_map

    return load_map(scenario.map_path or default_map_path())


def _text_progress(stream) -> Progress:
    """One line rewritten in place on a terminal; a line every 10 sim seconds otherwise."""
    tty = hasattr(stream, "isatty") and stream.isatty()
    last = [-1e9]

    def show(p: dict) -> None:
        d = p["distance_to_goal"]
        text = (f"[sim {p['t']:7.1f} s] {p['branch'] or '-':<16} "
                f"goal {'?' if d is None else f'{d:5.1f}'} m  kidnaps {p['kidnaps']}  "
                f"x{p['realtime_factor']:.0f} real time")
        if tty:
            stream.write("\r" + text + "   ")
        elif p["t"] - last[0] >= 10.0:
            last[0] = p["t"]
            stream.write(text + "\n")
        else:
            return
        stream.flush()
    return show


def _camera_counts(backend) -> dict:
    """The camera's frame counters (frames, processed, dropped_busy, errors, ...) as a dict."""
    stats = getattr(getattr(backend, "camera", None), "stats", None)
    if stats is None:
        return {}
    if dataclasses.is_dataclass(stats):
        return {k: int(v) for k, v in dataclasses.asdict(stats).items()}
    return dict(stats)


def _one_opencv_thread(fn):
    """Run ``fn`` with OpenCV on one thread (restored after).

    One thread makes a run independent of the core count and is faster on the small images
    here (rendered default mission on 2 cores: 18.6 s -> 12.9 s CPU). The distance transform,
    whose single-threaded path is inexact and not even repeatable, goes through
    planning.distance.distance_transform, which snaps it to the exact values.
    """
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import cv2
        previous = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            return fn(*args, **kwargs)
        finally:
            cv2.setNumThreads(previous)
    return wrapper


@_one_opencv_thread
def run_scenario(scenario: Scenario, seed: Optional[int] = None, out_dir: Optional[str | Path] = None,
                 quiet: bool = True, progress: Optional[Progress] = None, realtime: float = 0.0,
                 show_tree: bool = False, config: Optional[MissionConfig] = None, params=None,
                 localization: Optional[str] = None, stream=None, camera: Optional[str] = None,
                 stop_when: Optional[Callable[[object], bool]] = None) -> dict:
    """Run one mission; returns the summary dict (SPEC section 3) and writes the run folder.

    realtime: pace the loop at this multiple of real time (0 = as fast as possible).
    progress: called about once per sim second with t, branch, distance_to_goal, ...
    camera: "geometric" (projected boxes) or "rendered" (rendered RGB-D frames through the
    real detector pipeline, OpenCV on one thread for the run); both on sim time, so either run
    is deterministic.
    localization, camera: override ``params.localization`` / ``params.camera_mode`` (None:
    keep the params', whose defaults are "mcl" and "geometric").
    stop_when: called with the SimBackend after every sim step; True ends the run there with
    reason ``stopped`` (experiments that need only part of a mission; None = never).
    """
    from mission.sim.backend import SimBackend
    from mission.sim.params import SimParams

    stream = stream or sys.stderr
    seed = scenario.seed if seed is None else int(seed)
    scenario = dataclasses.replace(scenario, seed=seed)
    grid = load_grid(scenario)
    params = params or SimParams()
    if localization is not None:
        params = dataclasses.replace(params, localization=localization)
    if camera is not None:
        params = dataclasses.replace(params, camera_mode=camera)
    backend = SimBackend(scenario, grid, params, seed)
    cfg = mission_config_for(scenario, config)

    recorder = None
    if out_dir is not None:
        from mission.runfolder import RunRecorder
        recorder = RunRecorder(Path(out_dir), scenario, grid)
    events: list[dict] = []

    def emit(event: dict) -> None:
        events.append(event)
        if recorder is not None:
            recorder.record_event(event)

    runner = MissionRunner(cfg, backend, emit=emit, snapshot=show_tree, grid=grid)
    if progress is None and not quiet:
        progress = _text_progress(stream)

    dt = params.dt
    steps_per_tick = max(1, int(round(runner.period / dt)))
    trajectory: list[tuple[float, float, float, float]] = []
    obstacle_rows: list[tuple[float, int, float, float, float]] = []
    wall_start = time.perf_counter()
    cpu_start = time.process_time()
    reason = Reason.RUNNING
    step = 0
    next_progress = 0.0
    kidnaps = 0
    collisions_seen = 0
    last_plan_id = None

    def record_state() -> None:
        t = backend.time
        p = backend.true_pose
        trajectory.append((t, p.x, p.y, p.yaw))
        states = backend.obstacle_states()
        for oid, ox, oy, r in states:
            obstacle_rows.append((t, oid, ox, oy, r))
        if recorder is not None:
            est = backend.pose_estimate()
            recorder.record_step(t, p, est, states)

    particles = getattr(backend.localizer, "particles", None)
    reinit_after: Optional[float] = None  # a re-initialisation asked at this time: cloud after the next scan

    def record_cloud(label: str) -> None:
        if recorder is not None and particles is not None:
            recorder.record_particles(backend.time, label, particles())

    record_state()
    while True:
        if step % steps_per_tick == 0:
            outcome = runner.tick()
            if recorder is not None:
                recorder.record_tick(runner.tick_record())
            if show_tree and runner.phase_changed:
                stream.write("\n" + runner.tree_text() + "\n")
            if outcome.done:
                reason = outcome.reason
                break
        backend.step()
        step += 1
        record_state()
        for event in backend.drain_events():
            kind = event.get("type")
            if kind == "kidnap":
                kidnaps += 1
                record_cloud("kidnap")  # where the filter believes the robot is when it is moved
            elif kind == "relocalization_started":
                reinit_after = float(event.get("t", backend.time))
            elif kind == "relocalized" and "time_to_converge_s" in event:
                record_cloud("recovered")
            if kind == "collision":
                collisions_seen += 1
            emit(event)
        scan = backend.last_scan
        if reinit_after is not None and scan is not None and scan.stamp > reinit_after + 1e-9:
            reinit_after = None
            record_cloud("reinit")
        plan = getattr(backend, "current_plan", None)
        if recorder is not None and plan is not None and id(plan) != last_plan_id:
            last_plan_id = id(plan)
            recorder.record_plan(backend.time, np.asarray(plan))
        if collisions_seen:
            reason = Reason.COLLISION_STOP
            break
        if backend.time >= scenario.time_limit:
            reason = Reason.TIME_LIMIT
            break
        if stop_when is not None and stop_when(backend):
            reason = Reason.STOPPED
            break
        if realtime > 0:
            ahead = backend.time / realtime - (time.perf_counter() - wall_start)
            if ahead > 0:
                time.sleep(ahead)
        if progress is not None and backend.time >= next_progress:
            next_progress = backend.time + 1.0
            wall = max(time.perf_counter() - wall_start, 1e-9)
            est = backend.pose_estimate()
            progress({"t": backend.time, "branch": runner.last_phase, "kidnaps": kidnaps,
                      "distance_to_goal": None if est is None else est.pose.distance_to(scenario.goal),
                      "realtime_factor": backend.time / wall})
    wall_time = time.perf_counter() - wall_start
    cpu_time = time.process_time() - cpu_start
    if progress is not None and not quiet and hasattr(stream, "isatty") and stream.isatty():
        stream.write("\n")
        stream.flush()

    from mission.judge import judge_run

    traj = np.asarray(trajectory, dtype=float)
    obstacles = np.asarray(obstacle_rows, dtype=float).reshape(-1, 5)
    verdict = judge_run(traj, scenario, grid, obstacles)
    steps = np.hypot(np.diff(traj[:, 1]), np.diff(traj[:, 2])) if len(traj) > 1 else np.zeros(0)
    # teleports (kidnaps) are not driven distance
    path_length = float(steps[steps < 0.5].sum())
    relocalized = sum(1 for e in events if e.get("type") == "relocalized")
    goal_reached = reason == Reason.GOAL_REACHED
    summary = {
        "success": bool(goal_reached and verdict.collisions == 0 and verdict.cone_violations == 0),
        "reason": Reason(reason).value,
        "sim_time_s": round(backend.time, 3),
        "wall_time_s": round(wall_time, 3),
        "path_length_m": round(path_length, 3),
        "collisions": int(verdict.collisions),
        "cone_violations": int(verdict.cone_violations),
        "gates_passed": int(verdict.gates_passed),
        "kidnaps": kidnaps,
        "kidnaps_recovered": min(relocalized, kidnaps),
        "ticks": runner.ticks,
        "seed": seed,
        "realtime_factor": round(backend.time / max(wall_time, 1e-9), 1),
        "final_distance_to_goal_m": round(backend.true_pose.distance_to(scenario.goal), 3),
        "cpu_time_s": round(cpu_time, 3),
        "camera": camera,
        "camera_frames": _camera_counts(backend),
    }
    if recorder is not None:
        for event in verdict.events:
            recorder.record_event(event)
        recorder.finish(summary)
    return summary


"""One simulated mission: the scenario's world, the simulated TurtleBot4 and the mission tree.

:func:`run_scenario` runs a scenario with :class:`RunOptions`: the loop (:func:`_run_loop`)
advances the simulator in fixed steps of sim time and ticks the tree every
``1 / tick_rate_hz`` of sim time; the recording (:class:`_Recording`) keeps the trajectory,
the events and the run folder; the summary (:func:`_summary`) judges the run. Nothing reads
the wall clock except the reported ``wall_time_s`` and the optional real-time pacing. Same
scenario + seed => identical ``trajectory.csv``.
"""
from __future__ import annotations

import dataclasses
import functools
import sys
import time
from pathlib import Path
from dataclasses import dataclass
from typing import Any, Callable, Optional, TextIO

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


@dataclass(frozen=True)
class RunOptions:
    """How to run one simulated mission (everything besides the scenario).

    seed: the run's seed (None: the scenario's). out_dir: the run folder (None: none written).
    quiet: no progress line. progress: called about once per sim second with t, branch,
    distance_to_goal, kidnaps, realtime_factor (None: a text line on ``stream`` unless quiet).
    realtime: pace the loop at this multiple of real time (0 = as fast as possible).
    show_tree: print the tree on ``stream`` whenever the active branch changes.
    config: the mission config under the scenario's start and goal (None: defaults).
    params: the simulator's SimParams (None: defaults). localization, camera: override
    ``params.localization`` / ``params.camera_mode`` (None: keep the params', whose defaults
    are "mcl" and "geometric"). camera: "geometric" (projected boxes) or "rendered" (rendered RGB-D frames
    through the real detector pipeline, OpenCV on one thread for the run); both on sim time,
    so either run is deterministic. stream: where text goes (None: stderr).
    stop_when: called with the SimBackend after every sim step; True ends the run there with
    reason ``stopped`` (experiments that need only part of a mission; None = never).
    interrupted: asked before every sim step; True ends the run with reason ``interrupted``
    (a SIGINT / SIGTERM, mission.interrupts.StopOnSignal); the record is written as usual.
    started_at: ``time.perf_counter()`` when the run began for the user (the command's start),
    so ``wall_time_s`` counts loading too (None: when run_scenario is called).
    grid: the scenario's map, already loaded (None: loaded here).
    precheck: look for a legal route first (mission.scenario_check); without one the run ends
    at once with reason ``no_legal_path`` and says why (``no_legal_path_detail``).
    mcap: write ``run.mcap`` in the run folder (mission.mcap). live: another sink of the same
    messages (mission.mcap.live.LiveSink; None: none). mcap_image_hz: rate of the rendered
    camera's images in them (Hz of sim time; None = every rendered frame).
    """

    seed: Optional[int] = None
    out_dir: Optional[str | Path] = None
    quiet: bool = True
    progress: Optional[Progress] = None
    realtime: float = 0.0
    show_tree: bool = False
    config: Optional[MissionConfig] = None
    params: Any = None
    localization: Optional[str] = None
    camera: Optional[str] = None
    stream: Optional[TextIO] = None
    stop_when: Optional[Callable[[object], bool]] = None
    interrupted: Optional[Callable[[], bool]] = None
    started_at: Optional[float] = None
    grid: Any = None
    precheck: bool = False
    mcap: bool = True
    live: Any = None
    mcap_image_hz: Optional[float] = 1.0


class _Recording:
    """What a run keeps while it goes: the true trajectory and the moving obstacles every sim
    step (for the judge), the events, kidnap and collision counts, and, with a run folder, the
    recorder's streams, particle clouds (at a kidnap, after re-initialisation, at recovery)
    and each new plan; with ``messages`` (mission.mcap.sim_record.SimRecording) the same run
    as ROS 2 messages (run.mcap, the live view)."""

    def __init__(self, backend, recorder, messages=None):
        self.backend, self.recorder, self.messages = backend, recorder, messages
        self.trajectory: list[tuple[float, float, float, float]] = []
        self.obstacle_rows: list[tuple[float, int, float, float, float]] = []
        self.events: list[dict] = []
        self.kidnaps = 0
        self.collisions = 0
        self._particles = getattr(backend.localizer, "particles", None)
        self._reinit_after: Optional[float] = None  # re-initialisation asked then: cloud after the next scan
        self._last_plan = None  # the plan last recorded, kept: an id() of a freed one can recur

    def emit(self, event: dict) -> None:
        self.events.append(event)
        if self.recorder is not None:
            self.recorder.record_event(event)
        if self.messages is not None:
            self.messages.event(event)

    def record_state(self) -> None:
        backend = self.backend
        t = backend.time
        p = backend.true_pose
        self.trajectory.append((t, p.x, p.y, p.yaw))
        states = backend.obstacle_states()
        for oid, ox, oy, r in states:
            self.obstacle_rows.append((t, oid, ox, oy, r))
        if self.recorder is not None:
            self.recorder.record_step(t, p, backend.pose_estimate(), states)
        if self.messages is not None:
            self.messages.step(backend)

    def record_tick(self, runner: MissionRunner) -> None:
        if self.recorder is not None:
            self.recorder.record_tick(runner.tick_record())
        if self.messages is not None:
            self.messages.tick(self.backend.time, runner)

    def after_step(self) -> None:
        """Record the state after a sim step, then the backend's events, clouds and plan."""
        self.record_state()
        for event in self.backend.drain_events():
            self._note(event)
            self.emit(event)
        scan = self.backend.last_scan
        if self._reinit_after is not None and scan is not None and scan.stamp > self._reinit_after + 1e-9:
            self._reinit_after = None
            self._record_cloud("reinit")
        plan = getattr(self.backend, "current_plan", None)
        if self.recorder is not None and plan is not None and plan is not self._last_plan:
            self._last_plan = plan
            self.recorder.record_plan(self.backend.time, np.asarray(plan))

    def _note(self, event: dict) -> None:
        kind = event.get("type")
        if kind == "kidnap":
            self.kidnaps += 1
            self._record_cloud("kidnap")  # where the filter believes the robot is when it is moved
        elif kind == "relocalization_started":
            self._reinit_after = float(event.get("t", self.backend.time))
        elif kind == "relocalized" and "time_to_converge_s" in event:
            self._record_cloud("recovered")
        if kind == "collision":
            self.collisions += 1

    def _record_cloud(self, label: str) -> None:
        if self.recorder is not None and self._particles is not None:
            self.recorder.record_particles(self.backend.time, label, self._particles())


class _Pacer:
    """Real-time pacing (``realtime`` x real time; 0: none) and the progress reports, once per
    sim second, on the wall clock since ``wall_start``."""

    def __init__(self, realtime: float, progress: Optional[Progress], goal, wall_start: float):
        self.realtime, self.progress, self.goal, self.wall_start = realtime, progress, goal, wall_start
        self._next_progress = 0.0

    def after_step(self, backend, runner: MissionRunner, kidnaps: int) -> None:
        if self.realtime > 0:
            ahead = backend.time / self.realtime - (time.perf_counter() - self.wall_start)
            if ahead > 0:
                time.sleep(ahead)
        if self.progress is not None and backend.time >= self._next_progress:
            self._next_progress = backend.time + 1.0
            wall = max(time.perf_counter() - self.wall_start, 1e-9)
            est = backend.pose_estimate()
            self.progress({"t": backend.time, "branch": runner.last_phase, "kidnaps": kidnaps,
                           "distance_to_goal": None if est is None else est.pose.distance_to(self.goal),
                           "realtime_factor": backend.time / wall})


def _stop_reason(scenario: Scenario, backend, recording: _Recording,
                 stop_when: Optional[Callable[[object], bool]]) -> Optional[Reason]:
    """Why the run ends after this sim step (a collision, the time limit, ``stop_when``), or None."""
    if recording.collisions:
        return Reason.COLLISION_STOP
    if backend.time >= scenario.time_limit:
        return Reason.TIME_LIMIT
    if stop_when is not None and stop_when(backend):
        return Reason.STOPPED
    return None


def _run_loop(scenario: Scenario, backend, runner: MissionRunner, recording: _Recording,
              options: RunOptions, pacer: _Pacer, stream: TextIO, dt: float) -> Reason:
    """Step the simulator by ``dt`` (s), tick the tree every ``runner.period`` of sim time,
    until the tree is done or :func:`_stop_reason` ends the run; returns the reason."""
    steps_per_tick = max(1, int(round(runner.period / dt)))
    step = 0
    recording.record_state()
    while True:
        if options.interrupted is not None and options.interrupted():
            return Reason.INTERRUPTED
        if step % steps_per_tick == 0:
            outcome = runner.tick()
            recording.record_tick(runner)
            if options.show_tree and runner.phase_changed:
                stream.write("\n" + runner.tree_text() + "\n")
            if outcome.done:
                return outcome.reason
        backend.step()
        step += 1
        recording.after_step()
        reason = _stop_reason(scenario, backend, recording, options.stop_when)
        if reason is not None:
            return reason
        pacer.after_step(backend, runner, recording.kidnaps)


def _summary(scenario: Scenario, backend, runner: MissionRunner, recording: _Recording, grid,
             reason: Reason, times: dict, camera: str):
    """The judge's verdict on the recorded run and the summary dict (SPEC section 3 + extras).

    ``times``: ``wall`` (the whole run so far, loading included), ``loop`` (the loop's wall
    time), ``cpu`` (the process's CPU time in the loop), seconds."""
    from mission.judge import judge_run, map_checksum

    traj = np.asarray(recording.trajectory, dtype=float)
    obstacles = np.asarray(recording.obstacle_rows, dtype=float).reshape(-1, 5)
    verdict = judge_run(traj, scenario, grid, obstacles)
    steps = np.hypot(np.diff(traj[:, 1]), np.diff(traj[:, 2])) if len(traj) > 1 else np.zeros(0)
    # teleports (kidnaps) are not driven distance
    path_length = float(steps[steps < 0.5].sum())
    relocalized = sum(1 for e in recording.events if e.get("type") == "relocalized")
    kidnaps = recording.kidnaps
    goal_reached = reason == Reason.GOAL_REACHED
    summary = {
        "success": bool(goal_reached and verdict.clean and verdict.all_gates_passed),
        "reason": Reason(reason).value,
        "sim_time_s": round(backend.time, 3),
        "wall_time_s": round(times["wall"], 3),
        "path_length_m": round(path_length, 3),
        # the contact that ended a collision_stop run counts (the judge sees it as touching)
        "collisions": max(int(verdict.collisions), int(backend.contacts)),
        "cone_violations": int(verdict.cone_violations),
        "gates_total": int(verdict.gates_total),
        "gates_passed": int(verdict.gates_passed),
        "gates_skipped_by_kidnap": int(verdict.gates_skipped_by_kidnap),
        "kidnaps": kidnaps,
        "kidnaps_recovered": min(relocalized, kidnaps),
        "ticks": runner.ticks,
        "seed": scenario.seed,
        "realtime_factor": round(backend.time / max(times["loop"], 1e-9), 1),
        "loop_wall_time_s": round(times["loop"], 3),
        "final_distance_to_goal_m": round(backend.true_pose.distance_to(scenario.goal), 3),
        "cpu_time_s": round(times["cpu"], 3),
        "camera": camera,
        "camera_frames": _camera_counts(backend),
        "map_sha256": map_checksum(grid),
        "gates_missed": list(verdict.gates_missed),
    }
    faults = getattr(backend, "faults", None)
    if faults is not None and faults.active:
        summary["faults"] = dict(sorted(faults.counts.items()))
    return verdict, summary


@_one_opencv_thread
def run_scenario(scenario: Scenario, options: RunOptions = RunOptions()) -> dict:
    """Run one mission; returns the summary dict (SPEC section 3) and writes the run folder
    (``options.out_dir``, when given). See :class:`RunOptions` for the knobs."""
    from mission.sim.backend import SimBackend
    from mission.sim.params import SimParams

    started = options.started_at if options.started_at is not None else time.perf_counter()
    stream = options.stream or sys.stderr
    seed = scenario.seed if options.seed is None else int(options.seed)
    scenario = dataclasses.replace(scenario, seed=seed)
    grid = options.grid if options.grid is not None else load_grid(scenario)
    params = options.params or SimParams()
    if options.localization is not None:
        params = dataclasses.replace(params, localization=options.localization)
    if options.camera is not None:
        params = dataclasses.replace(params, camera_mode=options.camera)
    backend = SimBackend(scenario, grid, params, seed)
    recorder = None
    if options.out_dir is not None:
        from mission.runfolder import RunRecorder
        recorder = RunRecorder(Path(options.out_dir), scenario, grid)
    recording = _Recording(backend, recorder, _ros_messages(options, scenario, grid, backend))
    runner = MissionRunner(mission_config_for(scenario, options.config), backend, emit=recording.emit,
                           snapshot=options.show_tree, grid=grid)
    progress = options.progress
    if progress is None and not options.quiet:
        progress = _text_progress(stream)

    wall_start = time.perf_counter()
    cpu_start = time.process_time()
    pacer = _Pacer(options.realtime, progress, scenario.goal, wall_start)
    no_route = _no_route(scenario, grid) if options.precheck else None
    try:
        if no_route:
            reason = Reason.NO_LEGAL_PATH
            recording.record_state()
        else:
            reason = _run_loop(scenario, backend, runner, recording, options, pacer, stream, params.dt)
            runner.end(reason)  # time limit, contact, signal, stop_when: the tree did not end it
    except BaseException:
        if recording.messages is not None:
            recording.messages.close()  # a readable run.mcap up to the interruption
        raise
    times = {"loop": time.perf_counter() - wall_start, "cpu": time.process_time() - cpu_start}
    if progress is not None and not options.quiet and hasattr(stream, "isatty") and stream.isatty():
        stream.write("\n")
        stream.flush()

    times["wall"] = time.perf_counter() - started
    verdict, summary = _summary(scenario, backend, runner, recording, grid, reason, times, params.camera_mode)
    if no_route:
        summary["no_legal_path_detail"] = no_route
    if recording.messages is not None:
        for event in verdict.events:
            recording.messages.event(event)
        recording.messages.close()
        if recording.messages.errors:  # a sink that failed was dropped; the run went on
            summary["mcap_errors"] = list(recording.messages.errors)
            stream.write("".join(f"warning: {e}\n" for e in recording.messages.errors))
    if recorder is not None:
        for event in verdict.events:
            recorder.record_event(event)
        summary = recorder.finish(summary, wall_start=started)
    return summary


def _no_route(scenario: Scenario, grid) -> Optional[str]:
    """Why no legal route reaches the goal (mission.scenario_check), or None when one does."""
    from mission.scenario_check import legal_route_problem

    return legal_route_problem(scenario, grid)


def _ros_messages(options: RunOptions, scenario: Scenario, grid, backend):
    """The run as ROS 2 messages to run.mcap (with a run folder, unless ``options.mcap`` is
    off) and the live view, started (latched topics out); None when there is neither."""
    sinks = []
    if options.out_dir is not None and options.mcap:
        from mission.mcap.writer import McapSink
        sinks.append(McapSink(Path(options.out_dir) / "run.mcap"))
    if options.live is not None:
        sinks.append(options.live)
    if not sinks:
        return None
    from mission.mcap.sim_record import SimRecording
    messages = SimRecording(sinks, scenario, grid, image_hz=options.mcap_image_hz)
    messages.start(backend)
    return messages

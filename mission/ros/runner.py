"""The mission on ROS 2: the mission tree ticked by a ROS timer over :class:`RosRobot`.

Owns the start sequence (initial pose from the mission config on ``initialpose``, undock when
docked), ticking :class:`mission.runner.MissionRunner` at ``tick_rate_hz`` of the ROS clock (so
``use_sim_time`` paces it), and the tree state on ROS: the unicode tree with statuses on
``cone_mission/tree`` (std_msgs/String) each tick, the dot graph on request
(``cone_mission/get_tree_dot``, std_srvs/Trigger: the dot source in ``message``), and the
per-tick record (as the simulator's ``ticks.jsonl``) and events written to a folder when given;
every event also on ``cone_mission/events`` (std_msgs/String, one JSON object, as in a sim
run's run.mcap).

The tick has its own callback group: a multi-threaded executor runs it beside the I/O
callbacks and perception, so the tick never waits for them; the dot service shares the tick's
group, so it never reads the tree while a tick changes it.

Sensor state on ``cone_mission/status`` (std_msgs/String, JSON, transient local): what the
start-up wait still misses, and ``kidnap_status`` ("ok" | "missing" | "unknown"): when no
``kidnap_status`` message came within ``kidnap_check_s`` of ROS time after the first tick, a
warning names the TurtleBot4 republisher setting, and the mission goes on (kidnaps are then
found from the localization health alone, the silent-kidnap path).
"""
from __future__ import annotations

import json
import logging
import threading
from pathlib import Path
from typing import Callable, List, Optional, TextIO

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from std_msgs.msg import String
from std_srvs.srv import Trigger

from behaviours.config import MissionConfig
from behaviours.robot import CallStatus, ServiceCall
from mission.ros import qos
from mission.ros.adapter import RosRobot
from mission.runner import MissionRunner, Outcome, Reason

log = logging.getLogger("cone_mission.ros")


class RosMission:
    """Mission tree + ROS timer + start sequence over one :class:`RosRobot`.

    out_dir: where ``ticks.jsonl`` and ``events.jsonl`` go (None: only the ROS log).
    time_limit_s: end the mission (reason ``time_limit``) after this much ROS time of ticking.
    set_initial_pose / undock: the start sequence steps.
    start_timeout_s: ROS-clock bound on each start step (a step that fails is logged, the
                     mission goes on).
    armed: tick from the first timer event; False: only after :meth:`arm` (the caller waits for
           the world first).
    """

    def __init__(self, robot: RosRobot, config: MissionConfig, out_dir: Optional[Path] = None,
                 time_limit_s: Optional[float] = None, set_initial_pose: bool = True,
                 undock: bool = True, start_timeout_s: float = 10.0, show_tree: bool = False,
                 printer: Callable[[str], None] = print, kidnap_check_s: float = 5.0,
                 armed: bool = True):
        self.robot = robot
        self.node = robot.node
        self.config = config
        self.time_limit_s = time_limit_s
        self.show_tree = show_tree
        self.printer = printer
        self._events: Optional[TextIO] = None
        self._ticks: Optional[TextIO] = None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            self._events = (out_dir / "events.jsonl").open("w")
            self._ticks = (out_dir / "ticks.jsonl").open("w")
        self.events: List[dict] = []
        self.runner = MissionRunner(config, robot, emit=self._emit)
        self._start_steps: List[tuple[str, Callable[[], ServiceCall]]] = []
        if set_initial_pose:
            self._start_steps.append(("initialpose", lambda: robot.set_initial_pose(config.start)))
        if undock:
            self._start_steps.append(("undock", robot.undock_if_docked))
        self.start_timeout_s = start_timeout_s
        self._step: Optional[tuple[str, ServiceCall, float]] = None
        self.started = not self._start_steps
        self._t0: Optional[float] = None
        self.outcome = Outcome(False, False, Reason.RUNNING)
        self.done = threading.Event()
        self._tick_lock = threading.RLock()  # a tick and halt() exclude each other
        self._tree_pub = self.node.create_publisher(String, "cone_mission/tree", qos.STATE)
        self._status_pub = self.node.create_publisher(String, "cone_mission/status", qos.LATCHED)
        self._events_pub = self.node.create_publisher(String, "cone_mission/events", qos.COMMAND)
        self.status = {"waiting_for": [], "kidnap_status": "unknown"}
        self.kidnap_check_s = kidnap_check_s
        self.armed = armed
        self._group = MutuallyExclusiveCallbackGroup()
        self.node.create_service(Trigger, "cone_mission/get_tree_dot", self._on_dot,
                                 callback_group=self._group)
        self._timer = self.node.create_timer(self.runner.period, self._on_timer,
                                             callback_group=self._group)

    # -- events / records ---------------------------------------------------------------
    def _emit(self, event: dict) -> None:
        self.events.append(event)
        line = json.dumps(event, default=str)
        if self._events is not None:
            self._events.write(line + "\n")
            self._events.flush()
        self._events_pub.publish(String(data=line))
        log.info("event %s", event)

    def publish_status(self, **changes) -> None:
        """Update and publish the sensor state (``cone_mission/status``)."""
        self.status.update(changes)
        self._status_pub.publish(String(data=json.dumps(self.status)))

    def _check_kidnap_sensor(self, now: float) -> None:
        if self.status["kidnap_status"] != "unknown" or self._t0 is None:
            return
        if self.robot.kidnap_msgs > 0:
            self.publish_status(kidnap_status="ok")
        elif now - self._t0 >= self.kidnap_check_s:
            topic = self.robot.params["kidnap_topic"]
            self.node.get_logger().warning(
                f"no {topic} message in {self.kidnap_check_s:g} s: the TurtleBot4 republisher does not "
                f"relay it by default; add \"{topic}\", \"irobot_create_msgs/msg/KidnapStatus\" to the "
                "topics of turtlebot4_bringup config/republisher.yaml (it is commented out there). "
                "Going on: kidnaps are found from the localization health alone")
            self._emit({"t": now, "type": "sensor_missing", "sensor": topic})
            self.publish_status(kidnap_status="missing")

    def _on_dot(self, request, response):
        import py_trees

        response.success = True
        response.message = py_trees.display.dot_tree(self.runner.root).to_string()
        return response

    # -- the tick -----------------------------------------------------------------------
    def _start_sequence(self) -> None:
        now = self.robot.now()
        if self._step is None:
            name, make = self._start_steps.pop(0)
            self._step = (name, make(), now)
            self._emit({"t": now, "type": "start_step", "step": name})
        name, call, t0 = self._step
        if call.done or now - t0 > self.start_timeout_s:
            ok = call.status is CallStatus.SUCCEEDED
            self._emit({"t": now, "type": "start_step_done", "step": name, "ok": ok,
                        "error": call.error if call.done else "timeout"})
            self._step = None
            if not self._start_steps:
                self.started = True

    def arm(self) -> None:
        """Start ticking (the start sequence first)."""
        self.armed = True

    def _on_timer(self) -> None:
        with self._tick_lock:
            if self.done.is_set() or not self.armed:
                return
            self._tick_once()

    def _tick_once(self) -> None:
        try:
            if not self.started:
                self._start_sequence()
                return
            now = self.robot.now()
            if self._t0 is None:
                self._t0 = now
            if self.time_limit_s is not None and now - self._t0 > self.time_limit_s:
                self.outcome = Outcome(True, False, Reason.TIME_LIMIT)
                self.runner.end(Reason.TIME_LIMIT)
                self._finish()
                return
            self._check_kidnap_sensor(now)
            self.outcome = self.runner.tick()
            self._publish_state()
            if self.outcome.done:
                self._finish()
        except Exception:  # the runner already isolates tree errors; this guards the rest
            log.exception("mission timer failed")
            self.robot.emergency_stop()
            self.outcome = Outcome(True, False, Reason.ERROR)
            self._finish()

    def _publish_state(self) -> None:
        text = self.runner.tree_text()
        self._tree_pub.publish(String(data=text))
        if self.show_tree and self.runner.phase_changed:
            self.printer(text)
        if self._ticks is not None:
            self._ticks.write(json.dumps(self.runner.tick_record(), default=str) + "\n")

    def halt(self) -> None:
        """Stop ticking now (on a signal), leaving the goal and the base to the caller. Waits
        for a tick in flight, so that none acts (e.g. retries a goal the caller then cancels)
        after this returns."""
        with self._tick_lock:
            self._timer.cancel()
            self.done.set()

    def _finish(self) -> None:
        self.robot.stop()
        self._timer.cancel()
        self.done.set()

    def close(self) -> None:
        """Stop the base, cancel goals, close the record files."""
        self._timer.cancel()
        self.robot.close()
        for f in (self._events, self._ticks):
            if f is not None:
                f.close()
        self._events = self._ticks = None


def spin_until_done(mission: RosMission, executor: MultiThreadedExecutor,
                    wall_timeout_s: Optional[float] = None,
                    stop: Optional[threading.Event] = None) -> Outcome:
    """Spin ``executor`` until the mission ends, rclpy shuts down, ``stop`` is set or
    ``wall_timeout_s`` passes."""
    import time

    end = None if wall_timeout_s is None else time.monotonic() + wall_timeout_s
    context = mission.node.context
    while context.ok() and not mission.done.is_set() and not (stop is not None and stop.is_set()):
        if end is not None and time.monotonic() > end:
            break
        executor.spin_once(timeout_sec=0.1)
    return mission.outcome

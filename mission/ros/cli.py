"""The ROS side of the ``cone-mission robot`` and ``sim-ros`` commands (argument parsing and
config loading stay in mission/commands/, which import this module only inside their ``run``).
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import List, Optional

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from behaviours.config import MissionConfig
from mission.ros.adapter import RosRobot, RosSetupError
from mission.ros.readiness import WaitSettings, WorldWait
from mission.ros.runner import RosMission, spin_until_done
from mission.runner import Reason

NODE_NAME = "cone_mission"


#: exit status after a signal (128 + its number), as a shell reports it
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


class SignalCatcher:
    """SIGINT / SIGTERM handled here, not by rclpy: the context stays valid until the node has
    canceled its goal and sent the zero velocity. :attr:`caught` is the first signal caught."""

    def __init__(self):
        self.event = threading.Event()
        self.caught: Optional[int] = None
        self._old = {}
        for sig in SIGNAL_EXIT:
            self._old[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, frame) -> None:
        if self.caught is None:
            self.caught = signum
        self.event.set()

    def restore(self) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def ros_arguments(args: argparse.Namespace) -> List[str]:
    """The --ros-args of the node: the parameter file, and for a namespace the remaps of the
    absolute /tf and /tf_static to the namespace's (as Nav2's launch files do)."""
    ros_args = ["--ros-args"]
    if getattr(args, "params", None):
        ros_args += ["--params-file", str(args.params)]
    if getattr(args, "namespace", ""):
        ros_args += ["-r", "/tf:=tf", "-r", "/tf_static:=tf_static"]
    return ros_args


def run_robot(args: argparse.Namespace, config: MissionConfig) -> int:
    """Run the mission node until the mission ends; the exit status of ``cone-mission robot``:
    0 goal reached, 1 mission failed, 2 the world never came (named on stderr), 130 / 143
    after SIGINT / SIGTERM (goal canceled, zero velocity sent, summary printed)."""
    rclpy.init(args=ros_arguments(args), signal_handler_options=SignalHandlerOptions.NO)
    signals = SignalCatcher()
    overrides = [Parameter("use_sim_time", value=True)] if args.use_sim_time else []
    node = rclpy.create_node(NODE_NAME, namespace=args.namespace or None,
                             parameter_overrides=overrides,
                             allow_undeclared_parameters=True,
                             automatically_declare_parameters_from_overrides=True)
    mission = None
    executor = MultiThreadedExecutor(num_threads=4)
    err = sys.stderr

    def say(text: str) -> None:
        print(f"cone-mission robot: {text}", file=err, flush=True)

    try:
        try:
            robot = RosRobot(node=node)
        except RosSetupError as exc:
            say(f"error: {exc}")
            return 2
        perception = None
        if args.no_camera:
            say("warning: --no-camera: navigation only, no gate can be seen")
        elif node.get_parameter_or("perception.enabled", Parameter("x", value=True)).value:
            from mission.ros.perception import RosPerception

            perception = RosPerception(robot)
        mission = RosMission(robot, config, out_dir=Path(args.out) if args.out else None,
                             time_limit_s=args.time_limit, set_initial_pose=False,
                             undock=not args.no_undock, show_tree=args.show_tree,
                             printer=lambda s: print(s, file=sys.stderr if args.json else sys.stdout),
                             kidnap_check_s=float(robot.params["kidnap_check_s"]), armed=False)
        executor.add_node(node)
        wait = WorldWait(robot, wait_settings(robot, args, need_camera=perception is not None),
                         initial_pose=None if args.no_initial_pose else config.start,
                         perception=perception, log=lambda s: say(s))
        missing = wait_for_world(wait, executor, signals, mission)
        if missing:
            say(f"error: never came within {wait.settings.timeout_s:g} s: " + "; ".join(missing))
            return 2
        if not signals.event.is_set():
            say(f"the world is there: starting the mission (initial pose sent {wait.initialposes_sent}x)")
            mission.arm()
            spin_until_done(mission, executor, args.wall_timeout, signals.event)
        outcome = mission.outcome
        if signals.caught is not None:
            mission.halt()  # no tick after the signal: it would send the next goal
            robot.emergency_stop()  # cancel the goal, zero velocity: the context is still valid
            _spin_for(executor, 0.3)
            outcome = type(outcome)(True, False, Reason.INTERRUPTED)
        elif not outcome.done:
            outcome = type(outcome)(True, False, Reason.INTERRUPTED)
        mission.runner.end(outcome.reason)  # no-op when the tree ended the mission
        summary = {"success": outcome.success, "reason": Reason(outcome.reason).value,
                   "ticks": mission.runner.ticks, "ros_time_s": round(robot.now(), 3)}
        if signals.caught is not None:
            summary["signal"] = signal.Signals(signals.caught).name
        if args.json:
            print(json.dumps(summary), flush=True)
        else:
            say(f"{'success' if outcome.success else 'failed'} ({outcome.reason}) after "
                f"{mission.runner.ticks} ticks")
        if signals.caught is not None:
            return SIGNAL_EXIT[signals.caught]
        return 0 if outcome.success else 1
    finally:
        if mission is not None:
            mission.close()
            _spin_for(executor, 0.1)
        _quiesce(executor, node)
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        signals.restore()


def wait_settings(robot: RosRobot, args: argparse.Namespace, need_camera: bool) -> WaitSettings:
    p = robot.params
    timeout = args.wait_timeout if getattr(args, "wait_timeout", None) is not None else p["wait_timeout_s"]
    return WaitSettings(timeout_s=float(timeout), log_period_s=float(p["wait_log_period_s"]),
                        initialpose_resend_s=float(p["initialpose_resend_s"]),
                        lifecycle_nodes=tuple(n for n in p["lifecycle_nodes"] if n),
                        need_camera=need_camera)


def wait_for_world(wait: WorldWait, executor, signals: SignalCatcher, mission: RosMission) -> List[str]:
    """Spin until the world is there (returns []), or what is missing at the timeout; a signal
    ends the wait early (returns [])."""
    last: List[str] = []
    while not signals.event.is_set():
        executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        if wait.step(now):
            mission.publish_status(waiting_for=[])
            return []
        missing = wait.missing()
        if missing != last:
            last = missing
            mission.publish_status(waiting_for=missing)
        if wait.timed_out(now):
            return missing
    return []


def _quiesce(executor, node, timeout_s: float = 2.0) -> None:
    """Take the node off the executor and let the callbacks still running in its worker threads
    end, so that shutting the executor down does not pull its guard condition from under them."""
    executor.remove_node(node)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and any(not f.done() for f in list(getattr(executor, "_futures", []))):
        time.sleep(0.01)


def _spin_for(executor, seconds: float) -> None:
    """Spin ``executor`` for ``seconds`` of wall time (after a signal or at the end: a timer
    canceled while it was already due makes rclpy raise "timer is canceled"; that one is
    harmless here and skipped)."""
    from rclpy._rclpy_pybind11 import RCLError

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            executor.spin_once(timeout_sec=0.02)
        except RCLError as err:
            if "timer is canceled" not in str(err):
                raise


def run_sim_ros(args: argparse.Namespace, scenario) -> dict:
    """Serve ``scenario`` over ROS 2 until the goal, the time limit or a collision; the summary."""
    import dataclasses

    from mission.ros.sim_node import SimRosServer
    from mission.sim.backend import SimBackend
    from mission.sim.params import SimParams
    from mission.sim.run import load_grid

    grid = load_grid(scenario)
    params = SimParams()
    if args.localization:
        params = dataclasses.replace(params, localization=args.localization)
    if args.camera == "rendered":
        params = dataclasses.replace(params, camera_enabled=False)  # the mission's perception sees images
    backend = SimBackend(scenario, grid, params, scenario.seed)

    rclpy.init(args=ros_arguments(args))
    node = rclpy.create_node("sim_ros", namespace=args.namespace or None)
    executor = MultiThreadedExecutor(num_threads=6)
    executor.add_node(node)
    server = SimRosServer(backend, scenario, grid, node, out_dir=args.out, rtf=args.rtf,
                          camera=args.camera, wait_for_clock_s=args.wait_for_clock,
                          wall_limit_s=args.wall_timeout, render_rng_seed=scenario.seed,
                          lockstep=args.lockstep, max_lead_s=args.max_lead,
                          nav2_delay_s=args.nav2_delay, amcl_needs_initial_pose=not args.amcl_localized,
                          kidnap_status=args.kidnap_status, stamped_cmd_vel=args.twist == "stamped")
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        summary = server.run()
    except KeyboardInterrupt:
        server.stop_event.set()
        server.reason = "interrupted"
        summary = server.summary()
    finally:
        server.stop_event.set()
        import time

        time.sleep(0.1)  # running goal loops end before the node goes
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return summary

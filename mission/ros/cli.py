"""The ROS side of the ``cone-mission robot`` and ``sim-ros`` commands (argument parsing and
config loading stay in mission/commands/, which import this module only inside their ``run``).
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter

from behaviours.config import MissionConfig
from mission.ros.adapter import RosRobot, RosSetupError
from mission.ros.runner import RosMission, spin_until_done

NODE_NAME = "cone_mission"


def run_robot(args: argparse.Namespace, config: MissionConfig) -> int:
    """Run the mission node until the mission ends; the exit status of ``cone-mission robot``."""
    ros_args = ["--ros-args"]
    if args.params:
        ros_args += ["--params-file", str(args.params)]
    rclpy.init(args=ros_args)
    overrides = [Parameter("use_sim_time", value=True)] if args.use_sim_time else []
    node = rclpy.create_node(NODE_NAME, namespace=args.namespace or None,
                             parameter_overrides=overrides,
                             allow_undeclared_parameters=True,
                             automatically_declare_parameters_from_overrides=True)
    mission = None
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        try:
            robot = RosRobot(node=node)
        except RosSetupError as err:
            print(f"cone-mission robot: error: {err}", file=sys.stderr)
            return 2
        if node.get_parameter_or("perception.enabled", Parameter("x", value=True)).value:
            from mission.ros.perception import RosPerception

            RosPerception(robot)
        mission = RosMission(robot, config, out_dir=Path(args.out) if args.out else None,
                             time_limit_s=args.time_limit, set_initial_pose=not args.no_initial_pose,
                             undock=not args.no_undock, show_tree=args.show_tree,
                             printer=lambda s: print(s, file=sys.stderr if args.json else sys.stdout))
        executor.add_node(node)
        outcome = spin_until_done(mission, executor, args.wall_timeout)
        if not outcome.done:
            outcome = type(outcome)(True, False, "interrupted")
        summary = {"success": outcome.success, "reason": outcome.reason,
                   "ticks": mission.runner.ticks, "ros_time_s": round(robot.now(), 3)}
        if args.json:
            print(json.dumps(summary))
        else:
            print(f"cone-mission robot: {'success' if outcome.success else 'failed'} "
                  f"({outcome.reason}) after {mission.runner.ticks} ticks", file=sys.stderr)
        return 0 if outcome.success else 1
    except KeyboardInterrupt:
        print("cone-mission robot: interrupted", file=sys.stderr)
        return 130
    finally:
        if mission is not None:
            mission.close()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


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

    rclpy.init(args=["--ros-args"])
    node = rclpy.create_node("sim_ros")
    executor = MultiThreadedExecutor(num_threads=6)
    executor.add_node(node)
    server = SimRosServer(backend, scenario, grid, node, out_dir=args.out, rtf=args.rtf,
                          camera=args.camera, wait_for_clock_s=args.wait_for_clock,
                          wall_limit_s=args.wall_timeout, render_rng_seed=scenario.seed,
                          lockstep=args.lockstep, max_lead_s=args.max_lead)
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

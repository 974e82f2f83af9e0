"""``cone-mission sim-ros``: serve the simulator over ROS 2 (a stand-in for Nav2 + AMCL + the
TurtleBot4) for ``cone-mission robot --use-sim-time``.

ROS is imported only inside :func:`run` (through :mod:`mission.ros.cli`), so
``cone-mission --help`` works without ROS.
Exit status: 0 goal reached without contact or rule violation, 1 otherwise, 2 bad input or
ROS missing.
"""
from __future__ import annotations

import argparse
import sys

from mission.commands.argtypes import domain_id, non_negative_float, non_negative_int, positive_float


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "sim-ros", help="serve the simulator over ROS 2 (Nav2/AMCL/TurtleBot4 stand-in) on /clock",
        description="Run the simulator as the ROS 2 node 'sim_ros': /clock, navigate_to_pose, the "
                    "costmap/AMCL services, /tf, amcl_pose, map, scan, kidnap_status, cmd_vel and "
                    "rendered OAK-D images; then run `cone-mission robot --use-sim-time` against it.")
    parser.add_argument("scenario", nargs="?", metavar="SCENARIO",
                        help="scenario YAML (default: the bundled default mission)")
    parser.add_argument("--seed", type=non_negative_int, help="override the scenario's seed")
    parser.add_argument("--out", metavar="DIR", help="write the run folder here (as `cone-mission sim`)")
    parser.add_argument("--rtf", type=positive_float, default=1.0, metavar="F",
                        help="real-time factor: sim seconds per wall second (default 1)")
    parser.add_argument("--camera", choices=("rendered", "none"), default="rendered",
                        help="publish rendered RGB + depth images (default) or no camera")
    parser.add_argument("--localization", default=None,
                        help="the simulator's localization mode (mission.sim.backend.LOCALIZERS; "
                             "default: the simulator's)")
    parser.add_argument("--lockstep", action="store_true",
                        help="never run more than --max-lead of sim time ahead of the mission's last "
                             "tick (its /cone_mission/tree message): robust on a loaded machine")
    parser.add_argument("--max-lead", type=positive_float, default=0.25, metavar="S",
                        help="with --lockstep: sim seconds the world may run ahead of the last tick "
                             "(default 0.25)")
    parser.add_argument("--localhost", action="store_true",
                        help="keep DDS on 127.0.0.1 (development, tests, CI; default when CI is set)")
    parser.add_argument("--domain-id", type=domain_id, metavar="N",
                        help="ROS_DOMAIN_ID with --localhost (default: $ROS_DOMAIN_ID or 42)")
    parser.add_argument("--wait-for-clock", type=non_negative_float, default=60.0, metavar="S",
                        help="wall seconds to stay paused at t = 0 until a /clock subscriber appears")
    parser.add_argument("--wall-timeout", type=positive_float, metavar="S", help="give up after S wall seconds")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import json
    import os

    from mission.scenario import default_scenario, load_scenario

    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.seed is not None:
        scenario = dataclasses.replace(scenario, seed=int(args.seed))
    if args.rtf <= 0:
        from planning.errors import InputError

        raise InputError(f"must be positive, got {args.rtf}", field="--rtf")
    if args.localhost or os.environ.get("CI"):
        from mission.ros.env import add_interface_prefix, apply_localhost

        apply_localhost(args.domain_id)
        add_interface_prefix()
    try:
        from mission.ros.cli import run_sim_ros
        import mission.ros.sim_node  # noqa: F401  (nav2_msgs, tf2_msgs)
    except ImportError as err:
        print(f"cone-mission sim-ros: error: ROS 2 not importable ({err}): install the ROS 2 "
              "wheels and build the test interfaces (README: development without a robot)", file=sys.stderr)
        return 2
    summary = run_sim_ros(args, scenario)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"cone-mission sim-ros: {summary['reason']}, success {summary['success']}, "
              f"sim {summary['sim_time_s']} s, collisions {summary['collisions']}, "
              f"violations {summary['cone_violations']}, gates {summary['gates_passed']}", file=sys.stderr)
    return 0 if summary["success"] else 1

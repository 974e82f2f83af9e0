"""``cone-mission robot``: run the mission tree on a ROS 2 robot (Nav2 + AMCL + TurtleBot4).

ROS is imported only inside :func:`run` (through :mod:`mission.ros.cli`), so
``cone-mission --help`` works without ROS.
Exit status: 0 goal reached, 1 mission failed, 2 bad input, ROS missing or the world never
came at start (map, AMCL, TF, Nav2, scan, camera pair: named on stderr), 130 / 143 after
SIGINT / SIGTERM (goal canceled, zero velocity sent, summary printed).
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Optional

from mission.commands.argtypes import domain_id, positive_float
from mission.ros.env import add_environment_arguments, import_ros_entry, prepare_environment

NODE_NAME = "cone_mission"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "robot", help="run the mission on ROS 2 (Nav2, AMCL, TF, TurtleBot4)",
        description="Run the mission tree as the ROS 2 node 'cone_mission' over Nav2 "
                    "(navigate_to_pose), AMCL, TF and the Create3 topics.")
    parser.add_argument("--params", metavar="FILE",
                        help="ROS 2 parameter file (ros__parameters of node cone_mission), e.g. "
                             "ros/params/mission.yaml: adapter topics, frames, timeouts, "
                             "mission_config")
    parser.add_argument("--config", metavar="FILE",
                        help="mission YAML or the seed's path_config.txt (default: the params "
                             "file's mission_config)")
    parser.add_argument("--namespace", default="", metavar="NS",
                        help="ROS namespace of the node (a namespaced TurtleBot4, e.g. /robot1)")
    parser.add_argument("--use-sim-time", action="store_true",
                        help="follow /clock (simulation), as the ROS parameter use_sim_time")
    parser.add_argument("--out", metavar="DIR", help="write events.jsonl and ticks.jsonl here")
    parser.add_argument("--time-limit", type=positive_float, metavar="S",
                        help="end the mission after S seconds of ROS time (reason time_limit)")
    parser.add_argument("--wall-timeout", type=positive_float, metavar="S",
                        help="give up after S seconds of wall time (tests)")
    parser.add_argument("--no-initial-pose", action="store_true",
                        help="do not publish the config's start pose on initialpose (AMCL localizes "
                             "on its own)")
    parser.add_argument("--no-camera", action="store_true",
                        help="navigation only: no perception and no wait for the camera pair "
                             "(no gate can be seen)")
    parser.add_argument("--wait-timeout", type=positive_float, metavar="S",
                        help="wall seconds to wait at start for the map, AMCL, TF, Nav2, the scan "
                             "and the camera pair (default: the wait_timeout_s parameter, 120)")
    parser.add_argument("--no-undock", action="store_true", help="do not undock at start")
    parser.add_argument("--show-tree", action="store_true",
                        help="print the tree whenever the active branch changes")
    parser.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    add_environment_arguments(parser, domain_type=domain_id)
    parser.set_defaults(func=run)


def node_parameters(path: Optional[str], node_name: str = NODE_NAME) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter file (flat dotted keys)."""
    if not path:
        return {}
    import yaml

    from planning.errors import InputError

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise InputError(f"cannot read: {err.strerror or err}", path) from None
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", path) from None
    except yaml.YAMLError:
        raise InputError("invalid YAML", path) from None
    if not isinstance(data, dict):
        raise InputError("expected a mapping", path)
    for key in (node_name, f"/{node_name}", f"/**/{node_name}", "/**", "**"):
        block = data.get(key)
        if isinstance(block, dict) and isinstance(block.get("ros__parameters"), dict):
            return _flatten(block["ros__parameters"])
    raise InputError(f"no '{node_name}: ros__parameters:' block", path, field=node_name)


def _flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def run(args: argparse.Namespace) -> int:
    from behaviours.config import load_config
    from planning.errors import InputError

    params = node_parameters(args.params)
    config_path = args.config or params.get("mission_config")
    if not config_path:
        raise InputError("no mission config: give --config FILE or mission_config in --params",
                         args.params, field="mission_config")
    if args.params and not args.config and not Path(config_path).is_absolute():
        config_path = str(Path(args.params).parent / config_path)
    config = load_config(config_path)
    for name in ("wait_timeout", "time_limit", "wall_timeout"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise InputError(f"must be positive, got {value}", field="--" + name.replace("_", "-"))

    prepare_environment(args)
    run_robot = import_ros_entry("robot", "mission.ros.cli", "run_robot",
                                 "source your ROS 2 installation (see the README, 'On the robot')")
    if run_robot is None:
        return 2
    return run_robot(args, config)

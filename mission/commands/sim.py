"""``cone-mission sim``: run a whole mission in the headless simulator and write its run folder."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mission.commands.argtypes import non_negative_int, positive_float


def check(scenario, label: str) -> int:
    """``sim --check``: geometry (exit 2 on bad input) and a legal route (exit 1 without one)."""
    from mission.scenario_check import check_scenario
    from mission.sim.run import load_grid

    problem = check_scenario(scenario, load_grid(scenario))
    if problem:
        print(f"FAILED: no_legal_path: {label}: {problem}")
        return 1
    print(f"ok: {label}: start, goal, {len(scenario.cones)} cone(s) and {len(scenario.kidnaps)} "
          f"kidnap target(s) on free ground; a legal route reaches the goal")
    return 0


def run(args: argparse.Namespace) -> int:
    from mission.scenario import default_scenario, load_scenario
    from mission.scenario_check import check_scenario
    from mission.sim.run import RunOptions, load_grid, run_scenario

    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    label = args.scenario or "the bundled mission"
    if args.check:
        return check(scenario, label)
    problem = check_scenario(scenario, load_grid(scenario))
    if problem:
        print(f"FAILED: no_legal_path before the run started: {problem}")
        return 1
    seed = scenario.seed if args.seed is None else args.seed
    name = Path(args.scenario).stem if args.scenario else "default"
    out = Path(args.out) if args.out else Path("runs") / f"{name}-seed{seed}"
    quiet = args.quiet
    summary = run_scenario(scenario, RunOptions(seed=seed, out_dir=out, quiet=quiet, realtime=args.realtime,
                                                show_tree=args.show_tree, localization=args.localization,
                                                stream=sys.stderr, camera=args.camera))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        verdict = "SUCCESS" if summary["success"] else "FAILED"
        print(f"{verdict}: {summary['reason']} after {summary['sim_time_s']:.1f} s sim "
              f"({summary['wall_time_s']:.1f} s wall, x{summary['realtime_factor']:.0f}, "
              f"{summary['cpu_time_s']:.1f} s CPU); "
              f"gates {summary['gates_passed']}, violations {summary['cone_violations']}, "
              f"collisions {summary['collisions']}, kidnaps {summary['kidnaps']} "
              f"({summary['kidnaps_recovered']} recovered); run folder {out}")
    return 0 if summary["success"] else 1


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("sim", help="run a mission in the headless simulator",
                            description="Run the mission tree against a simulated TurtleBot4 in a scenario "
                                        "(default: the bundled mission) and write a run folder. Exit 0 on "
                                        "success, 1 on failure, 2 on bad input.")
    parser.add_argument("scenario", nargs="?", help="scenario YAML (default: the bundled mission)")
    parser.add_argument("--seed", type=non_negative_int, help="random seed >= 0 (overrides the scenario's)")
    parser.add_argument("--out", metavar="DIR", help="run folder (default runs/<scenario>-seed<N>)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--realtime", type=positive_float, default=0.0, metavar="FACTOR",
                        help="pace at FACTOR (> 0) x real time (default: as fast as possible)")
    parser.add_argument("--check", action="store_true",
                        help="only check the scenario against its map (places, a legal route) and exit: "
                             "0 fine, 1 no legal route, 2 bad input")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--show-tree", action="store_true", help="print the tree whenever the active branch changes")
    parser.add_argument("--localization", choices=("mcl", "truth"), default="mcl",
                        help="pose estimate: mcl (default, Monte Carlo localization on the simulated scan) or truth (odometry + drift, snapped to the truth on relocalization)")
    parser.add_argument("--camera", choices=("geometric", "rendered"), default="geometric",
                        help="camera: geometric (projected boxes, fast) or rendered (RGB-D images through "
                             "the robot's detector -> colour -> waypoint pipeline)")
    parser.set_defaults(func=run)

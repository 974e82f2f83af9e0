"""``cone-mission bench``: random scenarios on a map, run in parallel, one table.

    cone-mission bench [--map MAP] [--scenarios N] [--seed S] [--jobs J | --scheduler ADDRESS]
                       [--config FILE] [--json] [--out DIR [--mcap] [--keep failures]] [--faults [CLASS,...]]

Exit 0 when the batch ran (whatever the missions' outcomes; see ``--min-success``), 1 when
the success rate is below ``--min-success``, 2 on bad input.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys

from mission.commands.argtypes import non_negative_int, positive_int, rate, writable_folder

FAULT_CLASS_NAMES = ("none", "detector_dropout_20", "detector_dropout_50", "false_detections", "depth_holes",
                     "nav_goal_rejected", "nav_goal_aborted", "clear_costmap_timeout", "relocalization_fails",
                     "lidar_dropout", "pose_late", "pose_missing")


def fault_classes(text: str) -> list[str]:
    """``all`` or a comma-separated list of fault class names."""
    if text == "all":
        return list(FAULT_CLASS_NAMES)
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in FAULT_CLASS_NAMES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown fault class {', '.join(unknown) or repr(text)} "
                                         f"(known: all, {', '.join(FAULT_CLASS_NAMES)})")
    return names


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bench", help="run N random scenarios on a map in parallel and print a table",
        description="Generate N random scenarios on a map (start and goal far apart, gates across "
                    "corridors, single cones, slaloms, reversed gates where a detour exists, static and "
                    "moving obstacles, kidnaps), run them in parallel processes and print success rate, "
                    "rule violations, collisions, kidnaps recovered, times and failures by reason.")
    p.add_argument("--map", metavar="MAP", default=None, help="Nav2 map YAML (default: the bundled map)")
    p.add_argument("--scenarios", "-n", metavar="N", type=positive_int, default=None,
                   help="number of scenarios (50; 30 with --faults)")
    p.add_argument("--faults", metavar="CLASS,...", nargs="?", const="all", default=None, type=fault_classes,
                   help="the fault matrix: run the batch once per fault class (all, or the named ones: "
                        f"{', '.join(FAULT_CLASS_NAMES)}) and print fault x outcome")
    p.add_argument("--seed", metavar="S", type=non_negative_int, default=1,
                   help="generator seed (1); run i uses S*1000+i")
    p.add_argument("--jobs", "-j", metavar="J", type=positive_int, default=None,
                   help=f"worker processes (default: the number of cores, {os.cpu_count()})")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the batch on a Dask cluster (tcp://host:8786; needs the 'dask' extra); "
                        "the default is --jobs local processes")
    p.add_argument("--json", action="store_true", help="print the results as JSON (progress stays on stderr)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="mission settings for every run: a mission YAML (start/goal, if any, replaced by "
                        "each scenario's) or the seed's path_config.txt")
    p.add_argument("--out", metavar="DIR", default=None, help="keep every run folder under DIR/run_NNN")
    p.add_argument("--mcap", action="store_true", help="with --out: write run.mcap in each run folder (off: speed)")
    p.add_argument("--keep", choices=("all", "failures"), default=None,
                   help="with --out: keep all run folders (default) or only those of the failed runs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--min-success", metavar="RATE", type=rate, default=None,
                   help="exit 1 when the success rate is below RATE (0..1)")
    p.add_argument("--runner", metavar="MODULE:FUNCTION", default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def _load_runner(spec: str):
    from planning.errors import InputError
    module, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise InputError(f"cannot load runner: {err}", field="--runner") from None


def run(args: argparse.Namespace) -> int:
    from mission.bench import format_table, run_bench
    from planning.errors import InputError

    if args.map is not None and not os.path.isfile(args.map):
        raise InputError("map file not found", file=args.map, field="--map")
    if args.out is not None:
        writable_folder(args.out, "--out")
    if args.keep is not None and args.out is None:
        raise InputError("needs --out DIR (where the kept run folders go)", field="--keep")
    if args.mcap and args.out is None:
        raise InputError("--mcap needs --out (runs without --out keep no folder)", field="--mcap")
    config = None
    if args.config is not None:
        from behaviours.config import load_config
        config = load_config(args.config, require_poses=False)
    runner = _load_runner(args.runner) if args.runner else None
    if runner is not None and (config is not None or args.mcap):
        raise InputError("applies to the simulator's runner only", field="--config/--mcap")
    if args.scheduler is not None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise InputError("needs dask distributed: pip install 'cone-mission[dask]'", field="--scheduler") from None
    if args.faults is not None:
        return _fault_matrix(args, runner)
    scenarios = 50 if args.scenarios is None else args.scenarios
    with contextlib.redirect_stdout(sys.stderr if args.json else sys.stdout):  # stdout: the JSON alone
        result = run_bench(args.map, scenarios, args.seed, args.jobs, runner=runner, out_root=args.out,
                           progress=not args.quiet, config=config, mcap=args.mcap, scheduler=args.scheduler,
                           keep=args.keep or "all")
    print(result.to_json() if args.json else format_table(result))
    sys.stdout.flush()
    if args.min_success is not None and result.aggregate()["success_rate"] < args.min_success:
        return 1
    return 0


def _fault_matrix(args: argparse.Namespace, runner) -> int:
    from mission.bench.batch import default_runner
    from mission.bench.faults import matrix_json, format_matrix, run_fault_matrix

    with contextlib.redirect_stdout(sys.stderr):  # stdout: the matrix alone
        results = run_fault_matrix(args.faults, args.map, 30 if args.scenarios is None else args.scenarios,
                                   args.seed, args.jobs, progress=not args.quiet, runner=runner or default_runner)
    print(matrix_json(results) if args.json else format_matrix(results))
    sys.stdout.flush()
    return 0

"""``cone-mission bench``: random scenarios on a map, run in parallel, one table.

    cone-mission bench [--map MAP] [--scenarios N] [--seed S] [--jobs J] [--json] [--out DIR [--keep failures]]

Exit 0 when the batch ran (whatever the missions' outcomes; see ``--min-success``), 1 when
the success rate is below ``--min-success``, 2 on bad input.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bench", help="run N random scenarios on a map in parallel and print a table",
        description="Generate N random scenarios on a map (start and goal far apart, gates across "
                    "corridors, single cones, slaloms, reversed gates where a detour exists, static and "
                    "moving obstacles, kidnaps), run them in parallel processes and print success rate, "
                    "rule violations, collisions, kidnaps recovered, times and failures by reason.")
    p.add_argument("--map", metavar="MAP", default=None, help="Nav2 map YAML (default: the bundled map)")
    p.add_argument("--scenarios", "-n", metavar="N", type=int, default=50, help="number of scenarios (50)")
    p.add_argument("--seed", metavar="S", type=int, default=1, help="generator seed (1); run i uses S*1000+i")
    p.add_argument("--jobs", "-j", metavar="J", type=int, default=None,
                   help=f"worker processes (default: the number of cores, {os.cpu_count()})")
    p.add_argument("--json", action="store_true", help="print the results as JSON (progress stays on stderr)")
    p.add_argument("--out", metavar="DIR", default=None, help="keep every run folder under DIR/run_NNN")
    p.add_argument("--keep", choices=("all", "failures"), default=None,
                   help="with --out: keep all run folders (default) or only those of the failed runs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--min-success", metavar="RATE", type=float, default=None,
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

    if args.scenarios < 1:
        raise InputError("must be >= 1", field="--scenarios")
    if args.jobs is not None and args.jobs < 1:
        raise InputError("must be >= 1", field="--jobs")
    if args.seed < 0:
        raise InputError("must be >= 0", field="--seed")
    if args.map is not None and not os.path.isfile(args.map):
        raise InputError("map file not found", file=args.map, field="--map")
    if args.keep is not None and args.out is None:
        raise InputError("needs --out DIR (where the kept run folders go)", field="--keep")
    runner = _load_runner(args.runner) if args.runner else None
    result = run_bench(args.map, args.scenarios, args.seed, args.jobs, runner=runner, out_root=args.out,
                       progress=not args.quiet, keep=args.keep or "all")
    print(result.to_json() if args.json else format_table(result))
    sys.stdout.flush()
    if args.min_success is not None and result.aggregate()["success_rate"] < args.min_success:
        return 1
    return 0

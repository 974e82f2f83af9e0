"""``cone-mission judge DIR [--json]``: judge a run folder by the rules (SPEC section 1).

Exit 0 when the run is complete with no rule violation and no contact, 1 on violations or
contact, 2 on a bad folder (also: the map differs from the run's), 3 when the run is
incomplete (interrupted, no summary.json, no trajectory sample).
"""
from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "judge", help="judge a run folder: cone passes, violations, gates, collisions",
        description="Judge a run folder (trajectory.csv, scenario.yaml, obstacles.csv) by the "
                    "mission rules. Exit 0: no violation and no contact; 1: violations or contact; 2: bad "
                    "folder; 3: an incomplete run (interrupted, unfinished, empty).")
    p.add_argument("run_dir", metavar="DIR", help="run folder written by `cone-mission sim --out DIR`")
    p.add_argument("--json", action="store_true", help="print the verdict as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mission.judge import format_verdict, judge_folder, verdict_json

    verdict = judge_folder(args.run_dir)
    print(verdict_json(verdict) if args.json else format_verdict(verdict, args.run_dir))
    if verdict.collisions or verdict.cone_violations:
        return 1
    return 3 if verdict.incomplete is not None else 0

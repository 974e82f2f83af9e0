"""``cone-mission judge DIR [--json]``: judge a run folder by the rules (SPEC section 1).

Exit 0 when the run has no rule violation and no contact, 1 otherwise, 2 on a bad folder.
"""
from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "judge", help="judge a run folder: cone passes, violations, gates, collisions",
        description="Judge a run folder (trajectory.csv, scenario.yaml, obstacles.csv) by the "
                    "mission rules. Exit 0: no violation and no contact; 1: otherwise; 2: bad folder.")
    p.add_argument("run_dir", metavar="DIR", help="run folder written by `cone-mission sim --out DIR`")
    p.add_argument("--json", action="store_true", help="print the verdict as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mission.judge import format_verdict, judge_folder, verdict_json

    verdict = judge_folder(args.run_dir)
    print(verdict_json(verdict) if args.json else format_verdict(verdict, args.run_dir))
    return 0 if verdict.clean else 1

"""The fault matrix (`cone-mission bench --faults`): every fault class over the same scenarios.

Each class of :data:`FAULT_CLASSES` is a ``faults:`` section (mission/faults.py) put on
every generated scenario (same map, same scenarios, same seeds as a plain bench run), and
the batch runs as usual. Each run's outcome is one of: ``success``; a ``violation`` or a
``contact`` (the judge's, whatever the reason); a ``crash`` (the run raised: reason
``error``); or a clean failure, counted by its summary reason. :func:`format_matrix` prints
fault x outcome.
"""
from __future__ import annotations

import dataclasses
import json
from collections import Counter
from pathlib import Path
from typing import Optional, Sequence, Union

from mission.bench.batch import BenchResult, default_runner, run_bench
from mission.faults import Faults
from mission.scenario import Scenario

#: the fault classes of the matrix, by name; "none" is the fault-free baseline
FAULT_CLASSES: dict[str, Faults] = {
    "none": Faults(),
    "detector_dropout_20": Faults(detector_dropout=0.2),
    "detector_dropout_50": Faults(detector_dropout=0.5),
    "false_detections": Faults(false_detections=0.1),
    "depth_holes": Faults(depth_holes=0.3),
    "nav_goal_rejected": Faults(nav_goal_rejected=0.3),
    "nav_goal_aborted": Faults(nav_goal_aborted=0.3),
    "clear_costmap_timeout": Faults(clear_costmap_timeout=1.0),
    "relocalization_fails": Faults(relocalization_fails=0.5),
    "lidar_dropout": Faults(lidar_dropout=0.2),
    "pose_late": Faults(pose_late_s=0.5),
    "pose_missing": Faults(pose_missing=0.05),
}

CRASH_REASONS = ("error", "generator_error")


class FaultRunner:
    """A bench runner that puts one fault class on every scenario (picklable for the workers)."""

    def __init__(self, faults: Faults, runner=default_runner):
        self.faults, self.runner = faults, runner

    def __call__(self, scenario: Scenario, seed: int, out_dir: Optional[Path], quiet: bool = True) -> dict:
        return self.runner(dataclasses.replace(scenario, faults=self.faults), seed, out_dir, quiet=quiet)


def outcome(row: dict) -> str:
    """success | crash | violation | contact | the reason of a clean failure."""
    if str(row.get("reason")) in CRASH_REASONS:
        return "crash"
    if int(row.get("cone_violations", 0) or 0):
        return "violation"
    if int(row.get("collisions", 0) or 0):
        return "contact"
    if row.get("success"):
        return "success"
    return str(row.get("reason"))


def matrix_row(result: BenchResult) -> dict:
    """One fault class's counts: runs, success, violation, contact, crash, clean failures by reason."""
    rows = result.rows
    outcomes = Counter(outcome(r) for r in rows)
    clean = {k: v for k, v in sorted(outcomes.items(), key=lambda kv: (-kv[1], kv[0]))
             if k not in ("success", "violation", "contact", "crash")}
    return {"runs": len(rows), "success": outcomes.get("success", 0),
            "violation": sum(1 for r in rows if int(r.get("cone_violations", 0) or 0)),
            "contact": sum(1 for r in rows if int(r.get("collisions", 0) or 0)),
            "crash": outcomes.get("crash", 0), "clean_failures": clean,
            "errors": sorted({str(r.get("error")) for r in rows if outcome(r) == "crash"})[:3]}


def run_fault_matrix(classes: Sequence[str], map_path: Optional[Union[str, Path]] = None, scenarios: int = 30,
                     seed: int = 1, jobs: Optional[int] = None, progress: bool = True, runner=default_runner,
                     stream=None) -> dict[str, BenchResult]:
    """Run the batch once per fault class (same scenarios and seeds); results by class name."""
    import sys
    stream = stream or sys.stderr
    out: dict[str, BenchResult] = {}
    for name in classes:
        if progress:
            stream.write(f"fault class {name}\n")
            stream.flush()
        out[name] = run_bench(map_path, scenarios, seed, jobs, runner=FaultRunner(FAULT_CLASSES[name], runner),
                              progress=progress)
    return out


def format_matrix(results: dict[str, BenchResult]) -> str:
    """fault x outcome, one line per fault class."""
    any_result = next(iter(results.values()))
    a = any_result.aggregate()
    wall = sum(r.wall_time_s for r in results.values())
    counts = sorted({len(r.rows) for r in results.values()})
    scenarios = (f"{counts[0]} scenarios" if len(counts) == 1 else
                 f"the first {counts[0]}-{counts[-1]} scenarios of one list (runs per class below)")
    lines = [f"cone-mission bench --faults: {scenarios} on {Path(a['map']).name}, seed {a['seed']}, "
             f"{a['jobs']} jobs, {wall:.0f} s wall",
             f"  {'fault':<24}{'success':>9}{'violation':>11}{'contact':>9}{'crash':>7}  clean failures by reason"]
    for name, result in results.items():
        m = matrix_row(result)
        clean = ", ".join(f"{k} {v}" for k, v in m["clean_failures"].items()) or "-"
        lines.append(f"  {name:<24}{m['success']:>4}/{m['runs']:<4}{m['violation']:>11}{m['contact']:>9}"
                     f"{m['crash']:>7}  {clean}")
        for err in m["errors"]:
            lines.append(f"  {'':<24}crash: {err[:100]}")
    return "\n".join(lines)


def matrix_json(results: dict[str, BenchResult]) -> str:
    return json.dumps({name: {**matrix_row(r), "aggregate": r.aggregate(),
                              "faults": dataclasses.asdict(FAULT_CLASSES[name]), "runs_detail": r.rows}
                       for name, r in results.items()}, indent=2)

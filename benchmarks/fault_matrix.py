"""Benchmark: the fault matrix (`cone-mission bench --faults`), one fault class at a time,
each class's result saved as it completes so that a long matrix can be resumed.

    python benchmarks/fault_matrix.py [--scenarios 30] [--seed 1] [--jobs 2] [--save DIR]
                                      [--classes none,detector_dropout_20,...]

With ``--save DIR`` each class's JSON (as ``cone-mission bench --faults CLASS --json``
prints it) goes to DIR/CLASS.json, and classes already there are read instead of run. Prints
the machine line and the matrix (mission.bench.faults.format_matrix).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402


def load_saved(path: Path, name: str):
    """A BenchResult back from a saved class JSON."""
    from mission.bench.batch import BenchResult
    data = json.loads(path.read_text(encoding="utf-8"))[name]
    a = data["aggregate"]
    return BenchResult(a["map"], int(a["seed"]), int(a["jobs"]), data["runs_detail"], float(a["wall_time_s"]))


def main(argv=None) -> int:
    from mission.bench.faults import FAULT_CLASSES, format_matrix, matrix_json, run_fault_matrix

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--save", type=Path, default=None)
    ap.add_argument("--classes", default=",".join(FAULT_CLASSES))
    args = ap.parse_args(argv)
    results = {}
    for name in args.classes.split(","):
        saved = args.save / f"{name}.json" if args.save else None
        if saved is not None and saved.is_file():
            results[name] = load_saved(saved, name)
            continue
        with contextlib.redirect_stdout(sys.stderr):
            results.update(run_fault_matrix([name], None, args.scenarios, args.seed, args.jobs))
        if saved is not None:
            saved.parent.mkdir(parents=True, exist_ok=True)
            saved.write_text(matrix_json({name: results[name]}), encoding="utf-8")
    print(f"machine: {cpu_name()}")
    print(format_matrix(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

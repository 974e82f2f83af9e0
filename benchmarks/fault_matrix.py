"""Benchmark: the fault matrix (`cone-mission bench --faults`), one fault class at a time,
each class's result saved as it completes so that a long matrix can be resumed.

    python benchmarks/fault_matrix.py [--scenarios 30] [--seed 1] [--jobs 2] [--save DIR]
                                      [--classes none,detector_dropout_20,...] [--readme README.md]

With ``--save DIR`` each class's JSON (as ``cone-mission bench --faults CLASS --json``
prints it) goes to DIR/CLASS.json, and classes already there are read instead of run. Prints
the machine line, the matrix (mission.bench.faults.format_matrix) and issue 11's targets:
0 crashes, violations and contacts in every class, success >= 90 % with 20 % detector
drop-out and with false detections. ``--readme FILE`` writes them between
``<!-- faults:begin -->`` and ``<!-- faults:end -->``.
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

from benchmarks._machine import machine_line  # noqa: E402
from benchmarks._readme import replace_section, section_body  # noqa: E402

MIN_SUCCESS = {"detector_dropout_20": 0.9, "false_detections": 0.9}


def targets(results) -> list[tuple[str, bool]]:
    """(what, met) for issue 11's targets over the classes in ``results``."""
    from mission.bench.faults import matrix_row

    rows = {name: matrix_row(result) for name, result in results.items()}
    out = [(f"0 {what} in every class", all(r[what] == 0 for r in rows.values()))
           for what in ("crash", "violation", "contact")]
    for name, rate in MIN_SUCCESS.items():
        if name in rows:
            r = rows[name]
            met = r["runs"] > 0 and r["success"] >= rate * r["runs"]
            out.append((f"success >= {100 * rate:.0f} % with {name}", met))
    return out


def load_saved(path: Path, name: str):
    """(BenchResult, machine line or None) back from a saved class JSON."""
    from mission.bench.batch import BenchResult
    data = json.loads(path.read_text(encoding="utf-8"))[name]
    a = data["aggregate"]
    return (BenchResult(a["map"], int(a["seed"]), int(a["jobs"]), data["runs_detail"], float(a["wall_time_s"])),
            data.get("machine"))


def main(argv=None) -> int:
    from mission.bench.faults import FAULT_CLASSES, format_matrix, matrix_json, run_fault_matrix

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--save", type=Path, default=None)
    ap.add_argument("--classes", default=",".join(FAULT_CLASSES))
    ap.add_argument("--readme", type=Path, default=None)
    args = ap.parse_args(argv)
    results, machines = {}, []
    for name in args.classes.split(","):
        saved = args.save / f"{name}.json" if args.save else None
        if saved is not None and saved.is_file():
            results[name], machine = load_saved(saved, name)
            machines.append(machine or f"{machine_line()} (now; the saved class has no machine line)")
            continue
        machines.append(machine_line())
        with contextlib.redirect_stdout(sys.stderr):
            results.update(run_fault_matrix([name], None, args.scenarios, args.seed, args.jobs))
        if saved is not None:
            saved.parent.mkdir(parents=True, exist_ok=True)
            data = json.loads(matrix_json({name: results[name]}))
            data[name]["machine"] = machines[-1]
            saved.write_text(json.dumps(data, indent=2), encoding="utf-8")
    machine = machines[0] if machines else machine_line()
    table, checks = format_matrix(results), targets(results)
    print(f"machine: {machine}\n{table}")
    for what, ok in checks:
        print(f"  target {what}: {'met' if ok else 'NOT met'}")
    if args.readme is not None:
        text = args.readme.read_text(encoding="utf-8")
        args.readme.write_text(replace_section(text, "faults", section_body(machine, table, checks)), encoding="utf-8")
        print(f"wrote the matrix into {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

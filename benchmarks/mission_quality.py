"""Benchmark: mission quality, the batches that issue 9's targets are measured on, each saved
as it completes (a long set can be resumed) and optionally written into the README.

    python benchmarks/mission_quality.py [--only default-1,default-2,diem-1] [--jobs 2]
                                         [--scenarios N] [--save DIR] [--readme README.md]

Batches (``cone-mission bench`` with these arguments, the frozen scenario mix):
  default-1: the bundled map, 200 scenarios, seed 1   (target >= 97 %, 0 violations, 0 contact,
             median time ratio on kidnap-free successes <= 1.35)
  default-2: the bundled map, 200 scenarios, seed 2   (target >= 95 %, same zeros and ratio)
  diem-1:    ../shared/maps/diem_map.yaml, 100 scenarios, seed 1 (target >= 95 %, zeros);
             skipped with a message when ../shared is not beside the checkout.

``--scenarios N``: the first N scenarios of each batch instead (a quicker look with a wider
bound; the table says how many ran). ``--save DIR``: each batch's result (rows, aggregate, the
machine line at its start) goes to DIR/NAME-N.json (N scenarios); batches already there are
read instead of run. ``--readme FILE``: each batch's table replaces the text between
``<!-- bench-NAME:begin -->`` and ``<!-- bench-NAME:end -->`` (the README's numbers come from
here, never typed in). Prints the machine line, each table and whether each target is met.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine_line  # noqa: E402
from benchmarks._readme import replace_section, section_body  # noqa: E402,F401 (re-exported)

DIEM_MAP = ROOT.parent / "shared" / "maps" / "diem_map.yaml"


@dataclass(frozen=True)
class Batch:
    """One bench batch and its targets (success rate 0..1; max median time ratio or None)."""

    name: str
    map_path: Optional[Path]
    scenarios: int
    seed: int
    min_success: float
    max_median_ratio: Optional[float]


BATCHES = {
    "default-1": Batch("default-1", None, 200, 1, 0.97, 1.35),
    "default-2": Batch("default-2", None, 200, 2, 0.95, 1.35),
    "diem-1": Batch("diem-1", DIEM_MAP, 100, 1, 0.95, None),
}


def targets(batch: Batch, aggregate: dict) -> list[tuple[str, bool]]:
    """(what, met) for each of the batch's targets, from a bench aggregate."""
    out = [(f"success >= {100 * batch.min_success:.0f} %", aggregate["success_rate"] >= batch.min_success),
           ("0 runs with cone violations", aggregate["runs_with_violations"] == 0),
           ("0 runs with contact", aggregate["runs_with_collisions"] == 0)]
    if batch.max_median_ratio is not None:
        ratio = aggregate.get("median_time_ratio")
        out.append((f"median time ratio <= {batch.max_median_ratio}",
                    ratio is not None and ratio <= batch.max_median_ratio))
    return out


def run_or_load(batch: Batch, jobs: int, save: Optional[Path]):
    """(BenchResult, machine line) of the batch: read from ``save`` when there, else run."""
    from mission.bench.batch import BenchResult, run_bench

    saved = save / f"{batch.name}-{batch.scenarios}.json" if save else None
    if saved is not None and saved.is_file():
        data = json.loads(saved.read_text(encoding="utf-8"))
        a = data["aggregate"]
        return BenchResult(a["map"], int(a["seed"]), int(a["jobs"]), data["runs"],
                           float(a["wall_time_s"])), data["machine"]
    machine = machine_line()
    result = run_bench(batch.map_path, batch.scenarios, batch.seed, jobs=jobs, progress=True)
    if saved is not None:
        saved.parent.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps({"machine": machine, "aggregate": result.aggregate(),
                                     "runs": result.rows}, indent=1), encoding="utf-8")
    return result, machine


def main(argv=None) -> int:
    from mission.bench.table import format_table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(BATCHES), help="batches, comma-separated")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--scenarios", type=int, default=None, help="run the first N of each batch")
    ap.add_argument("--save", type=Path, default=None)
    ap.add_argument("--readme", type=Path, default=None)
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = [n for n in names if n not in BATCHES]
    if unknown:
        ap.error(f"unknown batch {', '.join(unknown)} (known: {', '.join(BATCHES)})")
    readme = args.readme.read_text(encoding="utf-8") if args.readme else None
    print(f"machine now: {machine_line()}")
    for name in names:
        batch = BATCHES[name]
        if args.scenarios:
            batch = dataclasses.replace(batch, scenarios=min(batch.scenarios, args.scenarios))
        if batch.map_path is not None and not batch.map_path.is_file():
            print(f"\n{name}: skipped, {batch.map_path} is not there (../shared beside the checkout)")
            continue
        result, machine = run_or_load(batch, args.jobs, args.save)
        table, checks = format_table(result), targets(batch, result.aggregate())
        print(f"\n{name} (machine: {machine})\n{table}")
        for what, ok in checks:
            print(f"  target {what}: {'met' if ok else 'NOT met'}")
        if readme is not None:
            readme = replace_section(readme, f"bench-{name}", section_body(machine, table, checks))
    if readme is not None:
        args.readme.write_text(readme, encoding="utf-8")
        print(f"\nwrote the tables into {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

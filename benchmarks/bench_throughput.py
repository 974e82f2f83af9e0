"""Bench throughput: a frozen set of scenarios (``cone-mission bench --scenarios 50 --seed 1``).

Runs :func:`mission.bench.run_bench` on the bundled map with the frozen seed, in ``--jobs``
worker processes, and prints, with the machine: scenarios per minute, simulated seconds per
wall second and per CPU second (CPU = this process and its workers, user + sys), the peak
resident memory of one worker (``ru_maxrss`` of the reaped workers) and of this process, and
a digest of the rows (outcome, sim time, violations, collisions per scenario) so that a change
that alters the missions shows. On a shared machine compare the CPU figures.

    python benchmarks/bench_throughput.py [--scenarios 50] [--seed 1] [--jobs 2] [--readme README.md]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine_line  # noqa: E402


def _cpu(who: int) -> float:
    ru = resource.getrusage(who)
    return ru.ru_utime + ru.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    print(f"machine: {machine_line()}")
    from mission.bench import run_bench

    c0 = _cpu(resource.RUSAGE_SELF) + _cpu(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    result = run_bench(None, args.scenarios, args.seed, args.jobs, progress=False)
    wall = time.perf_counter() - w0
    cpu = _cpu(resource.RUSAGE_SELF) + _cpu(resource.RUSAGE_CHILDREN) - c0
    rows = result.rows
    sim = sum(float(r.get("sim_time_s") or 0.0) for r in rows)
    agg = result.aggregate()
    key = [(r["index"], r.get("reason"), r.get("sim_time_s"), r.get("cone_violations"), r.get("collisions"))
           for r in rows]
    digest = hashlib.sha256(json.dumps(key).encode()).hexdigest()[:16]
    worker_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"bench: {len(rows)} scenarios, seed {args.seed}, {args.jobs} jobs: {agg['successes']} successes, "
          f"{sim:.0f} s simulated")
    print(f"  wall {wall:7.1f} s: {60.0 * len(rows) / wall:6.1f} scenarios/min, {sim / wall:6.1f} sim-s per wall-s")
    print(f"  cpu  {cpu:7.1f} s: {sim / cpu:6.1f} sim-s per CPU-s (all processes, user + sys)")
    print(f"  peak memory: one worker {worker_mb:.0f} MiB, main process {self_mb:.0f} MiB (max RSS)")
    print(f"  rows digest {digest} (outcome, sim time, violations, collisions per scenario)")
    print("(wall = time.perf_counter; on a shared machine compare the cpu figures)")
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "speed-throughput"))

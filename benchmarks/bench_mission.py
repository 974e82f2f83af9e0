"""Whole-mission speed: the default mission's real-time factor, with and without the run folder.

1. The whole command, as a user runs it: ``cone-mission sim --out DIR --quiet --no-mcap`` in a
   fresh process (imports, run, the run folder of SPEC section 3 without run.mcap, whose cost
   benchmarks/bench_mcap.py reports, and mission.png), ``--runs`` times for each camera
   (geometric, rendered); wall time (time.perf_counter around the process) and CPU time of
   the child (resource.getrusage(RUSAGE_CHILDREN), user + sys). Real-time factor = sim
   time / median wall (target: geometric >= 80x on 2 cores) and sim / median CPU.
2. In this process, ``run_scenario`` alone (after a warm-up run: no imports or start-up):
   without a run folder and with one, so that the recording's cost shows.
Every run's trajectory.csv must be byte-identical (same scenario, same seed).

On a shared machine the wall figures move with the load: compare the CPU figures there.

    python benchmarks/bench_mission.py [--runs 5] [--no-rendered] [--seed 7] [--readme README.md]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine_line  # noqa: E402


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def whole_command(camera: str, runs: int, seed: int, tmp: Path) -> dict:
    """``cone-mission sim`` in fresh processes; wall, CPU, sim time and trajectory digests."""
    walls, cpus, digests, sim = [], [], set(), None
    for i in range(runs):
        out = tmp / f"{camera}-{i}"
        cmd = [sys.executable, "-m", "mission.cli", "sim", "--out", str(out), "--quiet", "--json", "--no-mcap",
               "--seed", str(seed), "--camera", camera]
        c0, w0 = _children_cpu(), time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        walls.append(time.perf_counter() - w0)
        cpus.append(_children_cpu() - c0)
        if proc.returncode not in (0, 1):
            raise SystemExit(f"cone-mission sim failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
        summary = json.loads(proc.stdout)
        sim = summary["sim_time_s"]
        digests.add(hashlib.sha256((out / "trajectory.csv").read_bytes()).hexdigest())
        files = sorted(p.name for p in out.iterdir())
    return dict(walls=walls, cpus=cpus, sim=sim, digests=digests, summary=summary, files=files)


def in_process(camera: str, seed: int, tmp: Path) -> list[tuple[str, dict]]:
    from mission.scenario import default_scenario
    from mission.sim.run import RunOptions, run_scenario

    out = []
    run_scenario(default_scenario(), RunOptions(seed=seed, camera=camera))  # warm-up: imports, caches
    for label, out_dir in (("no run folder", None), ("run folder", tmp / f"inproc-{camera}")):
        w0, c0 = time.perf_counter(), time.process_time()
        s = run_scenario(default_scenario(), RunOptions(seed=seed, camera=camera, out_dir=out_dir, mcap=False))
        out.append((label, dict(s, wall=time.perf_counter() - w0, cpu=time.process_time() - c0)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="processes per camera (median)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-rendered", action="store_true", help="geometric camera only")
    args = ap.parse_args(argv)
    print(f"machine: {machine_line()}")
    cameras = ["geometric"] + ([] if args.no_rendered else ["rendered"])
    with tempfile.TemporaryDirectory(prefix="bench-mission-") as tmp_name:
        tmp = Path(tmp_name)
        for camera in cameras:
            r = whole_command(camera, max(1, args.runs), args.seed, tmp)
            w, c = statistics.median(r["walls"]), statistics.median(r["cpus"])
            s = r["summary"]
            print(f"{camera} camera, `cone-mission sim --out DIR` ({len(r['walls'])} runs, median): "
                  f"{s['reason']} after {r['sim']:.1f} s sim, {s['ticks']} ticks")
            print(f"  wall {w:6.2f} s  -> {r['sim'] / w:6.1f}x real time   (runs: "
                  f"{', '.join(f'{x:.2f}' for x in r['walls'])})")
            print(f"  cpu  {c:6.2f} s  -> {r['sim'] / c:6.1f}x real time on CPU time")
            if camera == "geometric":
                print(f"  target (issue 14): >= 80x real time on the median wall time: "
                      f"{'met' if r['sim'] / w >= 80.0 else 'NOT met'}")
            print(f"  run folder: {', '.join(r['files'])}")
            print(f"  trajectory.csv identical over the runs: {'yes' if len(r['digests']) == 1 else 'NO'}")
            for label, summary in in_process(camera, args.seed, tmp):
                sim = summary["sim_time_s"]
                print(f"  in process (run_scenario), {label:13s}: wall {summary['wall']:6.2f} s "
                      f"({sim / summary['wall']:6.1f}x), cpu {summary['cpu']:6.2f} s ({sim / summary['cpu']:6.1f}x)")
    print("(wall = time.perf_counter; cpu = process CPU time, user + sys; on a shared machine compare cpu)")
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "speed-mission"))

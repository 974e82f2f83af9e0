"""Whole-mission speed with the rendered camera: the default mission, ``--camera rendered``.

Runs the bundled default mission (mission tree + simulator) with the rendered camera (and,
for comparison, the geometric one) and prints, with the machine: the outcome, sim time,
wall time (time.perf_counter) and CPU time of this process (time.process_time), the
real-time factors sim/wall and sim/CPU, and the camera's frame counters (frames, rendered,
dropped while busy, errors, observations). Target: the rendered run succeeds at >= 5x real
time. On a shared machine the wall figure moves with the load; the CPU figure is steadier
(run_scenario puts OpenCV on one thread for a rendered run, so CPU <= wall there).
Also checks that a second run with the same seed writes the same trajectory.csv.

    python benchmarks/bench_rendered_mission.py [--seed 7] [--no-geometric] [--detector SPEC]

``--detector`` sets the rendered camera's detector (e.g. ``color`` or ``learned``; default:
perception's default detector).
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from mission.scenario import default_scenario  # noqa: E402
from mission.sim.run import RunOptions, run_scenario  # noqa: E402


def machine() -> str:
    cpu = cpu_name()
    try:
        load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        load = "?"
    return (f"{cpu}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, numpy {np.__version__}, "
            f"OpenCV {cv2.__version__}, {platform.system()} {platform.release()}, "
            f"load average {load}")


def one(camera: str, seed: int, out: Path, detector: str = "") -> dict:
    params = None
    if detector:
        import dataclasses

        from mission.sim.params import SimParams
        params = SimParams()
        params.camera = dataclasses.replace(params.camera, detector=detector)
    w0, c0 = time.perf_counter(), time.process_time()
    s = run_scenario(default_scenario(), RunOptions(seed=seed, out_dir=out, camera=camera, params=params))
    s["_wall"], s["_cpu"] = time.perf_counter() - w0, time.process_time() - c0
    return s


def show(camera: str, s: dict) -> None:
    sim = s["sim_time_s"]
    print(f"{camera:9s}: {'SUCCESS' if s['success'] else 'FAILED'} ({s['reason']}), collisions {s['collisions']}, "
          f"violations {s['cone_violations']}, gates {s['gates_passed']}, kidnaps {s['kidnaps']} "
          f"({s['kidnaps_recovered']} recovered)")
    print(f"           sim {sim:.1f} s; loop wall {s['loop_wall_time_s']:.2f} s = x{sim / s['loop_wall_time_s']:.1f} real time; "
          f"loop CPU {s['cpu_time_s']:.2f} s = x{sim / max(s['cpu_time_s'], 1e-9):.1f}; "
          f"whole call (judge, run folder) wall {s['_wall']:.2f} s, CPU {s['_cpu']:.2f} s")
    f = s.get("camera_frames", {})
    if f:
        print("           camera " + ", ".join(f"{k} {v}" for k, v in f.items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-geometric", action="store_true", help="skip the geometric camera's run")
    ap.add_argument("--detector", default="", metavar="SPEC", help="the rendered camera's detector")
    args = ap.parse_args(argv)
    from perception.detectors import DEFAULT_DETECTOR
    print(f"machine: {machine()}")
    print(f"scenario: bundled default mission, seed {args.seed}; rendered camera's detector: "
          f"{args.detector or DEFAULT_DETECTOR}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if not args.no_geometric:
            show("geometric", one("geometric", args.seed, tmp / "geometric"))
        first = one("rendered", args.seed, tmp / "r1", args.detector)
        show("rendered", first)
        again = one("rendered", args.seed, tmp / "r2", args.detector)
        show("rendered", again)
        same = (tmp / "r1" / "trajectory.csv").read_bytes() == (tmp / "r2" / "trajectory.csv").read_bytes()
        print(f"same seed, second rendered run: trajectory.csv {'identical' if same else 'DIFFERENT'}")
        ok = first["success"] and same and first["sim_time_s"] / first["loop_wall_time_s"] >= 5.0
        print(f"target (success, >= 5x real time, deterministic): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Whole-mission speed with the rendered camera: the default mission, ``--camera rendered``.

Runs the bundled default mission (mission tree + simulator) with the rendered camera (and,
for comparison, the geometric one) and prints, with the machine: the outcome, sim time,
wall time (time.perf_counter) and CPU time of this process (time.process_time), the
real-time factors sim/wall and sim/CPU, and the camera's frame counters (frames, rendered,
dropped while busy, errors, observations). Target: the rendered run succeeds at >= 5x real
time. On a shared machine the wall figure moves with the load; the CPU figure is steadier
(run_scenario puts OpenCV on one thread for a rendered run, so CPU <= wall there).
Also checks that a second run with the same seed writes the same trajectory.csv.

    python benchmarks/bench_rendered_mission.py [--seed 7] [--no-geometric] [--detector SPEC]...
                                                [--readme README.md]

``--detector`` sets the rendered camera's detector (e.g. ``color`` or ``learned``; default:
perception's default detector); given more than once, one rendered run each (the
determinism check repeats the first). ``--readme`` also writes the output into README's
``rendered-mission`` section.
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


OUT: list = []


def emit(line: str) -> None:
    print(line)
    OUT.append(line)


def show(camera: str, s: dict) -> None:
    sim = s["sim_time_s"]
    emit(f"{camera:9s}: {'SUCCESS' if s['success'] else 'FAILED'} ({s['reason']}), collisions {s['collisions']}, "
          f"violations {s['cone_violations']}, gates {s['gates_passed']}, kidnaps {s['kidnaps']} "
          f"({s['kidnaps_recovered']} recovered)")
    emit(f"           sim {sim:.1f} s; loop wall {s['loop_wall_time_s']:.2f} s = x{sim / s['loop_wall_time_s']:.1f} real time; "
          f"loop CPU {s['cpu_time_s']:.2f} s = x{sim / max(s['cpu_time_s'], 1e-9):.1f}; "
          f"whole call (judge, run folder) wall {s['_wall']:.2f} s, CPU {s['_cpu']:.2f} s")
    f = s.get("camera_frames", {})
    if f:
        emit("           camera " + ", ".join(f"{k} {v}" for k, v in f.items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-geometric", action="store_true", help="skip the geometric camera's run")
    ap.add_argument("--detector", action="append", default=None, metavar="SPEC",
                    help="the rendered camera's detector (repeatable; default: perception's default)")
    ap.add_argument("--readme", metavar="README.md", default=None,
                    help="also write the output into README's rendered-mission section")
    args = ap.parse_args(argv)
    from perception.detectors import DEFAULT_DETECTOR
    specs = args.detector or [DEFAULT_DETECTOR]
    emit(f"machine: {machine()}")
    emit(f"scenario: bundled default mission, seed {args.seed}; rendered camera's detectors: {', '.join(specs)}")
    checks = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if not args.no_geometric:
            show("geometric", one("geometric", args.seed, tmp / "geometric"))
        for i, spec in enumerate(specs):
            first = one("rendered", args.seed, tmp / f"r{i}", spec)
            show(f"rendered, {spec}", first)
            checks.append((f"{spec}: success", bool(first["success"])))
            checks.append((f"{spec}: >= 5x real time", first["sim_time_s"] / first["loop_wall_time_s"] >= 5.0))
            if i == 0:
                again = one("rendered", args.seed, tmp / "again", spec)
                same = (tmp / f"r{i}" / "trajectory.csv").read_bytes() == (tmp / "again" / "trajectory.csv").read_bytes()
                emit(f"same seed, second rendered run ({spec}): trajectory.csv {'identical' if same else 'DIFFERENT'}")
                checks.append(("deterministic", same))
    met = "; ".join(f"{what}: {'met' if ok else 'NOT met'}" for what, ok in checks)
    emit(f"targets: {met}")
    if args.readme:
        from benchmarks._readme import replace_section
        text = Path(args.readme).read_text()
        Path(args.readme).write_text(replace_section(text, "rendered-mission", "```\n" + "\n".join(OUT) + "\n```"))
        print(f"wrote the rendered-mission section of {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Per-frame cost of the perception pipeline on one core: detect + colour + waypoint on a
400 x 400 RGB and 1280 x 720 depth frame (target: <= 10 ms with the default detector), next
to the seed's colour method (k-means, 10 attempts per box) on the same boxes.

Frames: a synthetic scene (6 cones, two gates, noisy depth with holes) and, when the shared
cone photos are there, those photos squashed to 400 x 400 like the OAK-D preview (cluttered
real scenes, a flat 3 m depth). Prints the machine, library versions and the timings.

Usage: python benchmarks/bench_perception.py [--frames N] [--data DIR]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from perception.camera import CameraModel  # noqa: E402
from perception.colour import classify_colour, seed_colour  # noqa: E402
from perception.detectors import make_detector  # noqa: E402
from perception.synthetic import SceneCone, render_scene  # noqa: E402
from perception.waypoint import compute_gates  # noqa: E402


def machine() -> str:
    cpu = cpu_name()
    return (f"{cpu}; {os.cpu_count()} logical CPUs; {platform.system()} {platform.release()}; "
            f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__}")


def time_frames(frames, detector, camera, repeats):
    """ms per frame for each stage over ``repeats`` passes of ``frames``."""
    out = {k: [] for k in ("detect", "colour", "waypoint", "total", "seed_colour")}
    n_boxes = 0
    for _ in range(repeats):
        for rgb, depth in frames:
            t0 = time.perf_counter()
            dets = detector.detect(rgb)
            t1 = time.perf_counter()
            dets = [d.with_colour(classify_colour(rgb, d.bbox)) for d in dets]   # every box, not only unknowns
            t2 = time.perf_counter()
            compute_gates(dets, camera, depth)
            t3 = time.perf_counter()
            for d in dets:
                seed_colour(rgb, d.bbox)
            t4 = time.perf_counter()
            n_boxes += len(dets)
            for k, v in (("detect", t1 - t0), ("colour", t2 - t1), ("waypoint", t3 - t2),
                         ("total", t3 - t0), ("seed_colour", t4 - t3)):
                out[k].append(1e3 * v)
    return out, n_boxes / max(1, repeats * len(frames))


def report(name, times, boxes_per_frame):
    print(f"{name}: {len(times['total'])} frames, {boxes_per_frame:.1f} boxes/frame")
    for k in ("detect", "colour", "waypoint", "total", "seed_colour"):
        v = sorted(times[k])
        p95 = v[min(len(v) - 1, int(0.95 * len(v)))]
        label = {"total": "detect+colour+waypoint", "colour": "colour (robust)",
                 "seed_colour": "seed colour, same boxes"}.get(k, k)
        print(f"  {label:24s} mean {statistics.fmean(v):7.3f} ms  median {statistics.median(v):7.3f} ms  "
              f"p95 {p95:7.3f} ms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="synthetic frames to time")
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "cones"))
    ap.add_argument("--detector", default="color")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    print(f"machine: {machine()}")
    print(f"OpenCV threads: {cv2.getNumThreads()} (one core); detector: {args.detector}; target <= 10 ms per frame")
    camera = CameraModel()
    detector = make_detector(args.detector)
    rng = np.random.default_rng(0)
    cones = [SceneCone(1.5, 0.5, "red"), SceneCone(1.5, -0.5, "yellow"), SceneCone(3.0, 0.1, "orange"),
             SceneCone(3.0, -0.9, "blue"), SceneCone(2.2, 1.3, "red"), SceneCone(4.5, -0.3, "green")]
    rgb, depth, _ = render_scene(cones, camera, rng=rng, depth_noise_m=0.02, hole_fraction=0.05)
    noise = rng.integers(-6, 7, size=rgb.shape, dtype=np.int16)
    rgb = np.clip(rgb.astype(np.int16) + noise, 0, 255).astype(np.uint8)
    time_frames([(rgb, depth)], detector, camera, 10)          # warm-up
    times, bpf = time_frames([(rgb, depth)], detector, camera, args.frames)
    report("synthetic 400x400 + 1280x720 depth", times, bpf)

    data = Path(args.data)
    if (data / "images").is_dir():
        flat = np.full((camera.depth_height, camera.depth_width), 3000, np.uint16)
        frames = [(cv2.resize(cv2.imread(str(p)), (camera.width, camera.height), interpolation=cv2.INTER_AREA), flat)
                  for p in sorted((data / "images").glob("*.jpg"))]
        times, bpf = time_frames(frames, detector, camera, 2)
        report(f"{len(frames)} cone photos squashed to 400x400 + flat depth", times, bpf)
    else:
        print(f"(no cone photos at {data}: real-image timing skipped)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

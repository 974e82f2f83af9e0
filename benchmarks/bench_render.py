"""Rendered OAK-D camera timing: ms per frame (400 x 400 RGB + 1280 x 720 depth) on the default map.

Prints the machine, then per-stage medians (geometry, RGB sensor, depth sensor) and the
whole frame's median / 90th percentile / max over poses along the default mission's route
(cones and obstacles of the default mission when it is available, else the same cones
written here), wall time (time.perf_counter) and CPU time of this process (time.process_time:
all its threads, steadier than wall on a shared machine), with OpenCV's default threads and
on one thread (a rendered mission runs OpenCV on one thread). The whole frame runs the RGB
sensor on its own thread beside the depth sensor (render_rgbd); the stages are timed one
after the other in this thread. Targets: the whole frame at
most 5 ms (issue 14; the median wall time), RGB (geometry + RGB sensor) well under 15 ms.

    python benchmarks/bench_render.py [--frames 200] [--repeats 3] [--readme README.md]
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from mission.sim.render import (RenderParams, obstacle_shapes, render_layers, render_rgbd,  # noqa: E402
                                sensor_depth, sensor_rgb)
from perception.camera import CameraModel  # noqa: E402
from planning.geometry import Pose2D  # noqa: E402
from planning.maps import default_map_path, load_map  # noqa: E402

# the default mission's route (start -> gates -> goal), map frame (m)
ROUTE = [(3.5, 12.0), (8.0, 13.0), (11.0, 13.0), (15.0, 13.2), (18.0, 13.3), (22.0, 13.0),
         (24.5, 13.0), (27.95, 12.5), (27.95, 10.3), (27.95, 7.0)]



def machine() -> None:
    print("machine:")
    print(f"  platform   {platform.platform()}")
    print(f"  cpu        {cpu_name()} ({os.cpu_count()} logical cores)")
    print(f"  python     {platform.python_version()} ({platform.python_implementation()})")
    print(f"  numpy      {np.__version__}, opencv {cv2.__version__} (threads {cv2.getNumThreads()})")
    try:
        print(f"  load avg   {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    except OSError:
        pass


def scene():
    """(cones, obstacles as a function of t, where they came from): the default mission's."""
    from mission.scenario import default_scenario
    sc = default_scenario()
    return list(sc.cones), (lambda t: obstacle_shapes(sc.obstacles, t)), "default mission"


def route_poses(n: int):
    """n poses along ROUTE, heading along it with a slow +-0.3 rad sway (a robot looking about)."""
    pts = np.asarray(ROUTE, float)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.linspace(0.0, seg.sum() * 0.999, n)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = []
    for i, si in enumerate(s):
        k = int(np.searchsorted(cum, si, side="right") - 1)
        f = (si - cum[k]) / seg[k]
        p = pts[k] + f * (pts[k + 1] - pts[k])
        yaw = math.atan2(*(pts[k + 1] - pts[k])[::-1]) + 0.3 * math.sin(i * 0.2)
        out.append((float(i) / 10.0, Pose2D(float(p[0]), float(p[1]), yaw)))
    return out


def run(frames: int, repeats: int) -> None:
    grid = load_map(default_map_path())
    cones, obstacles_at, where = scene()
    cam = CameraModel()
    params = RenderParams()
    poses = route_poses(frames)
    print("(medians over all frames; other processes on the machine inflate them: see the load average)")
    print(f"\nscene: default map {grid.width} x {grid.height} cells at {grid.resolution} m, "
          f"{len(cones)} cones, obstacles from the {where}; {frames} poses along the route, "
          f"camera {cam.width} x {cam.height} RGB + {cam.depth_width} x {cam.depth_height} depth")
    render_rgbd(grid, cones, obstacles_at(0.0), poses[0][1], cam, np.random.default_rng(0), params)  # warm-up

    default_threads = cv2.getNumThreads()
    for threads in (default_threads, 1):
        cv2.setNumThreads(threads)
        geo, rgb, dep, tot, cpu = [], [], [], [], []
        for r in range(repeats):
            rng = np.random.default_rng(r)
            for t, pose in poses:
                obs = obstacles_at(t)
                t0 = time.perf_counter()
                layers = render_layers(grid, cones, obs, pose, cam, params)
                t1 = time.perf_counter()
                sensor_rgb(layers, rng, params)
                t2 = time.perf_counter()
                sensor_depth(layers, cam, rng, params)
                t3 = time.perf_counter()
                c3 = time.process_time()
                render_rgbd(grid, cones, obs, pose, cam, rng, params)
                t4 = time.perf_counter()
                cpu.append(time.process_time() - c3)
                geo.append(t1 - t0)
                rgb.append(t2 - t1)
                dep.append(t3 - t2)
                tot.append(t4 - t3)

        def med(ts):
            return statistics.median(ts) * 1e3

        tot_sorted = sorted(tot)
        p90 = tot_sorted[int(0.9 * (len(tot_sorted) - 1))] * 1e3
        print(f"\nOpenCV threads {threads}:")
        print(f"  geometry (walls, floor, obstacles, cones) {med(geo):6.2f} ms median")
        print(f"  RGB sensor (colour, shade, noise)         {med(rgb):6.2f} ms median")
        print(f"  depth sensor (noise, holes, glare, 1280x720) {med(dep):6.2f} ms median")
        print(f"  RGB image (geometry + RGB)                {med(geo) + med(rgb):6.2f} ms median   target < 15 ms")
        print(f"  whole frame render_rgbd                   {med(tot):6.2f} ms median, {p90:.2f} ms p90, "
              f"{min(tot) * 1e3:.2f} ms min, {max(tot) * 1e3:.2f} ms max")
        print(f"  whole frame CPU time (all threads)        {med(cpu):6.2f} ms median")
        print(f"  target whole frame <= 5 ms (median wall): {'met' if med(tot) <= 5.0 else 'NOT met'}")
        print(f"  camera at 10 fps: {10 * med(tot):.0f} ms per simulated second "
              f"(at 5x real time a simulated second has 200 ms of wall time for everything)")
    cv2.setNumThreads(default_threads)


def perception_on_frames(frames: int) -> None:
    """The default detector + waypoint on the rendered frames (the rest of the camera's budget)."""
    try:
        from perception.detectors import make_detector
        from perception.waypoint import compute_gates
    except ImportError as exc:
        print(f"\nperception on rendered frames: SKIPPED ({exc})")
        return
    grid = load_map(default_map_path())
    cones, obstacles_at, _ = scene()
    cam = CameraModel()
    det = make_detector("color")
    rng = np.random.default_rng(0)
    ts, n_det, n_gate = [], 0, 0
    for t, pose in route_poses(frames):
        bgr, depth = render_rgbd(grid, cones, obstacles_at(t), pose, cam, rng)
        t0 = time.perf_counter()
        dets = det.detect(bgr)
        gates = compute_gates(dets, cam, depth)
        ts.append(time.perf_counter() - t0)
        n_det += len(dets)
        n_gate += len(gates)
    print(f"\nperception on the rendered frames (color detector + compute_gates, OpenCV threads "
          f"{cv2.getNumThreads()}): {statistics.median(ts) * 1e3:.2f} ms median; "
          f"{n_det} detections, {n_gate} gates in {frames} frames")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    machine()
    run(args.frames, args.repeats)
    perception_on_frames(args.frames)
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "speed-render"))

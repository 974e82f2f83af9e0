"""Global planner timing: DIEM seed route beside pyastar2d (ratio), the default map, costmap updates.

Prints the machine, then medians of interleaved runs (so both sides see the same machine
load). The requirement checked here: ``plan_path`` on the DIEM seed route (-19.5, 0.0) ->
(11.8, -9.81) with inflation takes at most 1.0x the time of ``pyastar2d.astar_path`` on the
same weights (issue 14), and says whether its string pulling ran compiled (planning/_prune.c). Skips a section with a message when ../shared or pyastar2d is absent.

    python benchmarks/bench_planner.py [--repeats 21] [--readme README.md]
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402

import numpy as np  # noqa: E402

from planning import planner  # noqa: E402
from planning.costmap import Costmap, build_costmap, cached_weights  # noqa: E402
from planning.maps import default_map_path, load_map  # noqa: E402
from planning.planner import plan_path  # noqa: E402
from planning.rules import Cone, make_gate  # noqa: E402

SEED_START = (-19.5, 0.0)
SEED_GOAL = (11.8, -9.81)


def version(dist: str) -> str:
    try:
        from importlib.metadata import version as v

        return v(dist)
    except Exception:
        return "not installed"


def machine() -> None:
    import os

    import cv2

    print("machine:")
    print(f"  platform   {platform.platform()}")
    print(f"  cpu        {cpu_name()} ({os.cpu_count()} logical cores)")
    print(f"  python     {platform.python_version()} ({platform.python_implementation()})")
    print(f"  numpy      {np.__version__}, opencv {cv2.__version__}, pyastar2d {version('pyastar2d')}")


def ms(ts) -> str:
    return f"{statistics.median(ts) * 1e3:8.2f} ms"


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


# glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
ALLOCATOR_MODES = ("warm", "fresh")


def set_allocator(mode: str) -> str:
    """Fix glibc's mmap threshold so both sides of a ratio see the same kind of pages.

    ``warm``: arrays up to 32 MiB come from the heap and freed memory stays there (a long-running
    planner's steady state); ``fresh``: every array over 64 KiB is a new mapping whose pages fault
    in on first touch. ``default`` restores nothing (glibc's dynamic threshold cannot be turned
    back on) and is only a label. Returns a one-line description; off glibc, says so.
    """
    import ctypes
    import ctypes.util

    if mode == "default":
        return "as left by the modes above"
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return f"{mode} requested, but this C library has no mallopt: its own policy"
    if mode == "warm":
        ok = mallopt(_M_MMAP_THRESHOLD, 32 << 20) and mallopt(_M_TRIM_THRESHOLD, 1 << 30)
        text = "warm: glibc mmap threshold fixed at 32 MiB, no trimming (memory reused)"
    else:
        ok = mallopt(_M_MMAP_THRESHOLD, 64 << 10)
        text = "fresh: glibc mmap threshold fixed at 64 KiB (each large array faults in anew)"
    return text if ok else f"{mode} requested, mallopt refused: glibc's own policy"


def compare(grid, cm, weights, s, g, repeats: int, pyastar2d) -> dict:
    """Interleaved timings of pyastar2d and plan_path (cached, unsmoothed, cold); prints them."""
    t_ref, t_plan, t_raw, t_cold = [], [], [], []
    for _ in range(repeats):
        dt, ref = timed(lambda: pyastar2d.astar_path(weights, s, g, allow_diagonal=True))
        t_ref.append(dt)
        dt, plan = timed(lambda: plan_path(cm, SEED_START, SEED_GOAL))
        t_plan.append(dt)
        dt, _ = timed(lambda: plan_path(cm, SEED_START, SEED_GOAL, smooth=False))
        t_raw.append(dt)
        fresh = Costmap(grid, cm.cost)  # no cached weights: includes their computation
        dt, _ = timed(lambda: plan_path(fresh, SEED_START, SEED_GOAL))
        t_cold.append(dt)
    ref_len = float(np.sum(np.hypot(*np.diff(ref, axis=0).T))) * grid.resolution
    med = {k: statistics.median(v) for k, v in
           dict(ref=t_ref, plan=t_plan, raw=t_raw, cold=t_cold).items()}
    r, cold = med["plan"] / med["ref"], med["cold"] / med["ref"]
    post = (med["plan"] - med["raw"]) / med["raw"]
    print(f"    pyastar2d.astar_path (same weights)      {ms(t_ref)}   path {ref_len:6.2f} m (cell polyline)")
    print(f"    plan_path auto (pyastar2d + smoothing)   {ms(t_plan)}   path {plan.length_m:6.2f} m, "
          f"cost {plan.cost:.2f}")
    print(f"    plan_path auto, smooth=False             {ms(t_raw)}")
    print(f"    plan_path auto, fresh costmap (weights)  {ms(t_cold)}")
    print(f"    RATIO plan_path / pyastar2d = {r:.2f}, cold {cold:.2f}; median of {repeats} interleaved runs; "
          f"smoothing {100 * post:.0f} % of the search")
    return {"ratio <= 1.0": r <= 1.0, "cold <= 1.3": cold <= 1.3, "else post-processing <= 10 % of the search": post <= 0.10}


def diem(repeats: int) -> None:
    print("\nDIEM seed route (-19.5, 0.0) -> (11.8, -9.81), inflation 0.45 m, robot radius 0.175 m")
    path = ROOT.parent / "shared" / "maps" / "diem_map.yaml"
    if not path.is_file():
        print(f"  SKIPPED: {path} not found (../shared sits beside the project's CI checkout only)")
        return
    t_load, grid = timed(lambda: load_map(path))
    t_build, cm = timed(lambda: build_costmap(grid))
    print(f"  map {grid.width} x {grid.height} cells at {grid.resolution} m; load {t_load * 1e3:.0f} ms, "
          f"costmap (cold) {t_build * 1e3:.1f} ms")
    weights = np.ascontiguousarray(cached_weights(cm))
    s = grid.world_to_cell(*SEED_START)[::-1]
    g = grid.world_to_cell(*SEED_GOAL)[::-1]

    if not planner.pyastar2d_available():
        print("  SKIPPED the pyastar2d comparison: pyastar2d is not installed (pip install pyastar2d)")
    else:
        import pyastar2d

        plan_path(cm, SEED_START, SEED_GOAL)  # warm-up (imports, caches)
        verdicts = []
        for mode in ALLOCATOR_MODES:
            label = set_allocator(mode)
            print(f"  allocator: {label}")
            verdicts.append(compare(grid, cm, weights, s, g, repeats, pyastar2d))
        print("  targets (issue 14), in every allocator state: "
              + "; ".join(f"{name}: {'met' if all(v[name] for v in verdicts) else 'NOT met'}"
                          for name in verdicts[0]))
        set_allocator("default")
        cell_path = plan_path(cm, SEED_START, SEED_GOAL, smooth=False).points
        t_np = [timed(lambda: planner.prune_path(cm, cell_path, compiled=False))[0] for _ in range(repeats)]
        if planner.prune_compiled_available():
            t_c = [timed(lambda: planner.prune_path(cm, cell_path, compiled=True))[0] for _ in range(repeats)]
            print(f"  string pulling (prune_path, {len(cell_path)} points): compiled {ms(t_c)}, "
                  f"numpy {ms(t_np)}; plan_path used the compiled one")
        else:
            print(f"  string pulling (prune_path, {len(cell_path)} points): numpy {ms(t_np)}; planning._prune "
                  "was not built (an editable install builds it in the source tree: pip install -e .)")
    n = max(3, repeats // 7)
    t_ex = []
    for _ in range(n):
        dt, ex = timed(lambda: plan_path(cm, SEED_START, SEED_GOAL, method="exact"))
        t_ex.append(dt)
    print(f"  exact octile A* (pure Python)              {ms(t_ex)}   path {ex.length_m:6.2f} m, cost {ex.cost:.2f}")
    dt, dj = timed(lambda: plan_path(cm, SEED_START, SEED_GOAL, use_astar=False))
    print(f"  exact Dijkstra (use_astar=False), 1 run    {dt * 1e3:8.2f} ms   cost {dj.cost:.2f}")

    rng = np.random.default_rng(0)
    ang = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    rr = rng.uniform(0.5, 12.0, 360)
    pts = np.column_stack([SEED_START[0] + rr * np.cos(ang), SEED_START[1] + rr * np.sin(ang)])
    t_pts = [timed(lambda: cm.with_obstacle_points(pts))[0] for _ in range(n)]
    print(f"  with_obstacle_points (360 points, 12 m)    {ms(t_pts)}")


def default_map(repeats: int) -> None:
    print("\nDefault map, hall (2.0, 7.0) -> north-east corner (28.0, 13.0)")
    grid = load_map(default_map_path())
    t_build, cm = timed(lambda: build_costmap(grid))
    print(f"  map {grid.width} x {grid.height} cells; costmap (cold) {t_build * 1e3:.1f} ms")
    start, goal = (2.0, 7.0), (28.0, 13.0)
    gate = make_gate(Cone(15.35, 10.0, "red"), Cone(16.25, 10.0, "yellow"))
    t_gate = [timed(lambda: build_costmap(grid, gates=[gate], robot_xy=start))[0] for _ in range(5)]
    print(f"  build_costmap with a gate (map cached)     {ms(t_gate)}")
    rows = [("exact octile A*", dict(method="exact"))]
    if planner.pyastar2d_available():
        rows.insert(0, ("auto (pyastar2d + smoothing)", dict()))
    else:
        print("  (pyastar2d not installed: auto = exact)")
    for name, kw in rows:
        ts = []
        for _ in range(max(3, repeats // 3)):
            dt, p = timed(lambda: plan_path(cm, start, goal, **kw))
            ts.append(dt)
        print(f"  plan_path {name:33s}{ms(ts)}   path {p.length_m:6.2f} m")
    dt, _ = timed(lambda: plan_path(cm, start, goal, use_astar=False))
    print(f"  plan_path Dijkstra, 1 run                  {dt * 1e3:8.2f} ms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=21, help="interleaved runs per timing (median)")
    args = ap.parse_args(argv)
    machine()
    diem(max(args.repeats, 1))
    default_map(max(args.repeats, 1))
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    raise SystemExit(run_with_readme(main, "speed-planner"))

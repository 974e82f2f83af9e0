"""The free space's Dijkstra search, compiled (planning/_dijkstra.c) against its Python version,
and what it does for the bench generator and the judge.

On the bundled map and (where ../shared is beside the checkout) the DIEM map: one search from
a few passable coarse cells with each version (checked to give the same distances), then
``generate_scenario`` for ``--scenarios`` bench scenarios (the seeds ``bench --seed 1`` draws)
and the judge's legal route (``RouteGates.on_route``) for each, with each version (the scenarios
checked to come out the same). Process CPU time (``time.process_time``); on a shared machine
compare it, and compare the two versions within one run.

    python benchmarks/bench_freespace.py [--scenarios 12] [--readme README.md]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine_line  # noqa: E402

import numpy as np  # noqa: E402

from planning import freespace  # noqa: E402
from planning.freespace import FreeSpace  # noqa: E402
from planning.maps import default_map_path, load_map  # noqa: E402

DIEM = ROOT.parent / "shared" / "maps" / "diem_map.yaml"


def cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def generate_and_judge(grid, map_path, fs, n: int):
    """``n`` scenarios of bench seed 1 and their legal routes: (scenario texts, gates on route)."""
    from mission.bench.generator import generate_scenario
    from mission.judge import pair_gates
    from mission.route import RouteGates
    texts, routes = [], []
    for i in range(n):
        gen = generate_scenario(grid, str(map_path), np.random.default_rng([1, i]), seed=i, fs=fs)
        sc = gen.scenario
        texts.append((repr(sc), gen.shortest_m))
        rg = RouteGates(grid, [g for _, _, g in pair_gates(sc.cones)], sc.obstacles, fs=fs)
        routes.append(rg.on_route((sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y)))
    return texts, routes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=12)
    args = ap.parse_args(argv)
    print(f"machine: {machine_line()}")
    if freespace._dijkstra_c is None:
        print("planning._dijkstra was not built into this source tree (pip install -e . builds it): "
              "only the Python version runs")
    maps = [("bundled map", default_map_path())] + ([("DIEM map", DIEM)] if DIEM.is_file() else [])
    if not DIEM.is_file():
        print(f"(no DIEM map at {DIEM}: the bundled map only)")
    compiled = freespace._dijkstra_c
    for label, path in maps:
        grid = load_map(str(path))
        fs = FreeSpace(grid)
        ys, xs = np.nonzero(fs.passable)
        rng = np.random.default_rng(0)
        srcs = [(int(xs[k]), int(ys[k])) for k in rng.choice(xs.size, 3, replace=False)]
        t_py, t_c, same = [], [], True
        for src in srcs:
            dt, a = cpu(lambda: fs.dijkstra(src, compiled=False))
            t_py.append(dt)
            if compiled is not None:
                dt, b = cpu(lambda: fs.dijkstra(src, compiled=True))
                t_c.append(dt)
                same &= a[0].tobytes() == b[0].tobytes() and bool(np.array_equal(a[1], b[1]))
        print(f"{label}: coarse grid {fs.passable.shape[1]} x {fs.passable.shape[0]} cells, "
              f"{int(fs.passable.sum())} passable")
        line = f"  one search (median of {len(srcs)} sources): Python {1e3 * statistics.median(t_py):7.1f} ms"
        if t_c:
            line += (f", compiled {1e3 * statistics.median(t_c):6.1f} ms "
                     f"({statistics.median(t_py) / statistics.median(t_c):.0f}x); same distances and "
                     f"predecessors: {'yes' if same else 'NO'}")
        print(line)
        try:
            freespace._dijkstra_c = None
            dt_py, out_py = cpu(lambda: generate_and_judge(grid, path, fs, args.scenarios))
        finally:
            freespace._dijkstra_c = compiled
        line = f"  {args.scenarios} bench scenarios generated and judged: Python {dt_py:6.2f} s"
        if compiled is not None:
            dt_c, out_c = cpu(lambda: generate_and_judge(grid, path, fs, args.scenarios))
            line += (f", compiled {dt_c:6.2f} s ({(dt_py - dt_c) / args.scenarios:.2f} s less a scenario); "
                     f"same scenarios and routes: {'yes' if out_py == out_c else 'NO'}")
        print(line)
    print("(process CPU time, time.process_time)")
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "speed-freespace"))

"""A large map: time and memory of each stage on a generated N x N map (default 4000 x 4000 cells).

Builds a maze-like occupancy grid (rooms on a lattice, doors between neighbours, random
pillars; 0.05 m cells, so 4000 cells = 200 m), then, printing each stage as it goes (the
progress): the map itself, its PGM + YAML written and loaded back (planning.maps), the
inflated costmap (planning.costmap.build_costmap), a plan corner to corner (plan_path, cold:
its weights included; then cached), the simulator's static world (distance field) and one
lidar scan. Each stage shows wall and CPU time (time.process_time) and the process's peak
resident memory after it (ru_maxrss). On a shared machine compare the CPU figures.

    python benchmarks/bench_large_map.py [--cells 4000] [--seed 3]
"""
from __future__ import annotations

import argparse
import math
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine_line  # noqa: E402

import numpy as np  # noqa: E402


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Stages:
    def __init__(self):
        self.n = 0

    def run(self, label: str, fn):
        self.n += 1
        print(f"[{self.n}] {label} ...", end="", flush=True)
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        print(f" wall {time.perf_counter() - w0:7.2f} s  cpu {time.process_time() - c0:7.2f} s  "
              f"peak RSS {peak_mib():7.0f} MiB", flush=True)
        return out


def maze(cells: int, rng: np.random.Generator, room: int = 100, wall: int = 4, door: int = 24) -> np.ndarray:
    """Rooms of ``room`` cells on a lattice, walls ``wall`` thick, a door to every neighbour,
    a few pillars per room (arrays [iy, ix], True = occupied)."""
    occ = np.zeros((cells, cells), dtype=bool)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = occ[:, -wall:] = True
    for k in range(room, cells - 1, room):
        occ[k:k + wall, :] = True
        occ[:, k:k + wall] = True
    for k in range(room, cells - 1, room):
        for j in range(0, cells - room + 1, room):
            a = j + wall + int(rng.integers(0, room - wall - door))
            occ[k:k + wall, a:a + door] = False  # door through a horizontal wall
            b = j + wall + int(rng.integers(0, room - wall - door))
            occ[b:b + door, k:k + wall] = False  # door through a vertical wall
    n_pillars = (cells // room) ** 2 * 2
    py = rng.integers(wall, cells - wall - 6, n_pillars)
    px = rng.integers(wall, cells - wall - 6, n_pillars)
    for y, x in zip(py, px):
        occ[y:y + 5, x:x + 5] = True
    return occ


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {machine_line()}")
    from planning.costmap import build_costmap
    from planning.maps import OccupancyGrid, load_map, save_map
    from planning.planner import plan_path

    res = 0.05
    n = int(args.cells)
    print(f"map {n} x {n} cells at {res} m ({n * res:.0f} m square); peak RSS at start {peak_mib():.0f} MiB")
    st = Stages()
    occ = st.run("generate the occupancy", lambda: maze(n, np.random.default_rng(args.seed)))
    grid = st.run("OccupancyGrid", lambda: OccupancyGrid.from_occupied(occ, res))
    with tempfile.TemporaryDirectory(prefix="bench-large-") as tmp:
        path = st.run("save PGM + YAML", lambda: save_map(grid, Path(tmp) / "large.yaml"))
        grid = st.run("load_map", lambda: load_map(path))
    cm = st.run("build_costmap (inflation)", lambda: build_costmap(grid))
    start, goal = (0.5 * 100 * res, 0.5 * 100 * res), ((n - 50) * res, (n - 50) * res)
    plan = st.run("plan_path corner to corner (cold: weights)", lambda: plan_path(cm, start, goal))
    if plan is None:
        print("  no plan (unreachable)")
    else:
        print(f"  plan {plan.length_m:.1f} m, {len(plan.cells)} cells, method {plan.method}")
    st.run("plan_path again (cached weights)", lambda: plan_path(cm, start, goal))
    from mission.sim.world import StaticMap
    static = st.run("simulator StaticMap (distance field)", lambda: StaticMap(grid))
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    st.run("one 360-beam scan", lambda: static.cast(start[0] + 1.0, start[1] + 1.0, np.cos(angles),
                                                    np.sin(angles), 12.0))
    print(f"peak RSS {peak_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

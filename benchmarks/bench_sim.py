"""Benchmark: simulator steps per second with lidar, camera and navigation active.

Runs the simulated TurtleBot4 (no mission tree) on the bundled default map: the navigation
server drives from the default mission's start to its goal with the scenario's cones given
as planning constraints, the lidar at its rate, the geometric camera and perception at 10 Hz.
Prints steps/s, the mean cost of one step (dt = 0.05 s of sim time), the real-time factor of
the simulator alone, and the cost of each part, with the machine it ran on. Times are wall
clock (time.perf_counter) and CPU time of this process (time.process_time); on a shared
machine the CPU figure is the steadier one.

    python benchmarks/bench_sim.py [--repeat 3] [--seed 7]
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402

import numpy as np  # noqa: E402

from behaviours.robot import PlanningConstraints  # noqa: E402
from mission.sim.backend import SimBackend  # noqa: E402
from mission.sim.params import SimParams  # noqa: E402
from planning.maps import default_map_path, load_map  # noqa: E402
from planning.rules import make_gate  # noqa: E402


def machine() -> str:
    cpu = cpu_name()
    return (f"{cpu}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
            f"numpy {np.__version__}, {platform.system()} {platform.release()}")


def bench_scenario():
    """The bundled default mission when its loader is there, else the same kind of world."""
    try:
        from mission.scenario import default_scenario
        return default_scenario(), "bundled default mission"
    except ImportError:
        from mission.scenario import Obstacle, Scenario
        from planning.geometry import Pose2D
        from planning.rules import Cone
        cones = [Cone(11.0, 13.5, "red"), Cone(11.0, 12.5, "yellow"), Cone(18.0, 12.7, "yellow"),
                 Cone(24.5, 13.45, "red"), Cone(24.5, 12.55, "blue"), Cone(28.65, 10.3, "orange"),
                 Cone(27.25, 10.3, "yellow")]
        obstacles = [Obstacle(box=(13.0, 12.0, 13.5, 12.5)),
                     Obstacle(circle=(20.5, 11.4, 0.25), path=((20.5, 12.9),), speed=0.25)]
        return (Scenario(start=Pose2D(3.5, 12.0, 0.0), goal=Pose2D(27.95, 7.0, -math.pi / 2),
                         cones=cones, obstacles=obstacles), "built-in stand-in for the default mission")


class Timer:
    def __init__(self):
        self.wall = 0.0
        self.cpu = 0.0
        self.n = 0

    def wrap(self, fn):
        def timed(*a, **k):
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*a, **k)
            finally:
                self.wall += time.perf_counter() - w0
                self.cpu += time.process_time() - c0
                self.n += 1
        return timed


def run_once(seed: int, profile: bool):
    scenario, what = bench_scenario()
    grid = load_map(scenario.map_path or default_map_path())
    scenario.kidnaps = []
    b = SimBackend(scenario, grid, SimParams(localization="truth"), seed)
    timers = {}
    if profile:
        for name, obj, attr in (("lidar scan", b.lidar, "scan"), ("camera frame", b.camera, "frame"),
                                ("nav command", b.nav, "command"), ("global plan", b.nav, "_replan"),
                                ("nav scan update", b.nav, "on_scan")):
            timers[name] = Timer()
            setattr(obj, attr, timers[name].wrap(getattr(obj, attr)))
    cones = list(scenario.cones)
    gates = []
    for i, a in enumerate(cones):
        for c in cones[i + 1:]:
            g = make_gate(a, c)
            if g is not None:
                gates.append(g)
    b.set_planning_constraints(PlanningConstraints(cones=tuple(cones), gates=tuple(gates)))
    gid = b.navigate_to(scenario.goal)
    steps = 0
    w0, c0 = time.perf_counter(), time.process_time()
    while b.time < 400.0 and not b.goal_state(gid).status.done:
        b.step()
        b.drain_events()
        b.take_gate_observations()
        steps += 1
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return dict(what=what, steps=steps, sim=b.time, wall=wall, cpu=cpu, status=b.goal_state(gid).status.value,
                contacts=b.contacts, plans=b.nav.plans_made, cam=b.camera.stats, timers=timers,
                scans=b.lidar.p.rate_hz)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    runs = [run_once(args.seed, profile=False) for _ in range(max(1, args.repeat))]
    best = min(runs, key=lambda r: r["cpu"])
    r = best
    print(f"world: {r['what']} on {default_map_path().name}; navigation goal {r['status']} after "
          f"{r['sim']:.1f} s sim, {r['steps']} steps, {r['plans']} global plans, contacts {r['contacts']}")
    print(f"camera: {r['cam'].frames} frames, {r['cam'].processed} processed, {r['cam'].observations} observations")
    for label, key in (("wall", "wall"), ("cpu", "cpu")):
        t = r[key]
        print(f"{label:4s}: {r['steps'] / t:8.0f} steps/s   {1e3 * t / r['steps']:.3f} ms/step   "
              f"{r['sim'] / t:6.1f}x real time (simulator alone, best of {len(runs)})")
    prof = run_once(args.seed, profile=True)
    print("parts (one profiled run, cpu ms per call / per sim second):")
    for name, tm in prof["timers"].items():
        if tm.n:
            print(f"  {name:16s} {1e3 * tm.cpu / tm.n:7.3f} ms x {tm.n:5d} calls   "
                  f"{1e3 * tm.cpu / prof['sim']:6.2f} ms per sim s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

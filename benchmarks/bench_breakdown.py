"""Where the default mission's time goes: the simulator loop split into its parts, and the tree
tick into its behaviours (issue 14's profile, as numbers a change can be checked against).

Runs the default mission in this process (after a warm-up run, so one-off imports and caches
are left out; filterpy's Kalman filter, imported by the first gate track, is imported first)
with the loop's parts wrapped in timers (process CPU time, ``time.process_time``): the tree
tick, the backend step and, inside it, the lidar, the localization (particle filter, scan
refinement, health), the camera, the nav server's scan update and its command, then the tick
records. ``self`` is the part's time not inside a part listed under it. The tree's behaviours
are timed by their ``update`` (and ``initialise`` / ``terminate``); the rest of the tick is
py_trees itself. Timers add about a microsecond a call. Also the import time of the modules a
``cone-mission sim`` loads, in a fresh process.

    python benchmarks/bench_breakdown.py [--seed 7] [--top 10] [--readme README.md]
"""
from __future__ import annotations

import argparse
import collections
import inspect
import pkgutil
import importlib
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine_line  # noqa: E402

#: (label, parent label, module, class, method): the parts of the loop that are timed
PARTS = (
    ("tree tick", "loop", "mission.runner", "MissionRunner", "_tick_tree"),
    ("backend step", "loop", "mission.sim.backend", "SimBackend", "step"),
    ("lidar scan", "backend step", "mission.sim.lidar", "Lidar", "scan"),
    ("localization", "backend step", "localization.localizer", "MclLocalizer", "update"),
    ("particle filter", "localization", "localization.mcl", "MonteCarloLocalization", "update"),
    ("sensor update", "particle filter", "localization.mcl", "MonteCarloLocalization", "_sensor_update"),
    ("refine at updates", "particle filter", "localization.mcl", "MonteCarloLocalization", "_refine"),
    ("refine between", "particle filter", "localization.mcl", "MonteCarloLocalization", "_refine_between_updates"),
    ("resample", "particle filter", "localization.mcl", "MonteCarloLocalization", "_resample"),
    ("health", "localization", "localization.localizer", None, "health_of_estimate"),
    ("camera frame", "backend step", "mission.sim.camera", None, None),
    ("nav: scan update", "backend step", "mission.sim.nav", None, "on_scan"),
    ("nav: command", "backend step", "mission.sim.nav", None, "command"),
    ("tick records", "loop", "mission.sim.run", "_Recording", "record_tick"),
    ("step records", "loop", "mission.sim.run", "_Recording", "after_step"),
)


class Timers:
    """Inclusive CPU time and calls per label; ``child`` time is subtracted from the parent's self."""

    def __init__(self):
        self.total = collections.Counter()
        self.calls = collections.Counter()

    def wrap(self, owner, name: str, label: str) -> None:
        f = getattr(owner, name)
        total, calls = self.total, self.calls

        def timed(*a, **k):
            t = time.process_time()
            try:
                return f(*a, **k)
            finally:
                total[label] += time.process_time() - t
                calls[label] += 1
        setattr(owner, name, timed)


def _find(module: str, cls, method):
    """(owner, method name) for a PARTS row; classes found by name or by having the method."""
    mod = importlib.import_module(module)
    if cls is not None:
        owner = getattr(mod, cls)
        return owner, method
    if method is None:  # the camera: the class in the module with a ``frame`` method
        for _, c in inspect.getmembers(mod, inspect.isclass):
            if c.__module__ == mod.__name__ and "frame" in c.__dict__:
                return c, "frame"
        raise LookupError(f"no camera class with frame() in {module}")
    if hasattr(mod, method) and not inspect.isclass(getattr(mod, method)):
        return mod, method
    for _, c in inspect.getmembers(mod, inspect.isclass):
        if c.__module__ == mod.__name__ and method in c.__dict__:
            return c, method
    raise LookupError(f"no {method} in {module}")


def _wrap_behaviours(timers: Timers) -> None:
    import py_trees

    import behaviours
    seen = set()
    for m in pkgutil.iter_modules(behaviours.__path__):
        mod = importlib.import_module("behaviours." + m.name)
        for _, c in inspect.getmembers(mod, inspect.isclass):
            if (issubclass(c, py_trees.behaviour.Behaviour) and c.__module__.startswith("behaviours")
                    and c not in seen):
                seen.add(c)
                for meth in ("update", "initialise", "terminate"):
                    if meth in c.__dict__:
                        timers.wrap(c, meth, f"node:{c.__name__}")


def import_time() -> tuple[float, float]:
    """Seconds to import what ``cone-mission sim`` imports in a fresh process, and of that the
    share of filterpy's Kalman filter (which imports ``scipy.stats``), imported last."""
    code = ("import time; t = time.perf_counter(); import mission.cli, mission.commands.sim, mission.sim.run, "
            "mission.runfolder, mission.drawing, cv2; k = time.perf_counter(); import filterpy.kalman; "
            "e = time.perf_counter(); print(e - t, e - k)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    total, kalman = (float(v) for v in out.stdout.split())
    return total, kalman


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--top", type=int, default=10, help="behaviours listed")
    args = ap.parse_args(argv)
    print(f"machine: {machine_line()}")
    imports, kalman = import_time()
    import filterpy.kalman  # noqa: F401  (the first gate track's one-time import, kept out of the loop)

    from mission.scenario import default_scenario
    from mission.sim.run import RunOptions, run_scenario
    run_scenario(default_scenario(), RunOptions(seed=args.seed))  # warm-up: imports, caches
    timers = Timers()
    for label, _parent, module, cls, method in PARTS:
        owner, name = _find(module, cls, method)
        timers.wrap(owner, name, label)
    _wrap_behaviours(timers)
    import mission.sim.run as run_mod
    timers.wrap(run_mod, "_run_loop", "loop")
    c0 = time.process_time()
    summary = run_scenario(default_scenario(), RunOptions(seed=args.seed))
    whole = time.process_time() - c0
    loop = timers.total["loop"]
    sim = summary["sim_time_s"]
    print(f"default mission, seed {args.seed}: {summary['reason']} after {sim:.1f} s sim, {summary['ticks']} ticks; "
          f"run_scenario {whole:.2f} s CPU ({sim / whole:.1f}x real time), of which the loop {loop:.2f} s")
    print(f"imports of `cone-mission sim` in a fresh process: {imports:.2f} s wall (not in the figures below), "
          f"of which filterpy.kalman (it imports scipy.stats; the first gate track needs it) {kalman:.2f} s")
    children = collections.defaultdict(list)
    for label, parent, *_ in PARTS:
        children[parent].append(label)

    def show(label: str, depth: int) -> None:
        t = timers.total[label]
        n = timers.calls[label]
        own = t - sum(timers.total[c] for c in children[label])
        per = f"{1e3 * t / n:7.3f} ms a call, {n:5d} calls" if n else ""
        print(f"  {'  ' * depth}{label:<{24 - 2 * depth}s} {t:6.2f} s  {100 * t / loop:5.1f} %   {per}"
              + (f"   (self {own:.2f} s)" if children[label] else ""))
        for c in children[label]:
            show(c, depth + 1)
    show("loop", 0)
    nodes = {k[5:]: v for k, v in timers.total.items() if k.startswith("node:")}
    tree = timers.total["tree tick"]
    ticks = max(summary["ticks"], 1)
    print(f"tree tick, {1e3 * tree / ticks:.3f} ms a tick: behaviours {1e3 * sum(nodes.values()) / ticks:.3f} ms, "
          f"py_trees and the rest {1e3 * (tree - sum(nodes.values())) / ticks:.3f} ms; the dearest behaviours:")
    for name, t in sorted(nodes.items(), key=lambda kv: -kv[1])[:args.top]:
        print(f"  {name:28s} {1e3 * t / ticks:7.3f} ms a tick  {100 * t / tree:5.1f} % of the tick")
    print("(process CPU time; the timers cost about a microsecond a call)")
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "speed-breakdown"))

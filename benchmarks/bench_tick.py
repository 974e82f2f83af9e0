"""Tree tick cost: the mission tree against a bare py_trees tree of the same shape, one script.

Runs the bundled default mission (geometric camera, MCL, no run folder) and times every
``MissionRunner.tick()`` (the tree and what the runner does around it). Beside it, it builds a *bare* tree of the same shape and node count: the same
py_trees composite classes with the same ``memory`` flags, py_trees decorators where the
mission tree has decorators (its own ClockTimeout becomes ``PassThrough``), and in place of each
behaviour a leaf that does one checked blackboard read (a py_trees ``Client`` with READ access)
and returns the status its mission twin has after the mission's tick, so that the bare tree ticks
the same path through the same shape. The bare tree is ticked right after every mission tick,
so both see the same machine load, and the way the runner ticks the mission tree: without
visitors or tick handlers that is the root's ``tick_once()``, not ``BehaviourTree.tick()``, whose
two walks over every node for visitors would cost the bare tree alone about a fifth of its tick.
A second bare copy ticked with ``BehaviourTree.tick()`` is timed too, for comparison with the
figures measured that way before.

Prints, with the machine: ticks, node count, the mean cost per tick of both (CPU time of this
process, ``time.process_time``, and wall time), and the ratio mission / bare (target <= 1.5).
On a shared machine the CPU figures are the ones to compare.

    python benchmarks/bench_tick.py [--repeat 3] [--seed 7] [--readme README.md]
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

import py_trees  # noqa: E402
from py_trees.common import Access, Status  # noqa: E402

from mission import runner as runner_mod  # noqa: E402
from mission.scenario import default_scenario  # noqa: E402
import mission.sim.run as run_mod  # noqa: E402
from mission.sim.run import RunOptions, run_scenario  # noqa: E402


class _Replay(py_trees.behaviour.Behaviour):
    """A bare leaf: one checked blackboard read, then the status its mission twin has now."""

    def __init__(self, name: str, twin: py_trees.behaviour.Behaviour):
        super().__init__(name=name)
        self.twin = twin
        self.bb = self.attach_blackboard_client(name=name, namespace="/bare")
        self.bb.register_key(key="value", access=Access.READ)

    def update(self) -> Status:
        _ = self.bb.value  # the one checked read
        status = self.twin.status
        return Status.SUCCESS if status == Status.INVALID else status


def bare_copy(node: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour:
    """The same shape as ``node`` out of py_trees classes, leaves replaying their twins."""
    name = node.name + " (bare)"
    if isinstance(node, py_trees.composites.Composite):
        children = [bare_copy(c) for c in node.children]
        kind = type(node)
        if isinstance(node, py_trees.composites.Parallel):
            return kind(name, policy=node.policy, children=children)
        return kind(name, memory=getattr(node, "memory", False), children=children)
    if isinstance(node, py_trees.decorators.Decorator):
        child = bare_copy(node.decorated)
        kind = type(node)
        if kind.__module__.startswith("py_trees"):
            return kind(name=name, child=child)
        return py_trees.decorators.PassThrough(name=name, child=child)
    return _Replay(name, node)


def tick_like_runner(tree: py_trees.trees.BehaviourTree) -> None:
    """Tick ``tree`` as :meth:`MissionRunner._tick_tree` ticks the mission tree."""
    if tree.visitors or tree.pre_tick_handlers or tree.post_tick_handlers:
        tree.tick()
    else:
        tree.root.tick_once()
        tree.count += 1


class _TimedRunner(runner_mod.MissionRunner):
    """MissionRunner that times each tick and, right after it, ticks the bare tree once (so
    both see the same machine load; the same way as the mission tree) and times that too,
    then a second bare copy with ``BehaviourTree.tick()``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.cpu: list[float] = []
        self.wall: list[float] = []
        self.bare_cpu: list[float] = []
        self.bare_wall: list[float] = []
        self.std_cpu: list[float] = []
        self.bare = py_trees.trees.BehaviourTree(bare_copy(self.root))
        self.bare.setup(timeout=5.0)
        self.bare_std = py_trees.trees.BehaviourTree(bare_copy(self.root))
        self.bare_std.setup(timeout=5.0)

    def tick(self):
        w0, c0 = time.perf_counter(), time.process_time()
        out = super().tick()
        c1, w1 = time.process_time(), time.perf_counter()
        tick_like_runner(self.bare)
        c2, w2 = time.process_time(), time.perf_counter()
        self.bare_std.tick()
        self.std_cpu.append(time.process_time() - c2)
        self.bare_cpu.append(c2 - c1)
        self.bare_wall.append(w2 - w1)
        self.cpu.append(c1 - c0)
        self.wall.append(w1 - w0)
        return out


def run_mission(seed: int) -> _TimedRunner:
    """The default mission with the timed runner; returns that runner."""
    made: list[_TimedRunner] = []
    original = run_mod.MissionRunner

    class Capture(_TimedRunner):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    run_mod.MissionRunner = Capture
    try:
        run_scenario(default_scenario(), RunOptions(seed=seed))
    finally:
        run_mod.MissionRunner = original
    return made[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="missions (the one with the cheapest bare tree is kept)")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    print(f"machine: {machine_line()}")
    import filterpy.kalman  # noqa: F401  (imported by the first gate track; a one-time cost kept out)
    py_trees.blackboard.Blackboard.set("/bare/value", 1)
    runs = [run_mission(args.seed) for _ in range(max(1, args.repeat))]
    r = min(runs, key=lambda x: sum(x.bare_cpu))
    nodes = list(r.root.iterate())
    bare_nodes = list(r.bare.root.iterate())
    assert len(bare_nodes) == len(nodes), (len(bare_nodes), len(nodes))
    n = len(r.cpu)
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    print(f"default mission: {n} ticks of a {len(nodes)}-node tree "
          f"({sum(1 for x in nodes if not x.children)} leaves); bare tree {len(bare_nodes)} nodes, same shape, "
          f"ticked right after each mission tick the same way")
    for label, cpu, wall in (("mission tree", r.cpu, r.wall), ("bare tree", r.bare_cpu, r.bare_wall)):
        print(f"  {label:12s} tick  cpu mean {1e3 * mean(cpu):.3f} ms  median {1e3 * statistics.median(cpu):.3f} ms"
              f"   wall mean {1e3 * mean(wall):.3f} ms")
    ratio = mean(r.cpu) / mean(r.bare_cpu)
    med = statistics.median(r.cpu) / statistics.median(r.bare_cpu)
    print(f"  RATIO mission / bare (cpu, mean) = {ratio:.2f}, median {med:.2f} "
          f"(target <= 1.5: {'OK' if ratio <= 1.5 and med <= 1.5 else 'FAIL'})")
    print(f"  (bare tree ticked with BehaviourTree.tick() instead: cpu mean {1e3 * mean(r.std_cpu):.3f} ms, "
          f"median {1e3 * statistics.median(r.std_cpu):.3f} ms; ratio {ratio * mean(r.bare_cpu) / mean(r.std_cpu):.2f}, "
          f"median {statistics.median(r.cpu) / statistics.median(r.std_cpu):.2f})")
    print("  (CPU time of this process, time.process_time: on a shared machine compare the cpu figures)")
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "speed-tick"))

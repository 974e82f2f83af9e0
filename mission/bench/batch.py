"""Running a bench batch: scenarios generated and run in worker processes (the simulator's
``mission.sim.run.run_scenario`` or an injected runner), one row per run, rows aggregated
into a :class:`BenchResult`; a progress line on stderr. Sim seconds, metres."""
from __future__ import annotations

import functools
import json
import os
import shutil
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np

from planning.freespace import FreeSpace
from mission.bench.generator import MIX_VERSION, generate_scenario, scenario_seed
from mission.scenario import Scenario

Runner = Callable[..., dict]

_WORKER: dict = {}


def _worker_freespace(map_path: Optional[str]) -> tuple[Any, FreeSpace]:
    key = str(map_path)
    if key not in _WORKER:
        from planning.maps import default_map_path, load_map
        grid = load_map(map_path or default_map_path())
        _WORKER[key] = (grid, FreeSpace(grid))
    return _WORKER[key]


def default_runner(scenario: Scenario, seed: int, out_dir: Optional[Path], quiet: bool = True,
                   config=None, mcap: bool = False) -> dict:
    """The simulator's mission loop (mission.sim.run.run_scenario) with the mission settings
    ``config`` (a MissionConfig; None: defaults); run.mcap only with ``mcap``."""
    from mission.sim.run import RunOptions, run_scenario
    return run_scenario(scenario, RunOptions(seed=seed, out_dir=out_dir, quiet=quiet, config=config, mcap=mcap))


#: the features a failure is filed under (failure taxonomy: reason x feature)
TAXONOMY_FEATURES = ("moving_obstacle", "single_cone", "slalom", "reversed_gate", "kidnap_sensed",
                     "kidnap_silent", "none")


def scenario_features(features: dict, scenario: Scenario) -> list[str]:
    """The taxonomy features of a generated scenario (``none`` when it has none of them)."""
    out = [name for name, key in (("moving_obstacle", "moving_obstacles"), ("single_cone", "single_cones"),
                                  ("slalom", "slaloms"), ("reversed_gate", "reversed_gates"))
           if int(features.get(key, 0) or 0)]
    if any(k.sensed for k in scenario.kidnaps):
        out.append("kidnap_sensed")
    if any(not k.sensed for k in scenario.kidnaps):
        out.append("kidnap_silent")
    return out or ["none"]


def _job(args: tuple) -> dict:
    index, map_path, base_seed, out_root, runner, keep = args
    grid, fs = _worker_freespace(map_path)
    seed = scenario_seed(base_seed, index)
    row: dict = {"index": index, "seed": seed}
    try:
        gen = generate_scenario(grid, map_path, np.random.default_rng([int(base_seed), int(index)]), seed=seed, fs=fs)
    except ValueError as err:
        row.update(success=False, reason="generator_error", error=str(err))
        return row
    row.update(shortest_m=round(gen.shortest_m, 3), shortest_time_s=round(gen.shortest_time_s, 2),
               features=gen.features, taxonomy=scenario_features(gen.features, gen.scenario))
    # without out_root no run folder is written: the row needs only the run's summary
    out_dir = Path(out_root) / f"run_{index:03d}" if out_root is not None else None
    t0 = time.perf_counter()
    try:
        summary = dict(runner(gen.scenario, seed, out_dir, quiet=True) or {})
    except Exception as err:  # one broken run must not end the batch
        summary = {"success": False, "reason": "error", "error": f"{type(err).__name__}: {err}"}
    row["wall_time_s"] = round(time.perf_counter() - t0, 3)
    for key in ("success", "reason", "sim_time_s", "cone_violations", "collisions", "kidnaps",
                "kidnaps_recovered", "gates_total", "gates_passed", "gates_skipped_by_kidnap", "gates_missed",
                "error", "faults"):
        if key in summary:
            row[key] = summary[key]
    row["success"] = bool(row.get("success", False))
    row.setdefault("reason", "error")
    # the time ratio only where no kidnap carried the robot (a kidnap can carry it ahead)
    if row["success"] and row.get("sim_time_s") and not int(row.get("kidnaps", 0) or 0):
        row["time_ratio"] = round(float(row["sim_time_s"]) / max(gen.shortest_time_s, 1e-9), 3)
    if keep == "failures" and row["success"] and out_root is not None:
        shutil.rmtree(out_dir, ignore_errors=True)
    return row


def wilson_lower(successes: int, n: int, z: float = 1.96) -> float:
    """The lower end of the Wilson score interval (95 % for z = 1.96) of a success rate."""
    if n <= 0:
        return 0.0
    p = successes / n
    centre = p + z * z / (2 * n)
    spread = z * (p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5
    return max(0.0, (centre - spread) / (1 + z * z / n))


def taxonomy(rows: list[dict]) -> dict[str, dict[str, int]]:
    """Failures by reason x feature: {reason: {feature: runs}}; a run counts under each of its
    features."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        if r.get("success"):
            continue
        cell = out.setdefault(failure_reason(r), {})
        for feature in r.get("taxonomy") or ["none"]:
            cell[feature] = cell.get(feature, 0) + 1
    return out


def failure_reason(row: dict) -> str:
    """Why a run failed: its summary reason, or what spoiled a run that reached the goal."""
    reason = str(row.get("reason"))
    if reason == "goal_reached":
        bad = [what for what, key in (("violations", "cone_violations"), ("collisions", "collisions"),
                                      ("gates_missed", "gates_missed")) if row.get(key)]
        return "goal_reached_with_" + "_and_".join(bad) if bad else "goal_reached_not_success"
    return reason


@dataclass
class BenchResult:
    map: str
    seed: int
    jobs: int
    rows: list[dict]
    wall_time_s: float
    config: Optional[str] = None  # the mission settings' file (None: defaults)

    def aggregate(self) -> dict:
        rows = self.rows
        n = len(rows)
        ok = [r for r in rows if r.get("success")]
        viol = [int(r.get("cone_violations", 0) or 0) for r in rows]
        coll = [int(r.get("collisions", 0) or 0) for r in rows]
        kid = sum(int(r.get("kidnaps", 0) or 0) for r in rows)
        recovered = sum(int(r["kidnaps_recovered"]) if "kidnaps_recovered" in r
                        else (int(r.get("kidnaps", 0) or 0) if r.get("success") else 0) for r in rows)
        times = [float(r["sim_time_s"]) for r in ok if r.get("sim_time_s") is not None]
        ratios = [float(r["time_ratio"]) for r in ok if r.get("time_ratio") is not None]
        fails = Counter(failure_reason(r) for r in rows if not r.get("success"))
        return {
            "map": self.map, "config": self.config, "scenarios": n, "seed": self.seed, "jobs": self.jobs,
            "mix": MIX_VERSION,
            "wall_time_s": round(self.wall_time_s, 2),
            "successes": len(ok), "success_rate": round(len(ok) / n, 4) if n else 0.0,
            "success_wilson_lower_95": round(wilson_lower(len(ok), n), 4),
            "time_ratio_runs": len(ratios),
            "cone_violations": sum(viol), "runs_with_violations": sum(1 for v in viol if v),
            "collisions": sum(coll), "runs_with_collisions": sum(1 for c in coll if c),
            "kidnaps": kid, "kidnaps_recovered": recovered,
            "mean_sim_time_s": round(float(np.mean(times)), 2) if times else None,
            "mean_time_ratio": round(float(np.mean(ratios)), 3) if ratios else None,
            "median_time_ratio": round(float(np.median(ratios)), 3) if ratios else None,
            "failures_by_reason": dict(sorted(fails.items(), key=lambda kv: (-kv[1], kv[0]))),
            "failure_taxonomy": taxonomy(rows),
        }

    def to_json(self) -> str:
        return json.dumps({**self.aggregate(), "runs": self.rows}, indent=2)


class _Progress:
    """A one-line progress bar on stderr (a line per 10 % when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = self.ok = 0
        self._last_decile = -1

    def update(self, row: dict) -> None:
        self.done += 1
        self.ok += bool(row.get("success"))
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else 0.0
        width = 30
        fill = int(round(width * self.done / max(self.total, 1)))
        line = (f"bench [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total}  ok {self.ok}  "
                f"failed {self.done - self.ok}  {el:.0f} s elapsed, eta {eta:.0f} s")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done == self.total else ""))
            self.stream.flush()
        else:
            decile = int(10 * self.done / max(self.total, 1))
            if decile != self._last_decile or self.done == self.total:
                self._last_decile = decile
                self.stream.write(line + "\n")
                self.stream.flush()


def run_bench(map_path: Optional[Union[str, Path]] = None, scenarios: int = 50, seed: int = 1,
              jobs: Optional[int] = None, runner: Optional[Runner] = None,
              out_root: Optional[Union[str, Path]] = None, progress: bool = True, config=None,
              mcap: bool = False, scheduler: Any = None, keep: str = "all") -> BenchResult:
    """Generate and run ``scenarios`` random scenarios on the map in ``jobs`` processes.

    ``runner(scenario, seed, out_dir, quiet=True) -> summary dict`` (default: the simulator,
    with the mission settings ``config`` (a MissionConfig) and run.mcap only with ``mcap``).
    ``out_root``: keep every run folder there (``run_000`` ...); else none is written
    (``out_dir=None``). ``keep``: ``all`` run folders under ``out_root``, or only the ``failures``.
    Rows come back in scenario order; the result is the same for any ``jobs``.
    ``scheduler``: a Dask scheduler address (or ``distributed.Client``): the tasks run on that
    cluster instead (mission.bench.dask_executor; ``jobs`` is then ignored), same rows.
    """
    from planning.maps import default_map_path, load_map
    map_path = str(Path(map_path).resolve()) if map_path else str(Path(default_map_path()).resolve())
    load_map(map_path)  # bad map: MapError before any process starts
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    if runner is None:
        runner = functools.partial(default_runner, config=config, mcap=mcap) if (config or mcap) else default_runner
    elif config is not None or mcap:
        raise ValueError("config and mcap apply to the default runner only")
    if out_root is not None:
        Path(out_root).mkdir(parents=True, exist_ok=True)
    if keep not in ("all", "failures"):
        raise ValueError(f"keep must be 'all' or 'failures', got {keep!r}")
    tasks = [(i, map_path, int(seed), str(out_root) if out_root is not None else None, runner, keep)
             for i in range(int(scenarios))]
    bar = _Progress(len(tasks), progress)
    t0 = time.perf_counter()
    rows = []
    if scheduler is not None:
        from mission.bench.dask_executor import run_on_dask
        rows = run_on_dask(tasks, scheduler, bar.update, job=_job)
    elif jobs == 1 or len(tasks) <= 1:
        for task in tasks:
            row = _job(task)
            rows.append(row)
            bar.update(row)
    else:
        import multiprocessing as mp
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        with ctx.Pool(min(jobs, len(tasks))) as pool:
            for row in pool.imap_unordered(_job, tasks):
                rows.append(row)
                bar.update(row)
    rows.sort(key=lambda r: r["index"])
    source = getattr(config, "source", None) if config is not None else None
    return BenchResult(map_path, int(seed), jobs, rows, time.perf_counter() - t0, config=source)


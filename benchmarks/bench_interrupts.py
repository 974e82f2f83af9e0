"""Benchmark: SIGTERM at a random time, N runs: is every run folder complete and consistent?

Starts ``cone-mission sim`` (the bundled mission, its default MCL localization) N times, each
into a fresh folder, and sends SIGTERM at a random wall time in [``--min-s``, ``--max-s``]
after the process started (uniform, from ``--seed``). A run that ended before its signal is
counted apart (it is complete anyway). Then each folder is checked: exit status 143;
summary.json with ``reason: interrupted`` and ``success: false``; mission.png; trajectory.csv
whose every row is whole and whose last time is the summary's ``sim_time_s``; ticks.jsonl and
events.jsonl whose every line is JSON and which ends the run with one ``mission_end``
(``interrupted``); scenario.yaml that loads; and ``cone-mission judge``
saying INCOMPLETE (exit 3).

    python benchmarks/bench_interrupts.py [--runs 20] [--min-s 0.5] [--max-s 20] [--seed 1]
"""
from __future__ import annotations

import argparse
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402


def _records(path: Path) -> list[dict]:
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            pass
    return out


def check_folder(out: Path) -> list[str]:
    """What is wrong with an interrupted run's folder (empty: nothing)."""
    from mission.scenario import load_scenario

    problems = []
    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        return [f"summary.json: {err}"]
    if summary.get("reason") != "interrupted" or summary.get("success") is not False:
        problems.append(f"summary says {summary.get('reason')} / success {summary.get('success')}")
    if not (out / "mission.png").is_file() or (out / "mission.png").stat().st_size == 0:
        problems.append("no mission.png")
    rows = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()
    if not rows or rows[0] != "t,x,y,yaw" or len(rows) < 2:
        problems.append("trajectory.csv without samples")
    elif any(len(r.split(",")) != 4 for r in rows[1:]):
        problems.append("a broken trajectory row")
    elif abs(float(rows[-1].split(",")[0]) - float(summary.get("sim_time_s", -1))) > 0.051:
        problems.append(f"trajectory ends at {rows[-1].split(',')[0]} s, summary says {summary.get('sim_time_s')}")
    for name in ("ticks.jsonl", "events.jsonl"):
        for number, line in enumerate((out / name).read_text(encoding="utf-8").splitlines(), start=1):
            try:
                json.loads(line)
            except ValueError:
                problems.append(f"{name}:{number} is not whole")
                break
    ends = [e for e in _records(out / "events.jsonl") if e.get("type") == "mission_end"]
    if [e.get("reason") for e in ends] != ["interrupted"]:
        problems.append(f"events.jsonl: mission_end records {[e.get('reason') for e in ends]}, not one 'interrupted'")
    try:
        load_scenario(out / "scenario.yaml")
    except ValueError as err:
        problems.append(f"scenario.yaml: {err}")
    judged = subprocess.run([sys.executable, "-m", "mission.cli", "judge", str(out)], capture_output=True,
                            text=True, cwd=ROOT, timeout=300)
    if judged.returncode != 3 or "INCOMPLETE" not in judged.stdout:
        problems.append(f"judge exit {judged.returncode}: {judged.stdout.strip().splitlines()[-1:]}")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--min-s", type=float, default=0.5)
    ap.add_argument("--max-s", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    print(f"machine: {cpu_name()}")
    complete = finished_first = 0
    with tempfile.TemporaryDirectory(prefix="cone-interrupts-") as root:
        for i in range(args.runs):
            out = Path(root) / f"run_{i:02d}"
            at = rng.uniform(args.min_s, args.max_s)
            t0 = time.perf_counter()
            proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "sim", "--out", str(out), "--quiet"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
            try:
                proc.wait(timeout=at)
                finished_first += 1
                print(f"run {i:2d}: finished before its signal at {at:5.1f} s (exit {proc.returncode})")
                continue
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGTERM)
            stdout, stderr = proc.communicate(timeout=600)
            took = time.perf_counter() - t0
            ended = out / "summary.json"
            if ended.is_file() and json.loads(ended.read_text(encoding="utf-8")).get("reason") != "interrupted":
                # the run had ended and written its record; the signal reached the exiting process
                finished_first += 1
                print(f"run {i:2d}: finished before its signal at {at:5.1f} s (the signal reached the "
                      f"exiting process: exit {proc.returncode})")
                continue
            problems = [] if proc.returncode == 143 else [f"exit {proc.returncode}: {stderr.strip()[-200:]}"]
            if out.is_dir():
                problems += check_folder(out)
            else:
                problems.append("no run folder")
            summary = {}
            if (out / "summary.json").is_file():
                summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            complete += not problems
            print(f"run {i:2d}: SIGTERM at {at:5.1f} s wall, exit {proc.returncode}, stopped at sim "
                  f"{summary.get('sim_time_s', '-')} s, {took:5.1f} s in all: "
                  f"{'complete, judged INCOMPLETE' if not problems else '; '.join(problems)}")
    signalled = args.runs - finished_first
    print(f"{complete}/{signalled} interrupted runs left a complete, consistent run folder judged "
          f"incomplete ({finished_first} finished before their signal)")
    return 0 if complete == signalled else 1


if __name__ == "__main__":
    sys.exit(main())

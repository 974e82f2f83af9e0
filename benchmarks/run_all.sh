#!/usr/bin/env bash
# Runs every benchmark and accuracy script in sequence and prints their numbers (the README
# quotes this output with the machine line each script prints). Needs ../shared for the
# DIEM map and the cone photos; scripts that need it skip with a message when it is absent.
# Usage: bash benchmarks/run_all.sh [python]   (about 10-20 minutes on 2 cores)
set -u
PY=${1:-python}
cd "$(dirname "$0")/.."
run() { echo; echo "### $*"; "$PY" "$@" 2>&1; }
run benchmarks/bench_planner.py
run benchmarks/bench_tick.py
run benchmarks/bench_breakdown.py
run benchmarks/bench_mission.py
run benchmarks/bench_throughput.py
run benchmarks/bench_large_map.py
run benchmarks/bench_sim.py
run benchmarks/bench_mcap.py
run benchmarks/bench_rendered_mission.py
run benchmarks/bench_perception.py
run benchmarks/eval_detector.py
run benchmarks/bench_render.py
run benchmarks/bench_mcl.py
run benchmarks/bench_mcl.py --tracking
echo; echo "### cone-mission bench --scenarios 50"; "$PY" -m mission.cli bench --scenarios 50 --seed 1 --quiet 2>&1

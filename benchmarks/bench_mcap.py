"""Benchmark: what run.mcap costs the default mission (file size, CPU time, messages per topic).

Runs the bundled default mission with and without run.mcap (alternating, best of --repeat by
CPU time of this process, the steadier figure on a shared machine) and prints the difference,
where it goes (CPU in the recording's per-step, per-tick and per-event calls, and in writing
the file), the file's size and its messages per topic, with the machine it ran on.

    python benchmarks/bench_mcap.py [--repeat 2] [--camera geometric|rendered]
"""
from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402


class Parts:
    """CPU seconds and calls of the recording's entry points during one run."""

    NAMES = (("SimRecording", "step"), ("SimRecording", "tick"), ("SimRecording", "event"),
             ("McapSink", "write"))

    def __init__(self):
        from mission.mcap import sim_record, writer
        self.classes = {"SimRecording": sim_record.SimRecording, "McapSink": writer.McapSink}
        self.acc = {f"{c}.{m}": [0.0, 0] for c, m in self.NAMES}
        self.saved = []

    def __enter__(self):
        for c, m in self.NAMES:
            cls = self.classes[c]
            orig = getattr(cls, m)
            slot = self.acc[f"{c}.{m}"]

            def timed(*a, _orig=orig, _slot=slot, **k):
                t0 = time.process_time()
                try:
                    return _orig(*a, **k)
                finally:
                    _slot[0] += time.process_time() - t0
                    _slot[1] += 1
            self.saved.append((cls, m, orig))
            setattr(cls, m, timed)
        return self

    def __exit__(self, *exc):
        for cls, m, orig in self.saved:
            setattr(cls, m, orig)


def run_once(mcap: bool, camera: str, parts: bool = False) -> tuple[float, dict, Path, dict]:
    from mission.scenario import default_scenario
    from mission.sim.run import RunOptions, run_scenario

    out = Path(tempfile.mkdtemp(prefix="bench-mcap-"))
    if parts:
        with Parts() as p:
            c0 = time.process_time()
            summary = run_scenario(default_scenario(), RunOptions(out_dir=out, camera=camera, mcap=mcap))
            cpu = time.process_time() - c0
        return cpu, summary, out, p.acc
    c0 = time.process_time()
    summary = run_scenario(default_scenario(), RunOptions(out_dir=out, camera=camera, mcap=mcap))
    return time.process_time() - c0, summary, out, {}


def main(argv=None) -> int:
    import mcap
    import numpy as np
    from mcap.reader import make_reader

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--camera", choices=("geometric", "rendered"), default="geometric")
    args = ap.parse_args(argv)
    print(f"machine: {cpu_name()}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
          f"numpy {np.__version__}, mcap {getattr(mcap, '__version__', '?')}")
    best = {True: None, False: None}
    keep = None
    for _ in range(max(1, args.repeat)):
        for with_mcap in (False, True):
            cpu, summary, out, _ = run_once(with_mcap, args.camera)
            if best[with_mcap] is None or cpu < best[with_mcap][0]:
                best[with_mcap] = (cpu, summary)
                if with_mcap:
                    if keep is not None:
                        shutil.rmtree(keep, ignore_errors=True)
                    keep = out
                    continue
            shutil.rmtree(out, ignore_errors=True)
    (c_off, s_off), (c_on, s_on) = best[False], best[True]
    path = keep / "run.mcap"
    size = path.stat().st_size
    print(f"default mission, camera {args.camera}: {s_on['reason']} after {s_on['sim_time_s']:.1f} s sim "
          f"(same run without: {s_off['reason']}, {s_off['sim_time_s']:.1f} s)")
    print(f"cpu time: {c_off:.2f} s without run.mcap, {c_on:.2f} s with (+{c_on - c_off:.2f} s, "
          f"{100 * (c_on - c_off) / c_off:+.1f} %), best of {args.repeat}")
    print(f"run.mcap: {size / 1e6:.2f} MB ({size / 1e3 / s_on['sim_time_s']:.1f} kB per sim s), zstd chunks")
    counts, raw = {}, {}
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
            raw[ch.topic] = raw.get(ch.topic, 0) + len(m.data)
    _, _, pout, acc = run_once(True, args.camera, parts=True)
    shutil.rmtree(pout, ignore_errors=True)
    print("where it goes (one more run with the calls timed; the write is inside the others):")
    for name, (cpu, n) in acc.items():
        print(f"  {name:22s} {cpu:6.2f} s cpu  {n:6d} calls  {1e6 * cpu / max(n, 1):7.1f} us each")
    print("messages per topic (count, uncompressed MB):")
    for topic in sorted(counts, key=lambda k: -raw[k]):
        print(f"  {topic:34s} {counts[topic]:6d}  {raw[topic] / 1e6:7.2f}")
    shutil.rmtree(keep, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Relocalization rate after kidnaps (library level: a kinematic robot, no behaviour tree).

    python benchmarks/bench_relocalization.py                  # DIEM map (../shared/maps)
    python benchmarks/bench_relocalization.py --map default    # the bundled default map
    python benchmarks/bench_relocalization.py --map room --trials 100
    python benchmarks/bench_relocalization.py --silent         # silent kidnaps (no flag)

Each trial: the robot tracks its pose for a few seconds, is kidnapped to a random free pose
(clearance >= 0.4 m) and set down; a move that would bring it within 0.18 m of a wall is
not made (bumper). Sensed: relocalization starts at set-down. Silent: the
filter is not told; the health monitor has to notice, then relocalization starts. The
relocalization is ``start_relocalization`` (a global scan-matched seed) plus the seed's
manoeuvre (a circle of radius 0.2 m at 0.2 m/s, then standing still for a third of its
time, repeated). Noise: true motion = odometry perturbed with AMCL's model (alpha 0.2)
per 0.1 s step, lidar sigma 0.03 m, scans at 5 Hz.

Printed per map: the share of trials relocalized (true error < 0.2 m and < 10 deg, counted
from set-down, and the convergence check satisfied) within 30 s and 60 s, the time
distribution, and the exceptions where health said "localized" while the true error
exceeded 0.5 m. Sim time only; wall time is printed for information.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_mcl import LIDAR, load_diem, machine, perturb_motion  # noqa: E402
from localization.field import DistanceField  # noqa: E402
from localization.health import HealthMonitor, health_of_estimate, health_value  # noqa: E402
from localization.mcl import MonteCarloLocalization  # noqa: E402
from localization.raycast import simulate_scan  # noqa: E402
from localization.relocalization import ConvergenceCheck, RelocalizationLog, start_relocalization  # noqa: E402
from localization.scanmatch import GlobalMatcher  # noqa: E402
from localization.se2 import compose  # noqa: E402
from planning.geometry import Pose2D, wrap_angle  # noqa: E402

DT = 0.1
SCAN_PERIOD = 0.2
PARAMS = None  # MclParams override (None = defaults)


def random_pose(field, ix, iy, rng) -> Pose2D:
    j = rng.integers(ix.size)
    x, y = field.cell_centre(ix[j], iy[j])
    r = field.resolution
    return Pose2D(float(x + rng.uniform(-r / 2, r / 2)), float(y + rng.uniform(-r / 2, r / 2)),
                  float(rng.uniform(-math.pi, math.pi)))


def manoeuvre(t: float) -> tuple[float, float]:
    """The seed's relocalize manoeuvre: circle r = 0.2 m at 0.2 m/s, then still for a third."""
    circle = 2 * math.pi * 0.2 / 0.2
    period = circle * 4.0 / 3.0
    return (0.2, 1.0) if (t % period) < circle else (0.0, 0.0)


def trial(grid, field, matcher, ix, iy, rng, silent: bool, limit: float, verbose: bool = False):
    mcl = MonteCarloLocalization(grid, PARAMS, rng=np.random.default_rng(int(rng.integers(1 << 31))),
                                 distance_field=field, matcher=matcher)
    truth = random_pose(field, ix, iy, rng)
    mcl.init_pose(truth, 0.05, 0.03)
    odom = Pose2D(0.0, 0.0, 0.0)
    mon, chk, log = HealthMonitor(), ConvergenceCheck(), RelocalizationLog()
    t, next_scan = 0.0, 0.0
    exceptions = 0
    window = 0
    kidnap_t = 3.0
    down = None
    reloc_started = None
    detect_delay = None
    relocalized_at = None
    while t < kidnap_t + limit:
        if down is None and t >= kidnap_t:
            truth = random_pose(field, ix, iy, rng)
            down = t
            if not silent:
                log.start(t, "kidnap", sensed=True)
                reloc_started = t
                mon.reset(localized=False)
                chk.reset()
                start_relocalization(mcl)  # seeded from the next scan
        # motion: before the kidnap drive slowly in a circle (tracking), after it the manoeuvre
        if reloc_started is not None:
            v, w = manoeuvre(t - reloc_started)
        else:
            v, w = 0.15, 0.3
        step = Pose2D(v * DT, 0.0, w * DT)
        moved = compose(truth, perturb_motion(step, (0.2,) * 4, rng))
        if field.distance(np.array([moved.x]), np.array([moved.y]))[0] >= 0.18:
            truth = moved
            odom = compose(odom, step)
        # else: the bumper stops the robot (no motion, no odometry)
        t += DT
        if t + 1e-9 < next_scan:
            continue
        next_scan += SCAN_PERIOD
        scan = simulate_scan(field, truth, LIDAR, noise_std=0.03, rng=rng, stamp=t)
        mcl.update(odom, scan)
        est = mcl.pose_at(odom)
        if est is None:
            continue
        e = mcl.estimate
        h = health_of_estimate(field, e, est, scan)
        localized = mon.update(t, h)
        err = math.hypot(est.x - truth.x, est.y - truth.y)
        aerr = abs(wrap_angle(est.yaw - truth.yaw))
        if localized and err > 0.5:
            if down is not None and reloc_started is None:
                window += 1          # silent kidnap not yet noticed (the detection delay)
            else:
                exceptions += 1
        if down is None:
            continue
        if reloc_started is None and not localized:
            detect_delay = t - down
            reloc_started = t
            log.start(t, "silent_kidnap", sensed=False)
            mon.reset(localized=False)
            chk.reset()
            start_relocalization(mcl, scan=scan)
            continue
        if reloc_started is not None and not chk.converged:
            if chk.update_from_estimate(t, mon.smoothed, mcl.estimate):
                log.converged(t, est, truth)
        # relocalized: the check says so and the true error is within tolerance (a check that
        # fired on a wrong pose counts once the filter has found the right one)
        if chk.converged and relocalized_at is None and err < 0.2 and aerr < math.radians(10):
            relocalized_at = t
        if chk.converged and relocalized_at is None and not localized:
            # health noticed a wrong convergence: relocalize again
            log.start(t, "relocalization_lost", sensed=False)
            mon.reset(localized=False)
            chk.reset()
            start_relocalization(mcl, scan=scan)
        if relocalized_at is not None:
            break
    if verbose:
        print(f"  set down at ({truth.x:.2f}, {truth.y:.2f}, {truth.yaw:.2f}); estimate "
              f"({est.x:.2f}, {est.y:.2f}, {est.yaw:.2f}); relocalized "
              f"{'at %.1f s' % (relocalized_at - down) if relocalized_at else 'no'}; attempts {len(log.attempts)}; "
              f"exceptions {exceptions}; hypotheses {[(round(h.pose.x, 1), round(h.pose.y, 1), round(h.score, 3)) for h in mcl.last_hypotheses[:4]]}")
    return (None if relocalized_at is None else relocalized_at - down), detect_delay, exceptions, window, len(log.attempts)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", choices=("default", "diem", "room"), default="diem")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--silent", action="store_true")
    ap.add_argument("--limit", type=float, default=60.0, help="sim seconds per trial after set-down")
    ap.add_argument("--verbose", action="store_true", help="one line per trial")
    a = ap.parse_args()
    if a.map == "default":
        from planning.maps import default_map_path, load_map
        grid, name = load_map(default_map_path()), "default map (planning/data)"
    elif a.map == "diem":
        grid = load_diem()
        if grid is None:
            print("diem map not found (../shared/maps/diem_map.yaml); use --map room")
            return 0
        name = "diem_map"
    else:
        from tests.localization.loc_helpers import asymmetric_room
        grid, name = asymmetric_room(), "synthetic room"
    field = DistanceField(grid)
    matcher = GlobalMatcher(field)
    ix, iy = field.free_cells(0.4)
    rng = np.random.default_rng(a.seed)
    w0 = time.perf_counter()
    times, delays, exc, win, attempts = [], [], 0, 0, []
    for _ in range(a.trials):
        tt, dd, ee, ww, na = trial(grid, field, matcher, ix, iy, rng, a.silent, a.limit, a.verbose)
        times.append(tt)
        if dd is not None:
            delays.append(dd)
        exc += ee
        win += ww
        attempts.append(na)
    wall = time.perf_counter() - w0
    ok = np.array([t for t in times if t is not None])
    n = len(times)
    print(f"machine: {machine()}")
    print(f"map: {name}; {n} trials, {'silent' if a.silent else 'sensed'} kidnaps to random free poses, "
          f"seed {a.seed}; motion noise AMCL alpha 0.2 per {DT} s, lidar sigma 0.03 m, scans {1 / SCAN_PERIOD:.0f} Hz")
    print(f"relocalized (< 0.2 m, < 10 deg, from set-down): within 30 s {np.sum(ok <= 30.0)}/{n} "
          f"({np.mean([t is not None and t <= 30 for t in times]):.0%}), within 60 s {np.sum(ok <= 60.0)}/{n} "
          f"({np.mean([t is not None and t <= 60 for t in times]):.0%})")
    if ok.size:
        print(f"time to relocalize (s): median {np.median(ok):.1f}, p90 {np.percentile(ok, 90):.1f}, "
              f"max {ok.max():.1f}; histogram 0-5/5-10/10-20/20-30/30-60 s: "
              f"{np.histogram(ok, bins=[0, 5, 10, 20, 30, 60])[0].tolist()}")
    if a.silent:
        d = np.array(delays)
        if d.size:
            print(f"silent kidnap detected after (s): median {np.median(d):.1f}, max {d.max():.1f}, "
                  f"undetected {n - d.size}")
    print(f"health said localized while the error exceeded 0.5 m: {exc} scans "
          f"(plus {win} scans inside the silent-kidnap detection delay); "
          f"relocalization attempts per trial: mean {np.mean(attempts):.2f}")
    print(f"wall time {wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmarks of localization/ (prints numbers and the machine; asserts nothing).

    python benchmarks/bench_mcl.py                 # one MCL update: 2000 particles x 60 beams
    python benchmarks/bench_mcl.py --tracking      # DIEM map: drive the seed's route, tracking RMSE
    python benchmarks/bench_mcl.py --health        # health match fraction at true vs wrong poses
    python benchmarks/bench_mcl.py --matcher       # global scan matcher: time and hit rate

The update benchmark times the vectorised filter step (motion model + likelihood field +
KLD resampling + estimate) on the DIEM map (../shared/maps/diem_map.yaml, or the synthetic
room when the shared data is absent) next to a plain per-particle Python loop of the same
motion and sensor models, and prints the ratio. Wall-clock timing uses time.perf_counter.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import cpu_name  # noqa: E402

from localization.field import DistanceField  # noqa: E402
from localization.health import scan_match_fraction  # noqa: E402
from localization.mcl import MclParams, MonteCarloLocalization, angle_diff  # noqa: E402
from localization.raycast import simulate_scan  # noqa: E402
from localization.scanmatch import GlobalMatcher  # noqa: E402
from localization.se2 import compose  # noqa: E402
from planning.geometry import Pose2D, wrap_angle  # noqa: E402

LIDAR = Pose2D(-0.04, 0.0, math.pi / 2)   # TurtleBot4 RPLIDAR: yawed +90 deg in base_link
SEED_START = Pose2D(-19.5, 0.0, 0.0)      # path_config.txt: NORTH = 0 deg
SEED_GOAL = Pose2D(11.8, -9.81, 0.0)


# -- data ------------------------------------------------------------------------------
class _Grid:
    def __init__(self, occ, free, res, origin, source):
        self.occupied, self.free = occ, free
        self.unknown = ~occ & ~free
        self.resolution, self.origin, self.source = res, origin, source
        self.height, self.width = occ.shape


def shared_dir() -> Path:
    env = os.environ.get("CONE_MISSION_SHARED")
    return Path(env) if env else ROOT.parent / "shared"


def load_diem():
    """The DIEM map through planning.maps when it exists, else read with cv2 + yaml."""
    path = shared_dir() / "maps" / "diem_map.yaml"
    if not path.exists():
        return None
    try:
        from planning.maps import load_map  # type: ignore
        return load_map(path)
    except ImportError:
        pass
    import cv2
    import yaml
    meta = yaml.safe_load(path.read_text())
    img = cv2.imread(str(path.parent / meta["image"]), cv2.IMREAD_UNCHANGED).astype(float)
    p = img / 255.0 if meta.get("negate", 0) else (255.0 - img) / 255.0
    occ = (p > meta["occupied_thresh"])[::-1].copy()
    free = (p < meta["free_thresh"])[::-1].copy()
    return _Grid(occ, free, float(meta["resolution"]), tuple(meta["origin"][:2]), str(path))


def load_map_or_room():
    grid = load_diem()
    if grid is not None:
        return grid, "diem_map"
    from tests.localization.loc_helpers import asymmetric_room
    return asymmetric_room(), "synthetic room (shared data absent)"


def machine() -> str:
    cpu = cpu_name()
    import cv2
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}, "
            f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__}")


# -- plain loop reference ----------------------------------------------------------------
def loop_update(xs, ys, ts, ws, old, new, alphas, pts, field, p: MclParams, range_max, rng):
    """The same motion + likelihood-field step, one particle and one beam at a time."""
    a1, a2, a3, a4 = alphas
    dx, dy = new.x - old.x, new.y - old.y
    trans = math.hypot(dx, dy)
    rot1 = 0.0 if trans < 0.01 else wrap_angle(math.atan2(dy, dx) - old.yaw)
    rot2 = wrap_angle(wrap_angle(new.yaw - old.yaw) - rot1)
    r1n = min(abs(rot1), abs(wrap_angle(rot1 - math.pi)))
    r2n = min(abs(rot2), abs(wrap_angle(rot2 - math.pi)))
    denom = 2.0 * p.sigma_hit ** 2
    zr = p.z_rand / range_max
    res, ox, oy = field.resolution, field.origin[0], field.origin[1]
    dist = field.dist
    total = 0.0
    for i in range(len(xs)):
        r1h = rot1 - rng.normal(0.0, math.sqrt(a1 * r1n * r1n + a2 * trans * trans))
        th = trans - rng.normal(0.0, math.sqrt(a3 * trans * trans + a4 * r1n * r1n + a4 * r2n * r2n))
        r2h = rot2 - rng.normal(0.0, math.sqrt(a1 * r2n * r2n + a2 * trans * trans))
        x = xs[i] + th * math.cos(ts[i] + r1h)
        y = ys[i] + th * math.sin(ts[i] + r1h)
        t = wrap_angle(ts[i] + r1h + r2h)
        xs[i], ys[i], ts[i] = x, y, t
        c, s = math.cos(t), math.sin(t)
        pw = 1.0
        for bx, by in pts:
            ex, ey = x + c * bx - s * by, y + s * bx + c * by
            ix, iy = int(math.floor((ex - ox) / res)), int(math.floor((ey - oy) / res))
            if 0 <= ix < field.width and 0 <= iy < field.height:
                z = float(dist[iy, ix])
            else:
                z = field.max_dist
            pz = p.z_hit * math.exp(-z * z / denom) + zr
            pw += pz * pz * pz
        ws[i] *= pw
        total += ws[i]
    for i in range(len(ws)):
        ws[i] /= total


def timeit(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def bench_update(repeat: int) -> None:
    grid, name = load_map_or_room()
    field = DistanceField(grid)
    p = MclParams()
    rng = np.random.default_rng(0)
    truth = SEED_START if name == "diem_map" else Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, LIDAR, noise_std=0.03, rng=rng)
    mcl = MonteCarloLocalization(grid, p, rng=1, distance_field=field)
    mcl.init_pose(truth, 0.3, 0.2)
    n = p.max_particles
    x0, y0, t0 = mcl.x.copy(), mcl.y.copy(), mcl.yaw.copy()
    pts = mcl.scan_points(scan)
    tab = mcl.table_for(scan.range_max)
    odoms = [Pose2D(0.26 * k, 0.0, 0.0) for k in range(2 * repeat + 2)]
    mcl.update(odoms[0], scan)
    state = {"k": 0}

    def full():
        state["k"] += 1
        mcl.x, mcl.y, mcl.yaw = x0.copy(), y0.copy(), t0.copy()
        mcl.w = np.full(n, 1.0 / n)
        mcl.update(odoms[state["k"]], scan)

    def sensor_only():
        tab.beam_likelihood(x0, y0, t0, pts)

    from localization.mcl import sample_motion_model_odometry

    def same_work():  # what the loop does: motion model + likelihood field + normalisation
        x, y, t = sample_motion_model_odometry(x0, y0, t0, Pose2D(0, 0, 0), Pose2D(0.26, 0.0, 0.0),
                                               (p.alpha1, p.alpha2, p.alpha3, p.alpha4), rng)
        w = tab.beam_likelihood(x, y, t, pts) / n
        w /= w.sum()

    full_ms = timeit(full, repeat)
    mcl.params.refine_estimate = False
    filter_ms = timeit(full, repeat)
    mcl.params.refine_estimate = True
    sensor_ms = timeit(sensor_only, repeat)
    same_ms = timeit(same_work, repeat)

    def loop():
        xs, ys, ts = list(x0), list(y0), list(t0)
        ws = [1.0 / n] * n
        loop_update(xs, ys, ts, ws, Pose2D(0, 0, 0), Pose2D(0.26, 0.0, 0.0), (p.alpha1, p.alpha2, p.alpha3, p.alpha4),
                    [tuple(q) for q in pts], field, p, scan.range_max, rng)

    loop_ms = timeit(loop, max(3, repeat // 40))
    med_full, med_filter, med_sensor, med_same, med_loop = (
        statistics.median(v) for v in (full_ms, filter_ms, sensor_ms, same_ms, loop_ms))
    print(f"machine: {machine()}")
    print(f"map: {name}, {field.width} x {field.height} cells at {field.resolution} m")
    print(f"particles {n}, beams used {len(pts)} (max_beams {p.max_beams})")
    print(f"vectorised filter update (motion + likelihood field + KLD resample + estimate): "
          f"median {med_filter:.3f} ms (p90 {np.percentile(filter_ms, 90):.3f} ms, {repeat} runs)")
    print(f"  + refinement of the estimate with up to {mcl.params.refine.max_beams} of the "
          f"{int(np.isfinite(scan.ranges).sum())} returns (default on): median {med_full:.3f} ms (p90 {np.percentile(full_ms, 90):.3f} ms)")
    print(f"vectorised likelihood field only: median {med_sensor:.3f} ms; "
          f"motion + likelihood field + normalisation: median {med_same:.3f} ms")
    print(f"plain per-particle Python loop (motion + likelihood field only): median {med_loop:.1f} ms "
          f"({len(loop_ms)} runs)")
    print(f"ratio loop / vectorised filter update: {med_loop / med_filter:.0f}x "
          f"(loop / vectorised motion + likelihood field, the same work: {med_loop / med_same:.0f}x)")
    print(f"target <= 3 ms per update of 2000 particles x 60 beams: "
          f"{'met' if med_filter <= 3.0 else 'NOT met'} (filter), {'met' if med_full <= 3.0 else 'NOT met'} "
          f"(filter + refinement)")


# -- tracking on DIEM ------------------------------------------------------------------------
def route(field: DistanceField, start: Pose2D, goal: Pose2D, clearance: float = 0.3) -> np.ndarray:
    """A route from start to goal keeping away from walls (pyastar2d on the distance field)."""
    import pyastar2d
    d = field.dist.astype(np.float32)
    w = (1.0 + 5.0 * np.exp(-d / 0.4)).astype(np.float32)
    w[(d < clearance) | ~field.free] = np.inf
    ix0, iy0 = field.to_cell(start.x, start.y)
    ix1, iy1 = field.to_cell(goal.x, goal.y)
    path = pyastar2d.astar_path(w, (int(iy0), int(ix0)), (int(iy1), int(ix1)), allow_diagonal=True)
    if path is None:
        raise SystemExit("no route between the seed's start and goal")
    xs, ys = field.cell_centre(path[:, 1], path[:, 0])
    pts = np.stack([xs, ys], axis=1)[::4]
    return np.vstack([pts, [[goal.x, goal.y]]])


def perturb_motion(step: Pose2D, alphas, rng) -> Pose2D:
    """The true motion for one commanded/odometry step: AMCL's model with ``alphas``."""
    x, y, t = (np.zeros(1), np.zeros(1), np.zeros(1))
    # sample in the robot frame: old = origin, new = step
    from localization.mcl import sample_motion_model_odometry
    x, y, t = sample_motion_model_odometry(x, y, t, Pose2D(0, 0, 0), step, alphas, rng)
    return Pose2D(float(x[0]), float(y[0]), float(t[0]))


def bench_tracking(seed: int, alpha: float, lidar_noise: float, dt: float, scan_period: float) -> None:
    grid = load_diem()
    if grid is None:
        print("tracking: skipped, ../shared/maps/diem_map.yaml not found")
        return
    field = DistanceField(grid)
    pts = route(field, SEED_START, SEED_GOAL)
    rng = np.random.default_rng(seed)
    mcl = MonteCarloLocalization(grid, rng=np.random.default_rng(seed + 1), distance_field=field)
    truth = Pose2D(SEED_START.x, SEED_START.y, math.atan2(pts[3, 1] - pts[0, 1], pts[3, 0] - pts[0, 0]))
    mcl.init_pose(truth, 0.1, 0.05)
    odom = Pose2D(0.0, 0.0, 0.0)
    alphas = (alpha,) * 4
    t, i, next_scan = 0.0, 0, 0.0
    errs, times, walls = [], [], []
    v_max, w_max, look = 0.26, 1.0, 0.6
    while i < len(pts) - 1 and t < 1500.0:
        # pure pursuit on the true pose (the benchmark measures localization, not control)
        while i < len(pts) - 1 and math.hypot(pts[i, 0] - truth.x, pts[i, 1] - truth.y) < look:
            i += 1
        a = wrap_angle(math.atan2(pts[i, 1] - truth.y, pts[i, 0] - truth.x) - truth.yaw)
        if abs(a) > math.radians(50):
            v, w = 0.0, math.copysign(w_max * 0.6, a)
        else:
            v, w = v_max, max(-w_max, min(w_max, 2.0 * v_max * math.sin(a) / look))
        step = Pose2D(v * dt, 0.0, w * dt)
        truth = compose(truth, perturb_motion(step, alphas, rng))
        odom = compose(odom, step)
        t += dt
        if t + 1e-9 >= next_scan:
            next_scan += scan_period
            scan = simulate_scan(field, truth, LIDAR, noise_std=lidar_noise, rng=rng, stamp=t)
            w0 = time.perf_counter()
            mcl.update(odom, scan)
            walls.append(time.perf_counter() - w0)
            est = mcl.pose_at(odom)
            errs.append((math.hypot(est.x - truth.x, est.y - truth.y), abs(wrap_angle(est.yaw - truth.yaw))))
            times.append(t)
    e = np.array(errs)
    tt = np.array(times)
    after = tt >= 10.0
    rmse_xy = float(np.sqrt(np.mean(e[after, 0] ** 2)))
    rmse_yaw = math.degrees(float(np.sqrt(np.mean(e[after, 1] ** 2))))
    print(f"machine: {machine()}")
    print(f"tracking on diem_map along the seed's route ({len(pts)} route points, {t:.0f} s sim, "
          f"{'reached goal' if i >= len(pts) - 1 else 'time limit'}); motion noise AMCL model alpha {alpha} "
          f"per {dt} s step, lidar sigma {lidar_noise} m, scans every {scan_period} s, seed {seed}")
    print(f"after convergence (t >= 10 s, {int(after.sum())} scans): RMSE {rmse_xy:.4f} m, {rmse_yaw:.3f} deg; "
          f"max {e[after, 0].max():.3f} m, {math.degrees(e[after, 1].max()):.2f} deg")
    print(f"targets RMSE <= 0.05 m and <= 2 deg: {'met' if rmse_xy <= 0.05 and rmse_yaw <= 2.0 else 'NOT met'}")
    print(f"MCL update wall time per scan: median {1e3 * np.median(walls):.2f} ms, "
          f"filter updates {mcl.n_updates}, final particles {mcl.n_particles}")


# -- health calibration -----------------------------------------------------------------------
def bench_health(n: int, seed: int) -> None:
    grid, name = load_map_or_room()
    field = DistanceField(grid)
    rng = np.random.default_rng(seed)
    ix, iy = field.free_cells(0.3)
    good, bad = [], []
    for _ in range(n):
        j = rng.integers(ix.size)
        x, y = field.cell_centre(ix[j], iy[j])
        truth = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        scan = simulate_scan(field, truth, LIDAR, noise_std=0.03, rng=rng)
        est = Pose2D(truth.x + rng.normal(0, 0.05), truth.y + rng.normal(0, 0.05),
                     truth.yaw + rng.normal(0, math.radians(1.5)))
        good.append(scan_match_fraction(field, est, scan)[0])
        j = rng.integers(ix.size)
        x, y = field.cell_centre(ix[j], iy[j])
        wrong = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        if math.hypot(wrong.x - truth.x, wrong.y - truth.y) > 0.5:
            bad.append(scan_match_fraction(field, wrong, scan)[0])
    g, b = np.array(good), np.array(bad)
    print(f"machine: {machine()}")
    print(f"map: {name}; {n} random free poses, lidar sigma 0.03 m, estimate error sigma 0.05 m / 1.5 deg")
    print(f"match fraction near the truth: p1 {np.nanpercentile(g, 1):.3f}, p5 {np.nanpercentile(g, 5):.3f}, "
          f"median {np.nanmedian(g):.3f}")
    print(f"match fraction at a random wrong pose: median {np.nanmedian(b):.3f}, p95 {np.nanpercentile(b, 95):.3f}, "
          f"p99 {np.nanpercentile(b, 99):.3f}, max {np.nanmax(b):.3f}; share >= 0.5: {np.mean(b >= 0.5):.3%}")


def bench_matcher(n: int, seed: int) -> None:
    grid, name = load_map_or_room()
    field = DistanceField(grid)
    t0 = time.perf_counter()
    m = GlobalMatcher(field)
    pre = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    ix, iy = field.free_cells(0.3)
    times, first, top3, anyr, nh = [], 0, 0, 0, []
    for _ in range(n):
        j = rng.integers(ix.size)
        x, y = field.cell_centre(ix[j], iy[j])
        truth = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        scan = simulate_scan(field, truth, LIDAR, noise_std=0.03, rng=rng)
        t0 = time.perf_counter()
        hyps = m.match(scan)
        times.append(time.perf_counter() - t0)
        ok = [math.hypot(h.pose.x - truth.x, h.pose.y - truth.y) < 0.2 and
              abs(wrap_angle(h.pose.yaw - truth.yaw)) < math.radians(5) for h in hyps]
        first += bool(ok and ok[0])
        top3 += any(ok[:3])
        anyr += any(ok)
        nh.append(len(hyps))
    print(f"machine: {machine()}")
    print(f"map: {name}; {m.n_candidates} candidate cells; precomputation {pre:.2f} s")
    print(f"global match of one scan: median {np.median(times):.3f} s, max {np.max(times):.3f} s; "
          f"true pose first in {first}/{n}, in the top 3 in {top3}/{n}, among the hypotheses in {anyr}/{n} "
          f"(hypotheses per scan: median {np.median(nh):.0f}, max {np.max(nh)})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=400)
    ap.add_argument("--tracking", action="store_true")
    ap.add_argument("--health", action="store_true")
    ap.add_argument("--matcher", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--alpha", type=float, default=0.2, help="true-motion noise (AMCL model) per step")
    ap.add_argument("--dt", type=float, default=0.1, help="motion step (s)")
    ap.add_argument("--lidar-noise", type=float, default=0.03)
    ap.add_argument("--scan-period", type=float, default=0.2)
    ap.add_argument("--n", type=int, default=200)
    a = ap.parse_args()
    if a.tracking:
        bench_tracking(a.seed, a.alpha, a.lidar_noise, a.dt, a.scan_period)
    elif a.health:
        bench_health(a.n, a.seed)
    elif a.matcher:
        bench_matcher(a.n, a.seed)
    else:
        bench_update(a.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Accuracy of the cone detectors on the shared cone photos and on held-out rendered frames.

Data: <repo>/../shared/data/cones (YOLO labels ``class cx cy w h`` normalised; classes.txt:
0 red, 1 orange, 2 yellow, 3 blue, 4 green, 5 cone of unlabelled colour): the VALIDATION set
of the learned detector (never trained on) and the DEV set the colour detector's thresholds
were tuned on. Sources reported apart: ``ven`` (indoor corridor, the robot's view, 360 x 640)
and ``fsc`` (airfield, wide car camera, 1024 x 252, cones often a few px tall). ``rendered``:
held-out synthetic OAK-D frames (400 x 400; mission/detector_training/synth.py, seeds never
used in training; domain-randomised looks, as in training; 1000 frames by default, as two sets
of 200 gave AP50s 0.016 apart) and ``sim``: held-out frames in
the simulator's own look (``render_rgbd``'s defaults, what ``--camera rendered`` shows the
detector; a look never trained on as such). Every image runs at its native resolution.

For every detector (default: ``color``, ``learned`` and ``learned-flip``) and set, as perception/metrics.py
defines them: AP50 (class-agnostic, IoU >= 0.5; ground-truth boxes under 16 px tall are
ignore regions), recall and precision at the detector's operating point, colour accuracy on
matched boxes, side-flipping colour swaps (red/orange <-> yellow/blue) and ms/frame; then
the colour confusion matrices, and the time per 400 x 400 frame of each detector side by
side (OpenCV with its default threads: 2 on this machine).

``--classifiers`` adds the older report: precision/recall of one detector and the colour
classifiers (robust, the seed's k-means) on matched and labelled boxes, also brightened.

Usage: python benchmarks/eval_detector.py [--data DIR] [--detector SPEC]... [--heldout N]
       [--limit N] [--timing-frames N] [--markdown] [--readme README.md] [--classifiers [--pixel-aspect 0.75] [--confusion]]
Exits 0 with a "skipped" line when the data is absent.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from perception.colour import classify_colour, seed_colour  # noqa: E402
from perception.detection import UNKNOWN, iou  # noqa: E402
from perception.detectors import make_detector  # noqa: E402
from perception.metrics import DetectionScore, GroundTruth, is_side_flip, yolo_truths  # noqa: E402

CLASS_COLOURS = {0: "red", 1: "orange", 2: "yellow", 3: "blue", 4: "green", 5: None}
MIN_AREA = 150.0


def side_colour(c):
    """Orange and red keep the same side: compare them as one."""
    return "red" if c in ("red", "orange") else c


def load_labels(path: Path, w: int, h: int):
    boxes = []
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) != 5:
            continue
        c, cx, cy, bw, bh = int(parts[0]), *map(float, parts[1:])
        boxes.append(((cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h, c))
    return boxes


def match(dets, gts, thr=0.5):
    """Greedy by score: each detection takes the free label box of highest IoU >= thr.
    Returns list of (det_index, gt_index)."""
    order = sorted(range(len(dets)), key=lambda i: -dets[i].score)
    free = set(range(len(gts)))
    pairs = []
    for i in order:
        best, best_iou = None, thr
        for j in free:
            v = iou(dets[i].bbox, gts[j][:4])
            if v >= best_iou:
                best, best_iou = j, v
        if best is not None:
            free.discard(best)
            pairs.append((i, best))
    return pairs


def area(b):
    return (b[2] - b[0]) * (b[3] - b[1])


class ColourScore:
    def __init__(self):
        self.n = self.correct = self.decided = 0
        self.confusion = Counter()

    def add(self, truth, guess):
        self.n += 1
        if guess not in (None, UNKNOWN):
            self.decided += 1
        if side_colour(guess) == side_colour(truth):
            self.correct += 1
        self.confusion[(side_colour(truth), side_colour(guess) or UNKNOWN)] += 1

    def line(self, name):
        if self.n == 0:
            return f"  {name:34s} n=0"
        wrong = self.decided - self.correct
        acc_dec = self.correct / self.decided if self.decided else float("nan")
        return (f"  {name:34s} n={self.n:5d}  accuracy {self.correct / self.n:6.1%}  "
                f"decided {self.decided / self.n:6.1%}  accuracy-when-decided {acc_dec:6.1%}  "
                f"wrong {wrong:4d} ({wrong / self.n:5.1%})")


def classifier_report(args) -> int:
    """The older report: one detector's precision/recall and the colour classifiers."""
    data = Path(args.data)
    if not (data / "images").is_dir() or not (data / "labels").is_dir():
        print(f"skipped: no cone data at {data} (expected images/ and labels/)")
        return 0
    cv2.setNumThreads(1)
    args.detector = args.detector[0] if args.detector else "color"
    detector = make_detector(args.detector)
    images = sorted((data / "images").glob("*.jpg"))
    if args.limit:
        images = images[:args.limit]

    det_counts = defaultdict(Counter)   # group -> tp/fp/fn
    col = defaultdict(ColourScore)
    t_detect = []
    for path in images:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            print(f"warning: cannot read {path}")
            continue
        if args.pixel_aspect != 1.0:
            bgr = cv2.resize(bgr, (max(1, int(round(bgr.shape[1] * args.pixel_aspect))), bgr.shape[0]),
                             interpolation=cv2.INTER_AREA)
        h, w = bgr.shape[:2]
        gts = load_labels(data / "labels" / (path.stem + ".txt"), w, h)
        src = path.stem.split("_")[0]
        t0 = time.perf_counter()
        dets = detector.detect(bgr)
        t_detect.append(time.perf_counter() - t0)
        pairs = match(dets, gts)
        matched_d = {i for i, _ in pairs}
        matched_g = {j for _, j in pairs}
        for group in ("all", src):
            c = det_counts[group]
            c["tp"] += len(pairs)
            c["fp"] += len(dets) - len(pairs)
            c["fn"] += len(gts) - len(pairs)
        # size bucket: label boxes below MIN_AREA are ignored, as are unmatched small detections
        c = det_counts[f">= {MIN_AREA:.0f} px^2"]
        for i, j in pairs:
            if area(gts[j]) >= MIN_AREA:
                c["tp"] += 1
        c["fn"] += sum(1 for j, g in enumerate(gts) if area(g) >= MIN_AREA and j not in matched_g)
        c["fp"] += sum(1 for i, d in enumerate(dets) if i not in matched_d and d.area >= MIN_AREA)

        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        bright = cv2.convertScaleAbs(bgr, alpha=1.4, beta=50)
        hsv_bright = cv2.cvtColor(bright, cv2.COLOR_BGR2HSV)
        for i, j in pairs:
            truth = CLASS_COLOURS.get(gts[j][4])
            if truth is None:
                continue
            d = dets[i]
            col["matched: detector's own colour"].add(truth, d.colour)
            col["matched: robust classifier"].add(truth, classify_colour(None, d.bbox, hsv=hsv))
            col["matched: seed k-means"].add(truth, seed_colour(bgr, d.bbox))
        for g in gts:
            truth = CLASS_COLOURS.get(g[4])
            if truth is None:
                continue
            for tag, ok in (("all labelled", True), (f"labelled >= {MIN_AREA:.0f} px^2", area(g) >= MIN_AREA)):
                if not ok:
                    continue
                col[f"{tag}: robust classifier"].add(truth, classify_colour(None, g[:4], hsv=hsv))
                col[f"{tag}: seed k-means"].add(truth, seed_colour(bgr, g[:4]))
                col[f"{tag}, bright: robust classifier"].add(truth, classify_colour(None, g[:4], hsv=hsv_bright))
                col[f"{tag}, bright: seed k-means"].add(truth, seed_colour(bright, g[:4]))

    size = f"width scaled by {args.pixel_aspect:g}" if args.pixel_aspect != 1.0 else "native size"
    print(f"data: {data} ({len(images)} images at {size}; DEV set: thresholds were tuned on it)")
    print(f"detector: {detector.name} ({args.detector}); mean detect time "
          f"{1e3 * float(np.mean(t_detect)):.2f} ms/image, one thread")
    print("detection at IoU >= 0.5:")
    for group in sorted(det_counts, key=lambda g: (g != "all", g)):
        c = det_counts[group]
        p = c["tp"] / (c["tp"] + c["fp"]) if c["tp"] + c["fp"] else float("nan")
        r = c["tp"] / (c["tp"] + c["fn"]) if c["tp"] + c["fn"] else float("nan")
        print(f"  {group:16s} precision {p:6.1%}  recall {r:6.1%}  (tp {c['tp']}, fp {c['fp']}, fn {c['fn']})")
    print("colour (orange counts as red; 'unknown' counts as wrong in accuracy, not in 'wrong'):")
    for name in sorted(col):
        print(col[name].line(name))
        if args.confusion:
            conf = col[name].confusion
            print("     " + ", ".join(f"{t}->{g}: {n}" for (t, g), n in sorted(conf.items())))
    return 0



# ------------------------------------------------------------------------------------------
# the detector table (the definitions, perception/metrics.py)

SIDE_NAMES = ("red", "orange", "yellow", "blue", "green")


def load_sets(data: Path, limit: int, heldout: int):
    """name -> [(bgr, [GroundTruth])] for ven, fsc and the held-out rendered frames."""
    sets = {"ven": [], "fsc": []}
    if (data / "images").is_dir():
        for path in sorted((data / "images").glob("*.jpg")):
            src = path.stem.split("_")[0]
            if src not in sets or (limit and len(sets[src]) >= limit):
                continue
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                print(f"warning: cannot read {path}")
                continue
            lab = data / "labels" / (path.stem + ".txt")
            sets[src].append((bgr, yolo_truths(lab.read_text().splitlines() if lab.is_file() else [],
                                               bgr.shape[1], bgr.shape[0])))
    if heldout > 0:
        from mission.detector_training.synth import make_frame, make_sim_frame
        from mission.detector_training.train import HELDOUT_SEED0
        for name, make in (("rendered", lambda i: make_frame(HELDOUT_SEED0 + i, kind="oakd")),
                           ("sim", lambda i: make_sim_frame(HELDOUT_SEED0 + i))):
            sets[name] = [(f.bgr, frame_truths(f)) for f in map(make, range(heldout))]
    return {k: v for k, v in sets.items() if v}


def frame_truths(frame) -> list:
    """A synthetic frame's labelled boxes (colour names) and ignore regions as GroundTruth."""
    truths = [GroundTruth(tuple(map(float, b)), SIDE_NAMES[int(c)]) for b, c in zip(frame.boxes, frame.classes)]
    return truths + [GroundTruth(tuple(map(float, b)), None) for b in frame.ignore]


RANK_SCORE = 0.05     # detectors with a ``conf`` threshold are run down to this for AP


def score_detector(detector, sets):
    """set name -> (DetectionScore, ms per frame list). A detector with a ``conf`` attribute
    is run with ``conf = RANK_SCORE`` (AP ranks all its candidates) and scored for recall,
    precision and colour at its own ``conf``; the time is measured at its own ``conf``."""
    out = {}
    op = float(getattr(detector, "conf", 0.0))
    for name, frames in sets.items():
        score, times = DetectionScore(operating_score=op), []
        for bgr, truths in frames:
            t0 = time.perf_counter()
            dets = detector.detect(bgr)
            times.append(1e3 * (time.perf_counter() - t0))
            if op > RANK_SCORE:
                detector.conf = RANK_SCORE
                try:
                    dets = detector.detect(bgr)
                finally:
                    detector.conf = op
            score.add(dets, truths)
        out[name] = (score, times)
    return out


def confusion_lines(score: DetectionScore):
    cols = list(SIDE_NAMES) + [UNKNOWN]
    lines = ["      truth \\ said " + " ".join(f"{c:>7s}" for c in cols)]
    for t in SIDE_NAMES:
        row = [score.confusion.get((t, g), 0) for g in cols]
        if sum(row):
            lines.append(f"      {t:>12s} " + " ".join(f"{n:7d}" for n in row))
    flips = [(t, g, n) for (t, g), n in sorted(score.confusion.items()) if is_side_flip(t, g) and n]
    lines.append("      side-flipping swaps: " + (", ".join(f"{t}->{g} {n}" for t, g, n in flips) if flips else "none"))
    return lines


def timing_400(detectors, n_frames: int):
    """ms per 400 x 400 OAK-D frame of each detector on the same rendered frames."""
    from mission.detector_training.synth import make_frame
    from mission.detector_training.train import HELDOUT_SEED0
    frames = [make_frame(HELDOUT_SEED0 + 500_000 + i, kind="oakd").bgr for i in range(n_frames)]
    res = {}
    for spec, det in detectors:
        det.detect(frames[0])                      # warm-up
        times, cpu = [], []
        for _ in range(3):
            for f in frames:
                t0, c0 = time.perf_counter(), time.process_time()
                det.detect(f)
                times.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
        res[spec] = (float(np.median(times)), float(np.mean(times)), float(np.percentile(times, 95)),
                     float(np.median(cpu)))
    return res


def pct(v):
    return "  n/a" if v != v else f"{v:.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "cones"))
    ap.add_argument("--detector", action="append", default=None, metavar="SPEC",
                    help="a detector spec (repeatable; default: color, learned and learned-flip)")
    ap.add_argument("--limit", type=int, default=0, help="only the first N images per source")
    ap.add_argument("--heldout", type=int, default=1000,
                    help="held-out frames per rendered set (default 1000; two sets of 200 gave AP50s 0.016 apart)")
    ap.add_argument("--timing-frames", type=int, default=50, help="400 x 400 frames for the timing")
    ap.add_argument("--markdown", action="store_true", help="the table as Markdown")
    ap.add_argument("--readme", metavar="README.md", default=None,
                    help="also write the output and the learned detector's targets into README's detector-eval section")
    ap.add_argument("--classifiers", action="store_true", help="the older detector + colour-classifier report")
    ap.add_argument("--confusion", action="store_true", help="(--classifiers) print colour confusion counts")
    ap.add_argument("--pixel-aspect", type=float, default=1.0, metavar="A",
                    help="(--classifiers) scale every image's width by A first: 0.75 gives the OAK-D preview's "
                         "squashed pixels (fx/fy = 322.03/429.4), so cones look as narrow as on the robot")
    args = ap.parse_args(argv)
    if args.classifiers:
        return classifier_report(args)
    data = Path(args.data)
    if not (data / "images").is_dir() or not (data / "labels").is_dir():
        print(f"skipped: no cone data at {data} (expected images/ and labels/)")
        return 0
    from benchmarks._machine import cpu_name
    import os
    import platform
    lines: list[str] = []

    def emit(line: str = "") -> None:
        print(line)
        lines.append(line)
    specs = args.detector or ["color", "learned", "learned-flip"]
    detectors = [(spec, make_detector(spec)) for spec in specs]
    sets = load_sets(data, args.limit, args.heldout)
    emit(f"machine: {cpu_name()}; {os.cpu_count()} logical CPUs; {platform.system()} {platform.release()}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__} "
          f"({cv2.getNumThreads()} threads)")
    emit(f"data: {data}: " + ", ".join(f"{k} {len(v)} images" for k, v in sets.items())
          + "; native resolution (the learned model pads to a multiple of 32)")
    results = {spec: score_detector(det, sets) for spec, det in detectors}
    head = ["detector", "set", "images", "boxes >= 16 px", "ignored", "AP50", "recall", "precision",
            "colour acc.", "side flips", "ms/frame"]
    rows = []
    for spec in specs:
        for name, (score, times) in results[spec].items():
            s = score.summary()
            rows.append([spec, name, str(s["images"]), str(s["gt"]), str(s["ignored_gt"]), pct(s["ap50"]),
                         pct(s["recall"]), pct(s["precision"]), pct(s["colour_accuracy"]), str(s["side_flips"]),
                         f"{np.mean(times):.1f}"])
    if args.markdown:
        emit("| " + " | ".join(head) + " |")
        emit("|" + "---|" * len(head))
        for r in rows:
            emit("| " + " | ".join(r) + " |")
    else:
        widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
        emit("  ".join(h.ljust(w) for h, w in zip(head, widths)))
        for r in rows:
            emit("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print("colour confusion on matched boxes (rows: label, columns: the detector's colour):")
    swaps = []
    for spec in specs:
        for name, (score, _) in results[spec].items():
            print(f"  {spec} / {name}:")
            conf = confusion_lines(score)
            for line in conf:
                print(line)
            if not conf[-1].endswith("none"):
                swaps.append(f"{spec} / {name}: {conf[-1].split(': ', 1)[1]}")
    lines.append("side-flipping colour swaps (truth->said count): " + ("; ".join(swaps) if swaps else "none"))
    if args.timing_frames > 0:
        t = timing_400(detectors, args.timing_frames)
        emit(f"time per 400 x 400 OAK-D frame ({args.timing_frames} rendered frames x 3, OpenCV "
              f"{cv2.getNumThreads()} threads; wall clock, and the process's CPU time, which a busy "
              f"machine inflates less; load average {os.getloadavg()[0]:.1f}):")
        for spec, (med, mean, p95, cpu) in t.items():
            emit(f"  {spec:12s} median {med:6.2f} ms  mean {mean:6.2f} ms  p95 {p95:6.2f} ms  "
                  f"CPU median {cpu:6.2f} ms")
    if args.readme:
        from benchmarks._readme import replace_section
        checks = target_checks(results, t if args.timing_frames > 0 else {})
        met = "; ".join(f"{what}: {'met' if ok else 'NOT met'}" for what, ok in checks)
        text = Path(args.readme).read_text()
        Path(args.readme).write_text(replace_section(text, "detector-eval", "```\n" + "\n".join(lines)
                                                     + f"\ntargets: {met}\n```"))
        print(f"wrote the detector-eval section of {args.readme}")
    return 0


def target_checks(results, timing) -> list:
    """The learned detector's targets (issue: ven AP50 >= 0.80, colour >= 0.95, no side flips;
    fsc AP50 >= color's + 0.10; held-out rendered AP50 >= 0.95, colour >= 0.98; <= 30 ms per
    400 x 400 frame) as (what, met) pairs; empty unless both ``color`` and ``learned`` ran."""
    if "learned" not in results or "color" not in results:
        return []
    got = {name: sc.summary() for name, (sc, _) in results["learned"].items()}
    base = {name: sc.summary() for name, (sc, _) in results["color"].items()}
    checks = []
    if "ven" in got:
        v = got["ven"]
        checks.append(("ven AP50 >= 0.80, colour >= 0.95, 0 side flips",
                       v["ap50"] >= 0.80 and v["colour_accuracy"] >= 0.95 and v["side_flips"] == 0))
    if "fsc" in got:
        checks.append((f"fsc AP50 >= color + 0.10 ({base['fsc']['ap50'] + 0.10:.3f})",
                       got["fsc"]["ap50"] >= base["fsc"]["ap50"] + 0.10))
    if "rendered" in got:
        r = got["rendered"]
        checks.append((f"rendered AP50 >= 0.95, colour >= 0.98 ({r['ap50']:.4f}, {r['colour_accuracy']:.4f})",
                       r["ap50"] >= 0.95 and r["colour_accuracy"] >= 0.98))
    if "learned" in timing:
        checks.append(("<= 30 ms per 400 x 400 frame (median)", timing["learned"][0] <= 30.0))
    return checks




if __name__ == "__main__":
    sys.exit(main())

"""Accuracy of the cone detector and of the colour classifiers on the shared cone photos.

Data: <repo>/../shared/data/cones (YOLO labels ``class cx cy w h`` normalised; classes.txt:
0 red, 1 orange, 2 yellow, 3 blue, 4 green, 5 cone of unlabelled colour). It is a DEV set:
the thresholds were tuned on it, so these numbers are optimistic for new scenes.

Prints:
- detection precision / recall at IoU >= 0.5 of a detector (default: the ``color`` one),
  overall, per source and for boxes of at least 150 px^2 (the waypoint filter's minimum);
- colour accuracy on the matched boxes (the detector's own colour, the robust classifier on
  the detected box, the seed's k-means method on the detected box), and on all labelled
  boxes (both classifiers on the label's box), also with the image brightened (bright light:
  ``convertScaleAbs(alpha=1.4, beta=50)``). Orange counts as red (same side).

Usage: python benchmarks/eval_detector.py [--data DIR] [--detector color|onnx:M.onnx] [--limit N]
       [--pixel-aspect 0.75] [--confusion]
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "cones"))
    ap.add_argument("--detector", default="color")
    ap.add_argument("--limit", type=int, default=0, help="only the first N images")
    ap.add_argument("--confusion", action="store_true", help="print colour confusion counts")
    ap.add_argument("--pixel-aspect", type=float, default=1.0, metavar="A",
                    help="scale every image's width by A first: 0.75 gives the OAK-D preview's squashed "
                         "pixels (fx/fy = 322.03/429.4), so cones look as narrow as on the robot")
    args = ap.parse_args(argv)
    data = Path(args.data)
    if not (data / "images").is_dir() or not (data / "labels").is_dir():
        print(f"skipped: no cone data at {data} (expected images/ and labels/)")
        return 0
    cv2.setNumThreads(1)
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


if __name__ == "__main__":
    sys.exit(main())

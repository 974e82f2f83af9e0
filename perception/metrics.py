"""Detection accuracy on labelled images: AP50, recall, precision, colour accuracy, confusion.

Definitions (the ones benchmarks/eval_detector.py prints and the model card quotes):

- A detection matches a ground-truth box at IoU >= 0.5, class-agnostic; detections are
  taken in descending score, each takes the free ground-truth box of highest IoU.
- Ground-truth boxes under ``min_height_px`` (16 px) tall are *ignore regions*: a detection
  that matches one (and no regular box) counts neither as true nor false positive, and
  they are not counted as misses.
- AP50: area under the precision-recall curve over all images (all-point interpolation, as
  Pascal VOC since 2010), detections ranked by score (a detector may be run with a lower
  score threshold than its operating one, to rank more of its candidates).
- recall / precision: at the detector's operating point: the detections scoring at least
  ``operating_score`` (0 = every detection it returns).
- colour accuracy: share of matched regular boxes (at the operating point) whose colour is
  the label's (boxes of label class "cone", colour unknown, are left out). The confusion matrix counts
  (truth, predicted) pairs; a *side-flipping swap* is a red/orange cone called yellow/blue
  or the reverse (the robot would pass it on the wrong side). Green has no side.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from perception.detection import iou

LEFT_SIDE = ("red", "orange")
RIGHT_SIDE = ("yellow", "blue")
MIN_HEIGHT_PX = 16.0


def is_side_flip(truth: str, guess: str) -> bool:
    """Whether calling a ``truth`` cone ``guess`` puts it on the wrong side."""
    return (truth in LEFT_SIDE and guess in RIGHT_SIDE) or (truth in RIGHT_SIDE and guess in LEFT_SIDE)


@dataclass
class GroundTruth:
    """One labelled box: (x1, y1, x2, y2) px and its colour name (None: colour not labelled)."""

    box: Tuple[float, float, float, float]
    colour: Optional[str]


@dataclass
class DetectionScore:
    """Accumulates images; ``summary()`` gives the numbers."""

    min_height_px: float = MIN_HEIGHT_PX
    iou_thr: float = 0.5
    scored: List[Tuple[float, bool]] = field(default_factory=list)   # (score, true positive)
    n_gt: int = 0
    n_ignored_gt: int = 0
    operating_score: float = 0.0
    colours: List[Tuple[float, str, str]] = field(default_factory=list)   # (score, truth, said)
    images: int = 0

    def add(self, detections: Sequence, truths: Sequence[GroundTruth]) -> None:
        """One image: ``detections`` (perception.detection.Detection), ``truths``."""
        self.images += 1
        regular = [g for g in truths if g.box[3] - g.box[1] >= self.min_height_px]
        ignore = [g for g in truths if g.box[3] - g.box[1] < self.min_height_px]
        self.n_gt += len(regular)
        self.n_ignored_gt += len(ignore)
        free = set(range(len(regular)))
        for d in sorted(detections, key=lambda d: -d.score):
            best, best_iou = None, self.iou_thr
            for j in free:
                v = iou(d.bbox, regular[j].box)
                if v >= best_iou:
                    best, best_iou = j, v
            if best is not None:
                free.discard(best)
                self.scored.append((float(d.score), True))
                truth = regular[best].colour
                if truth is not None:
                    self.colours.append((float(d.score), truth, d.colour))
                continue
            if any(iou(d.bbox, g.box) >= self.iou_thr for g in ignore):
                continue                     # matches an ignore region: neither way
            self.scored.append((float(d.score), False))

    def ap(self) -> float:
        """AP at IoU 0.5 (all-point interpolated); nan without ground truth."""
        if self.n_gt == 0:
            return float("nan")
        if not self.scored:
            return 0.0
        s = np.array([x[0] for x in self.scored])
        tp = np.array([x[1] for x in self.scored], dtype=float)
        order = np.argsort(-s, kind="stable")
        tp = tp[order]
        ctp, cfp = np.cumsum(tp), np.cumsum(1.0 - tp)
        recall = ctp / self.n_gt
        precision = ctp / np.maximum(ctp + cfp, 1e-12)
        mrec = np.concatenate([[0.0], recall, [recall[-1]]])
        mpre = np.concatenate([[1.0], precision, [0.0]])
        mpre = np.maximum.accumulate(mpre[::-1])[::-1]
        idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
        return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))

    @property
    def confusion(self) -> Counter:
        """(truth, said) -> count over matched boxes at the operating point."""
        return Counter((t, g) for s, t, g in self.colours if s >= self.operating_score)

    def side_flips(self) -> int:
        return sum(n for (t, g), n in self.confusion.items() if is_side_flip(t, g))

    def summary(self) -> Dict[str, float]:
        op = self.operating_score
        tp = sum(1 for s, ok in self.scored if ok and s >= op)
        fp = sum(1 for s, ok in self.scored if not ok and s >= op)
        conf = self.confusion
        colour_n = sum(conf.values())
        colour_ok = sum(n for (t, g), n in conf.items() if t == g)
        nan = float("nan")
        return {"images": self.images, "gt": self.n_gt, "ignored_gt": self.n_ignored_gt,
                "ap50": self.ap(), "recall": tp / self.n_gt if self.n_gt else nan,
                "precision": tp / (tp + fp) if tp + fp else nan, "tp": tp, "fp": fp, "fn": self.n_gt - tp,
                "colour_accuracy": colour_ok / colour_n if colour_n else nan,
                "colour_n": colour_n, "side_flips": self.side_flips(), "operating_score": op}


def yolo_truths(lines: Sequence[str], width: int, height: int,
                class_colours: Sequence[Optional[str]] = ("red", "orange", "yellow", "blue", "green", None)
                ) -> List[GroundTruth]:
    """YOLO label lines ``class cx cy w h`` (normalised) -> GroundTruth boxes in pixels."""
    out = []
    for line in lines:
        parts = line.split()
        if len(parts) != 5:
            continue
        c = int(parts[0])
        cx, cy, bw, bh = (float(v) for v in parts[1:])
        colour = class_colours[c] if 0 <= c < len(class_colours) else None
        out.append(GroundTruth(((cx - bw / 2) * width, (cy - bh / 2) * height,
                                (cx + bw / 2) * width, (cy + bh / 2) * height), colour))
    return out


__all__ = ["DetectionScore", "GroundTruth", "yolo_truths", "is_side_flip", "MIN_HEIGHT_PX"]

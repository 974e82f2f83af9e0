"""The learned detector's decoding choices, scored on the synthetic tuning frames.

The decoder's rules and thresholds (perception/detectors/learned.py ``decode``) are chosen on
rendered OAK-D frames that neither training (seeds below 1000000000) nor the held-out table of
benchmarks/eval_detector.py (seeds 1000000000-1000000999) uses: two sets of 200, seeds
1000300000 and up (``tuneA``) and 2000000000 and up (``tuneB``). The network runs once per
frame; every variant decodes the same outputs. Scored as eval_detector.py scores: AP50 with
all candidates down to 0.05, precision and recall at the operating score 0.3, colour accuracy.

Variants: ``peaks`` (3x3 local maxima of the heatmap only, CenterNet's decoding) and ``dense``
(every cell >= the score proposes its box, the shipped decoding), each with one colour-blind
NMS at the IoUs given (default 0.3 0.4 0.5); ``dense`` with NMS at the shipped IoU within a
colour and each ``--iou-other`` between colours (``a/b``; the shipped decoding has 0.4/0.5);
then the shipped decoding of the flip test's outputs (``learned-flip``: the image and its
mirror image, averaged).

Usage: python benchmarks/tune_decoder.py [--frames N] [--iou 0.3 0.4 ...] [--iou-other 0.5 ...] [--model PATH.onnx]
       [--readme README.md]   (the output, with the commit measured, into README's decoder-tuning section)
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.eval_detector import RANK_SCORE, frame_truths  # noqa: E402  (scored as the table is)

TUNING_SETS = {"tuneA": 1_000_300_000, "tuneB": 2_000_000_000}   # first seed of each set


def tuning_outputs(detector, frames: int):
    """set name -> [(network output, padding, [GroundTruth])] for the tuning frames."""
    from mission.detector_training.synth import make_frame
    sets = {}
    for name, seed0 in TUNING_SETS.items():
        items = []
        for i in range(frames):
            f = make_frame(seed0 + i, kind="oakd")
            out, pad = detector.forward(f.bgr)
            items.append((out.copy(), pad, frame_truths(f)))
        sets[name] = items
    return sets


def score_variant(sets, operating: float, **decode_args) -> dict:
    """set name -> DetectionScore.summary() of ``decode(..., **decode_args)``."""
    from perception.detectors.learned import decode
    from perception.metrics import DetectionScore
    res = {}
    for name, items in sets.items():
        score = DetectionScore(operating_score=operating)
        for out, pad, truths in items:
            score.add(decode(out, pad, conf=RANK_SCORE, **decode_args), truths)
        res[name] = score.summary()
    return res


def row(decoding: str, nms_iou: float, res: dict, iou_other: float | None = None) -> str:
    """One line of the table: the decoding, its NMS IoU (and the one between colours, where
    it differs) and per set AP50, P, R, colour."""
    ious = f"{nms_iou:.2f}" if iou_other is None or iou_other <= nms_iou else f"{nms_iou:.2f}/{iou_other:.2f}"
    return f"{decoding:12s} {ious:>9s}  " + "  ".join(
        f"{r['ap50']:10.4f} {r['precision']:5.3f} {r['recall']:5.3f} {r['colour_accuracy']:5.3f}" for r in res.values())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per tuning set (default 200)")
    ap.add_argument("--iou", type=float, nargs="+", default=[0.3, 0.4, 0.5], help="NMS IoUs to try")
    ap.add_argument("--iou-other", type=float, nargs="+", default=[0.45, 0.5, 0.6],
                    help="NMS IoUs between boxes of different colours to try with dense at the shipped IoU")
    ap.add_argument("--model", default=None, help="an ONNX model of this project (default: the shipped one)")
    args = ap.parse_args(argv)
    if args.frames < 1 or any(not 0.0 < v <= 1.0 for v in args.iou + args.iou_other):
        print("error: --frames must be >= 1 and every --iou and --iou-other in (0, 1]", file=sys.stderr)
        return 2
    import cv2
    from benchmarks._machine import machine_line
    from perception.detectors.learned import NMS_CONF, NMS_IOU, NMS_IOU_OTHER, LearnedDetector
    from perception.errors import PerceptionInputError
    cv2.setNumThreads(2)
    try:
        det = LearnedDetector(args.model)
    except PerceptionInputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"machine: {machine_line()}")
    print(f"model: {det.path.name}; tuning frames: " + ", ".join(
        f"{n} seeds {s}-{s + args.frames - 1}" for n, s in TUNING_SETS.items()))
    print(f"AP50 (candidates >= {RANK_SCORE}), precision / recall / colour at the operating score {NMS_CONF}; "
          f"shipped: dense, NMS {NMS_IOU} within a colour, {NMS_IOU_OTHER} between colours (a/b below)")
    sets = tuning_outputs(det, args.frames)
    print(f"{'decoding':12s} {'NMS IoU':>9s}  " + "  ".join(f"{n + ' AP50':>10s} {'P':>5s} {'R':>5s} {'col':>5s}"
                                                          for n in sets))
    for peaks in (True, False):
        for thr in args.iou:
            res = score_variant(sets, NMS_CONF, iou=thr, iou_other=thr, peaks_only=peaks)
            print(row("peaks" if peaks else "dense", thr, res), flush=True)
    for other in args.iou_other:
        res = score_variant(sets, NMS_CONF, iou=NMS_IOU, iou_other=other)
        print(row("dense", NMS_IOU, res, other), flush=True)
    flip_sets = tuning_outputs(LearnedDetector(args.model, flip=True), args.frames)
    res = score_variant(flip_sets, NMS_CONF, iou=NMS_IOU)
    print(row("dense, flip", NMS_IOU, res, NMS_IOU_OTHER))
    return 0


if __name__ == "__main__":
    from benchmarks._readme import run_with_readme
    sys.exit(run_with_readme(main, "decoder-tuning"))

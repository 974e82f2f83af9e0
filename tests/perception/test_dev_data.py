"""Regression checks on the shared cone photos (a dev set); skipped when shared/ is absent.

The full numbers come from benchmarks/eval_detector.py; here only a floor that a broken
detector or classifier would fall through.
"""
from pathlib import Path

import cv2
import pytest

from perception.colour import classify_colour, seed_colour
from perception.detection import iou
from perception.detectors import make_detector

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cones"
COLOURS = {0: "red", 1: "red", 2: "yellow", 3: "blue", 4: "green"}   # orange counts as red


def labelled(stems):
    for stem in stems:
        img = cv2.imread(str(DATA / "images" / f"{stem}.jpg"))
        h, w = img.shape[:2]
        boxes = []
        for line in (DATA / "labels" / f"{stem}.txt").read_text().split("\n"):
            if line.strip():
                c, cx, cy, bw, bh = line.split()
                cx, cy, bw, bh = float(cx) * w, float(cy) * h, float(bw) * w, float(bh) * h
                boxes.append((int(c), (cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2)))
        yield img, boxes


@pytest.fixture(scope="module")
def ven_stems():
    if not (DATA / "images").is_dir():
        pytest.skip(f"shared cone photos not found at {DATA}")
    return sorted(p.stem for p in (DATA / "images").glob("ven_*.jpg"))[::2]


def test_detector_finds_the_large_cones(ven_stems):
    det = make_detector("color")
    found = total = 0
    for img, boxes in labelled(ven_stems):
        dets = det.detect(img)
        for _, box in boxes:
            if (box[2] - box[0]) * (box[3] - box[1]) < 150:
                continue
            total += 1
            found += any(iou(d.bbox, box) >= 0.5 for d in dets)
    assert total > 30
    assert found / total >= 0.8


def test_robust_colour_beats_the_seed_on_labelled_boxes(ven_stems):
    ok_robust = ok_seed = wrong_robust = total = 0
    for img, boxes in labelled(ven_stems):
        for c, box in boxes:
            truth = COLOURS.get(c)
            if truth is None:
                continue
            total += 1
            r = classify_colour(img, box)
            r = "red" if r == "orange" else r
            ok_robust += r == truth
            wrong_robust += r not in (truth, "unknown")
            ok_seed += seed_colour(img, box) == truth
    assert total > 30
    assert ok_robust / total >= 0.95
    assert wrong_robust / total <= 0.02
    assert ok_robust >= ok_seed

"""perception.metrics: AP50 with ignore regions, operating point, colour confusion, side flips."""
import math

import pytest

from perception.detection import Detection
from perception.metrics import DetectionScore, GroundTruth, is_side_flip, yolo_truths


def gt(x1, y1, x2, y2, colour="red"):
    return GroundTruth((x1, y1, x2, y2), colour)


def test_perfect_detections_give_ap_1_and_small_boxes_are_ignore_regions():
    s = DetectionScore()
    truths = [gt(0, 0, 20, 40), gt(100, 100, 110, 110, "blue")]          # second: 10 px tall
    dets = [Detection((1, 0, 20, 40), "red", 0.9), Detection((100, 100, 110, 110), "blue", 0.8)]
    s.add(dets, truths)
    r = s.summary()
    assert r["gt"] == 1 and r["ignored_gt"] == 1
    assert r["ap50"] == pytest.approx(1.0) and r["precision"] == 1.0 and r["recall"] == 1.0
    assert r["fp"] == 0                       # the detection on the ignore region counts neither way


def test_false_positive_ranked_first_halves_precision_at_full_recall():
    s = DetectionScore()
    s.add([Detection((200, 200, 230, 260), "red", 0.95), Detection((0, 0, 20, 40), "red", 0.5)], [gt(0, 0, 20, 40)])
    r = s.summary()
    assert r["ap50"] == pytest.approx(0.5) and r["precision"] == 0.5 and r["recall"] == 1.0


def test_operating_point_filters_recall_precision_and_colour_not_ap():
    s = DetectionScore(operating_score=0.3)
    s.add([Detection((0, 0, 20, 40), "red", 0.9), Detection((50, 0, 70, 40), "yellow", 0.1)],
          [gt(0, 0, 20, 40), gt(50, 0, 70, 40, "orange")])
    r = s.summary()
    assert r["ap50"] == pytest.approx(1.0)
    assert r["recall"] == 0.5 and r["tp"] == 1
    assert r["colour_n"] == 1 and r["side_flips"] == 0      # the low-score orange->yellow is below it
    s.operating_score = 0.0
    assert s.summary()["side_flips"] == 1 and s.summary()["colour_accuracy"] == 0.5


def test_side_flips():
    assert is_side_flip("orange", "yellow") and is_side_flip("blue", "red")
    assert not is_side_flip("red", "orange") and not is_side_flip("green", "red")
    assert not is_side_flip("yellow", "blue") and not is_side_flip("red", "unknown")


def test_no_ground_truth_gives_nan_ap_and_yolo_truths_reads_pixels():
    s = DetectionScore()
    s.add([], [])
    assert math.isnan(s.summary()["ap50"])
    t = yolo_truths(["3 0.5 0.5 0.1 0.2", "5 0.1 0.1 0.1 0.1", "bad line"], 200, 100)
    assert len(t) == 2 and t[0].colour == "blue" and t[1].colour is None
    assert t[0].box == pytest.approx((90.0, 40.0, 110.0, 60.0))

"""The default ``color`` detector on synthetic frames: cones found with the right colour and
box, the white band bridged, non-cone shapes rejected."""
import cv2
import numpy as np
import pytest

from perception.detection import iou
from perception.detectors import ColorDetector, Detector, make_detector
from perception.synthetic import CONE_BGR, SceneCone, render_scene


def test_factory_and_protocol():
    det = make_detector("color")
    assert isinstance(det, ColorDetector) and isinstance(det, Detector)
    assert make_detector("colour").name == "color"


@pytest.mark.parametrize("colour", ["red", "orange", "yellow", "green", "blue"])
@pytest.mark.parametrize("x", [1.0, 2.5, 5.0])
def test_single_cone_each_colour_and_distance(colour, x):
    rgb, _, boxes = render_scene([SceneCone(x, 0.2, colour)])
    dets = make_detector("color").detect(rgb)
    assert len(dets) == 1, dets
    assert dets[0].colour == colour
    assert iou(dets[0].bbox, boxes[0]) > 0.75
    assert 0.0 < dets[0].score <= 1.0


def test_white_band_is_bridged_into_one_box():
    rgb, _, boxes = render_scene([SceneCone(1.2, 0.0, "blue", band=True)])
    # the band really splits the colour mask in two
    hsv = cv2.cvtColor(rgb, cv2.COLOR_BGR2HSV)
    n, *_ = cv2.connectedComponentsWithStats(cv2.inRange(hsv, (96, 110, 60), (130, 255, 255)))
    assert n - 1 == 2
    dets = make_detector("color").detect(rgb)
    assert len(dets) == 1 and iou(dets[0].bbox, boxes[0]) > 0.85


def test_scene_with_several_cones():
    cones = [SceneCone(1.5, 0.5, "red"), SceneCone(1.5, -0.5, "yellow"), SceneCone(3.0, 0.1, "orange"),
             SceneCone(3.0, -0.9, "blue"), SceneCone(4.5, 0.6, "green")]
    rgb, _, boxes = render_scene(cones)
    dets = make_detector("color").detect(rgb)
    assert len(dets) == len(cones)
    for cone, box in zip(cones, boxes):
        best = max(dets, key=lambda d: iou(d.bbox, box))
        assert iou(best.bbox, box) > 0.75 and best.colour == cone.colour


def canvas():
    img = np.empty((400, 400, 3), np.uint8)
    img[:] = (110, 110, 110)
    return img


def test_non_cone_shapes_are_rejected():
    img = canvas()
    cv2.rectangle(img, (20, 20), (120, 60), CONE_BGR["red"], -1)          # wide box
    cv2.rectangle(img, (200, 20), (206, 150), CONE_BGR["yellow"], -1)     # thin pole
    cv2.rectangle(img, (300, 200), (340, 260), CONE_BGR["blue"], -1)      # upright rectangle: no taper
    tri = np.array([[60, 250], [120, 250], [90, 330]], np.int32)           # inverted triangle
    cv2.fillPoly(img, [tri], CONE_BGR["orange"])
    cv2.circle(img, (250, 330), 25, CONE_BGR["green"], -1)                 # disc
    assert make_detector("color").detect(img) == []


def test_upright_triangle_is_accepted_and_grey_ignored():
    img = canvas()
    tri = np.array([[60, 330], [120, 330], [90, 250]], np.int32)
    cv2.fillPoly(img, [tri], CONE_BGR["orange"])
    cv2.rectangle(img, (200, 200), (260, 300), (230, 230, 230), -1)       # white: no colour
    dets = make_detector("color").detect(img)
    assert len(dets) == 1 and dets[0].colour == "orange"
    assert dets[0].bbox == pytest.approx((60, 250, 121, 331), abs=1.5)


def test_stacked_separate_cones_are_not_merged():
    # a far cone standing right above a near one in the image
    img = canvas()
    near = np.array([[150, 300], [210, 300], [185, 220], [175, 220]], np.int32)
    far = np.array([[170, 212], [190, 212], [181, 185], [179, 185]], np.int32)
    cv2.fillPoly(img, [near, far], CONE_BGR["yellow"])
    dets = make_detector("color").detect(img)
    assert len(dets) == 2


def test_bad_input_raises():
    with pytest.raises(ValueError):
        make_detector("color").detect(np.zeros((10, 10), np.uint8))

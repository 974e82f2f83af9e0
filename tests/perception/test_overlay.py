"""The seed's visualisation drawn on a copy of the frame."""
import numpy as np

from perception.camera import CameraModel
from perception.detection import Detection
from perception.overlay import BOX_COLOURS_BGR, WHITE, draw_overlay
from perception.waypoint import compute_gates


def test_boxes_in_cone_colours_white_for_unknown_and_input_untouched():
    img = np.zeros((400, 400, 3), np.uint8)
    dets = [Detection((50, 100, 80, 160), "red"), Detection((200, 100, 230, 160), "unknown"),
            Detection((300, 100, 330, 160), "blue")]
    out = draw_overlay(img, dets)
    assert img.sum() == 0                           # a copy
    assert tuple(out[130, 50]) == BOX_COLOURS_BGR["red"]
    assert tuple(out[130, 200]) == WHITE
    assert tuple(out[130, 300]) == BOX_COLOURS_BGR["blue"]
    assert (out[80:100, 50:120] > 0).any()          # the label above the box


def test_gate_points_line_and_arrow():
    img = np.zeros((400, 400, 3), np.uint8)
    dets = [Detection((100, 200, 120, 240), "red", depth_m=2.0), Detection((280, 200, 300, 240), "yellow", depth_m=2.0)]
    gates = compute_gates(dets, CameraModel())
    out = draw_overlay(img, [], gates)
    lb, rb, mid, tip = gates[0].pixels
    assert tuple(out[int(lb[1]), int(lb[0])]) == WHITE
    assert tuple(out[int(mid[1]), 200]) == WHITE                  # the line between the bases
    assert (out[int(tip[1]):int(mid[1]) - 4, 195:206] > 0).any()  # the arrow above the midpoint
    assert tuple(out[100, 200]) == (0, 0, 0)

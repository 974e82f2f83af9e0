"""Boxes + depth -> gates (camera frame) -> gate observations (map frame)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from perception.camera import CameraModel
from perception.detection import Detection
from perception.synthetic import SceneCone, cone_polygon, render_scene
from perception.waypoint import (WaypointParams, box_rejection, compute_gates, gate_to_map, locate_cones,
                                 nearest_gate, normal_to_sight, pair_cones, roi_depth)
from planning.geometry import Pose2D
from planning.rules import Cone, Side, make_gate

CAM = CameraModel()
NO_OFFSET = WaypointParams(offset_dist_m=0.0)


def cone_det(x, y, colour, depth=True, cam=CAM):
    """The true box of a 0.18 m cone at camera (x, y) on the floor, with its depth."""
    _, box = cone_polygon(cam, SceneCone(x, y, colour))
    return Detection(box, colour, 0.9, x if depth else None)


# --- ROI depth -------------------------------------------------------------------------------

def depth_with_roi(values_mm, box=(180.0, 180.0, 220.0, 260.0)):
    """A depth image filled with 3000 mm whose ROI for ``box`` holds ``values_mm`` (cycled)."""
    depth = np.full((720, 1280), 3000, np.uint16)
    x1, y1, x2, y2 = box
    cu, cv = (x1 + x2) / 2, (y1 + y2) / 2
    hw, hh = (x2 - x1) / 16, (y2 - y1) / 16
    u1, v1 = CAM.rgb_to_depth_px(cu - hw, cv - hh)
    u2, v2 = CAM.rgb_to_depth_px(cu + hw, cv + hh)
    roi = depth[int(math.floor(v1)):int(math.ceil(v2)), int(math.floor(u1)):int(math.ceil(u2))]
    flat = np.resize(np.asarray(values_mm, dtype=np.uint16), roi.size)
    roi[...] = flat.reshape(roi.shape)
    return depth, box, roi.size


def test_roi_is_centred_eighth_scaled_into_depth_image():
    depth, box, n = depth_with_roi([2000])
    # box 40 x 80 px -> ROI 5 x 10 RGB px -> 16 x 18 depth px
    assert n == 16 * 18
    assert roi_depth(depth, box, CAM) == pytest.approx(2.0)


def test_roi_depth_ignores_holes_and_saturation_and_takes_the_median():
    depth, box, _ = depth_with_roi([0, 65535, 2000, 2100, 2050, 0, 65535, 9000])
    # valid: 2000, 2100, 2050, 9000 (an outlier) -> median 2.075, a mean would say 3.79
    assert roi_depth(depth, box, CAM) == pytest.approx(2.075)


def test_roi_depth_float_metres_ignores_nan_inf_and_zero():
    _, box, _ = depth_with_roi([1])
    depth = np.full((720, 1280), 5.0, np.float32)
    u1, v1 = CAM.rgb_to_depth_px(197.5, 215.0)
    sl = (slice(int(v1), int(v1) + 18), slice(int(u1), int(u1) + 16))
    roi = depth[sl]
    roi[:] = 1.5
    roi[0, :] = np.nan
    roi[1, :] = np.inf
    roi[2, :] = 0.0
    assert roi_depth(depth, box, CAM) == pytest.approx(1.5)


def test_roi_depth_all_invalid_is_none():
    depth, box, _ = depth_with_roi([0, 65535])
    assert roi_depth(depth, box, CAM) is None
    nan = np.full((720, 1280), np.nan, np.float32)
    assert roi_depth(nan, box, CAM) is None


def test_invalid_roi_depth_drops_the_cone_and_valid_range_is_enforced():
    depth, box, _ = depth_with_roi([0, 65535])
    det = Detection(box, "red")
    assert locate_cones([det], CAM, depth) == []
    for mm, kept in ((700, False), (760, True), (7900, True), (8100, False)):
        depth, box, _ = depth_with_roi([mm])
        assert bool(locate_cones([Detection(box, "red")], CAM, depth)) is kept, mm


def test_depth_image_of_the_wrong_shape_raises():
    with pytest.raises(ValueError, match="720x1280"):
        locate_cones([Detection((180, 180, 220, 260), "red")], CAM, np.zeros((400, 400), np.uint16))


# --- box filters -----------------------------------------------------------------------------

@pytest.mark.parametrize("box,reason", [
    ((190, 190, 198, 205), "area"),           # 8 x 15 = 120 px^2 < 150
    ((100, 100, 200, 251), "area"),           # 100 x 151 = 15100 > 15000
    ((190, 190, 210, 210), "aspect"),         # square: width not < height
    ((190, 200, 230, 230), "aspect"),         # wider than tall
    ((190, 350, 210, 399.5), "border"),       # bottom edge on the image border
    ((190, 200, 205, 230), None),             # 15 x 30: fine
    ((100, 100, 199, 251), None),             # 99 x 151 = 14949: fine
])
def test_box_filters(box, reason):
    assert box_rejection(Detection(box, "red"), CAM) == reason


def test_filtered_boxes_and_ruleless_colours_make_no_gate():
    dets = [Detection((190, 190, 210, 210), "red", depth_m=2.0),      # square
            Detection((190, 200, 205, 230), "green", depth_m=2.0),    # no rule
            Detection((150, 200, 165, 230), "unknown", depth_m=2.0)]  # unsure colour
    assert compute_gates(dets, CAM) == []


def test_centre_point_option_projects_the_box_centre():
    det = Detection((190.0, 200.0, 210.0, 240.0), "red", depth_m=2.0)
    foot = locate_cones([det], CAM, params=NO_OFFSET)[0].point
    centre = locate_cones([det], CAM, params=replace(NO_OFFSET, use_foot_point=False))[0].point
    assert foot[2] == pytest.approx(-(240 - 200) * 2.0 / CAM.fy)
    assert centre[2] == pytest.approx(-(220 - 200) * 2.0 / CAM.fy)


# --- gates -------------------------------------------------------------------------------------

def test_gate_from_two_cones_with_offset_and_floor_target():
    dets = [cone_det(2.0, 0.5, "red"), cone_det(2.0, -0.5, "yellow")]
    gates = compute_gates(dets, CAM)
    assert len(gates) == 1
    g = gates[0]
    # depth 2.0 - OFFSET_DIST 0.1 = 1.9; y scales with depth
    assert g.left.x == pytest.approx(1.9) and g.left.y == pytest.approx(0.5 * 1.9 / 2.0, abs=1e-3)
    assert g.right.y == pytest.approx(-0.5 * 1.9 / 2.0, abs=1e-3)
    assert g.left.z == pytest.approx(-0.244 * 1.9 / 2.0, abs=1e-3)
    assert g.target == pytest.approx((1.9, 0.0, -0.24), abs=1e-3)
    assert g.direction == pytest.approx(0.0, abs=1e-6)
    assert not g.reversed and not g.is_single_cone
    assert g.distance == pytest.approx(math.hypot(1.9, 0.24), abs=1e-3)
    assert g.left.colour == "red" and g.right.colour == "yellow"
    assert g.detections == (0, 1)
    # the seed's 4 points: left base, right base, midpoint, a direction point above the midpoint
    lb, rb, mid, tip = g.pixels
    assert lb == pytest.approx(dets[0].foot) and rb == pytest.approx(dets[1].foot)
    assert mid == pytest.approx(((lb[0] + rb[0]) / 2, (lb[1] + rb[1]) / 2))
    assert tip[1] < mid[1] and tip[0] == pytest.approx(mid[0], abs=0.5)


def test_gate_from_the_depth_image():
    rgb, depth, boxes = render_scene([SceneCone(2.0, 0.5, "red"), SceneCone(2.0, -0.5, "yellow")],
                                     rng=np.random.default_rng(3), depth_noise_m=0.01, hole_fraction=0.2)
    dets = [Detection(boxes[0], "red"), Detection(boxes[1], "yellow")]
    g = nearest_gate(dets, CAM, depth, NO_OFFSET)
    assert g is not None
    assert g.target[:2] == pytest.approx((2.0, 0.0), abs=0.03)
    assert g.width == pytest.approx(1.0, abs=0.03)


def test_reversed_order_is_a_one_way_door_with_the_legal_heading():
    dets = [cone_det(2.0, -0.5, "red"), cone_det(2.0, 0.5, "yellow")]   # red on the right
    g = compute_gates(dets, CAM)[0]
    assert g.reversed
    assert abs(g.direction) == pytest.approx(math.pi, abs=1e-6)        # legal: towards the camera
    lb, rb, mid, tip = g.pixels
    assert tip[1] > mid[1]                                             # arrow points down the image
    # rules agree: the same cones in the map give a gate whose direction points at the camera
    gate = make_gate(Cone(g.left.x, g.left.y, "red"), Cone(g.right.x, g.right.y, "yellow"))
    assert math.cos(gate.direction - g.direction) == pytest.approx(1.0)


def test_oblique_gate_direction():
    dets = [cone_det(2.5, 0.6, "red"), cone_det(1.9, -0.4, "blue")]
    g = compute_gates(dets, CAM, params=NO_OFFSET)[0]
    dx, dy = 2.5 - 1.9, 0.6 - (-0.4)
    assert g.direction == pytest.approx(math.atan2(-dx, dy), abs=1e-3)
    assert not g.reversed


@pytest.mark.parametrize("colour,side", [("red", "left"), ("orange", "left"), ("yellow", "right"), ("blue", "right")])
def test_virtual_cone_on_the_missing_side(colour, side):
    det = cone_det(2.0, 0.2, colour)
    g = compute_gates([det], CAM, params=NO_OFFSET)[0]
    assert g.is_single_cone and not g.reversed
    real, virt = (g.left, g.right) if side == "left" else (g.right, g.left)
    assert not real.virtual and virt.virtual and real.colour == colour
    off = 6.0 * det.width * 2.0 / CAM.fx                   # 6 box widths in metres at the depth (~0.9 m)
    assert off == pytest.approx(0.9, abs=0.02)
    assert virt.x == pytest.approx(real.x)
    assert virt.y == pytest.approx(real.y - off if side == "left" else real.y + off)
    assert g.target[1] == pytest.approx((real.y + virt.y) / 2)
    assert g.direction == pytest.approx(0.0, abs=1e-9)
    lb, rb, _, _ = g.pixels
    assert rb[0] - lb[0] == pytest.approx(6.0 * det.width)  # virtual base 6 box widths to the side in the image


def test_midpoint_above_the_camera_is_dropped():
    # boxes above the image centre at 2 m: cones above the camera (on a shelf)
    dets = [Detection((100, 100, 120, 140), "red", depth_m=2.0), Detection((280, 100, 300, 140), "yellow", depth_m=2.0)]
    assert compute_gates(dets, CAM) == []


def test_width_limits_make_single_cones():
    narrow = [cone_det(2.0, 0.25, "red"), cone_det(2.0, -0.25, "yellow")]    # 0.5 m < 0.6
    wide = [cone_det(3.0, 1.4, "red"), cone_det(3.0, -1.4, "yellow")]        # 2.8 m > 2.5
    for dets in (narrow, wide):
        gates = compute_gates(dets, CAM, params=NO_OFFSET)
        assert len(gates) == 2 and all(g.is_single_cone for g in gates)


def test_cones_along_the_view_are_not_a_gate():
    # a red behind a yellow on the centre line: 1.0 m apart but along the optical axis
    dets = [cone_det(2.0, 0.0, "yellow"), cone_det(3.0, 0.05, "red")]
    gates = compute_gates(dets, CAM, params=NO_OFFSET)
    assert len(gates) == 2 and all(g.is_single_cone for g in gates)


def test_gate_means_its_segment_crosses_the_line_of_sight():
    # SPEC section 1: a gate when the angle between its segment's normal and the line of sight
    # to its midpoint is below 60 degrees, whatever the camera's own heading
    assert normal_to_sight((2.0, 0.5, 0.0), (2.0, -0.5, 0.0)) == pytest.approx(0.0, abs=1e-12)
    assert normal_to_sight((2.0, 0.0, 0.0), (3.0, 0.0, 0.0)) == pytest.approx(math.pi / 2)
    # slalom cones 1.6 m apart along a corridor, seen with the robot turned 25 degrees
    # towards them: the camera's y axis is 65 degrees off the segment, the line of sight
    # runs along it -> two single cones
    yaw = math.radians(25.0)

    def seen(x, y):  # a map point with the camera at (0, -0.4) heading `yaw`
        dx, dy = x, y + 0.4
        return dx * math.cos(yaw) + dy * math.sin(yaw), -dx * math.sin(yaw) + dy * math.cos(yaw)

    dets = [cone_det(*seen(1.4, 0.0), "red"), cone_det(*seen(3.0, 0.0), "yellow")]
    gates = compute_gates(dets, CAM, params=NO_OFFSET)
    assert len(gates) == 2 and all(g.is_single_cone for g in gates)
    # a real gate seen 40 degrees off the optical axis, square to its line of sight: a gate
    c, s = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    mx, my = 2.5 * c, 2.5 * s
    dets = [cone_det(mx - 0.5 * s, my + 0.5 * c, "red"), cone_det(mx + 0.5 * s, my - 0.5 * c, "yellow")]
    gates = compute_gates(dets, CAM, params=NO_OFFSET)
    assert len(gates) == 1 and not gates[0].is_single_cone
    # straight ahead but turned 40 degrees against the line of sight: still a gate (< 60)
    dets = [cone_det(2.5 - 0.5 * s, 0.5 * c, "red"), cone_det(2.5 + 0.5 * s, -0.5 * c, "yellow")]
    gates = compute_gates(dets, CAM, params=NO_OFFSET)
    assert len(gates) == 1 and not gates[0].is_single_cone
    # the threshold is configurable
    strict = replace(NO_OFFSET, max_gate_normal_rad=math.radians(20.0))
    assert all(g.is_single_cone for g in compute_gates(dets, CAM, params=strict))


def test_slalom_gates_are_paired_by_geometry_not_by_closest_colour():
    # gate A is skewed: its yellow is farther (2.6 m) than gate B's yellow (2.4 m), so the seed's
    # "closest red + closest yellow" would pair A's red with B's yellow.
    cones = [cone_det(2.0, 0.6, "red"), cone_det(2.6, -0.4, "yellow"),      # gate A
             cone_det(2.4, -1.6, "yellow"), cone_det(3.6, -0.7, "red"),     # gate B (offset to the right)
             cone_det(4.8, 0.5, "yellow"), cone_det(4.8, 1.5, "red")]       # gate C
    gates = compute_gates(cones, CAM, params=NO_OFFSET)
    assert [g.detections for g in gates] == [(0, 1), (3, 2), (5, 4)]       # nearest first
    assert all(not g.is_single_cone for g in gates)
    assert [round(g.target[0], 1) for g in gates] == [2.3, 3.0, 4.8]
    dists = [g.distance for g in gates]
    assert dists == sorted(dists)
    # the seed's pairing for comparison: closest red (index 0) with closest yellow (index 2)
    located = locate_cones(cones, CAM, params=NO_OFFSET)
    closest_yellow = min((c for c in located if c.side is Side.RIGHT), key=lambda c: c.depth_m)
    assert closest_yellow.index == 2
    pairs, rest = pair_cones(located, NO_OFFSET)
    assert {(a.index, b.index) for a, b in pairs} == {(0, 1), (3, 2), (5, 4)} and rest == []


def test_configurable_sides_blue_left():
    sides = {"red": Side.LEFT, "orange": Side.LEFT, "yellow": Side.RIGHT, "blue": Side.LEFT}
    dets = [cone_det(2.0, 0.5, "blue"), cone_det(2.0, -0.5, "yellow")]
    g = compute_gates(dets, CAM, sides=sides)[0]
    assert g.left.colour == "blue" and not g.reversed
    g2 = compute_gates([cone_det(2.0, 0.5, "blue"), cone_det(2.0, -0.5, "red")], CAM, sides=sides)
    assert all(x.is_single_cone for x in g2)      # both left-side: no gate


# --- camera -> map -----------------------------------------------------------------------------

def test_gate_to_map_uses_mount_offset_and_pose():
    cam = replace(CAM, mount_x=0.1, mount_y=0.0)
    dets = [cone_det(2.0, 0.5, "red", cam=cam), cone_det(2.0, -0.5, "yellow", cam=cam)]
    g = compute_gates(dets, cam, params=NO_OFFSET)[0]
    pose = Pose2D(1.0, 2.0, math.pi / 2)           # facing +y in the map
    obs = gate_to_map(g, pose, cam, stamp=12.5)
    # camera (2.0, 0) + mount 0.1 -> base (2.1, 0) -> map (1.0, 2.0 + 2.1)
    assert obs.stamp == 12.5
    assert (obs.target.x, obs.target.y) == pytest.approx((1.0, 4.1), abs=1e-3)
    assert obs.direction == pytest.approx(math.pi / 2, abs=1e-6)
    assert (obs.left.x, obs.left.y) == pytest.approx((0.5, 4.1), abs=1e-3)     # red to the left (west)
    assert (obs.right.x, obs.right.y) == pytest.approx((1.5, 4.1), abs=1e-3)
    assert obs.left.colour == "red" and not obs.reversed and not obs.is_single_cone
    assert obs.distance == pytest.approx(g.distance)
    # the map-frame gate agrees with the rules' direction
    gate = make_gate(Cone(obs.left.x, obs.left.y, "red"), Cone(obs.right.x, obs.right.y, "yellow"))
    assert gate.direction == pytest.approx(obs.direction)


def test_gate_to_map_keeps_reversed_and_virtual():
    g = compute_gates([cone_det(2.0, -0.5, "red"), cone_det(2.0, 0.5, "yellow")], CAM)[0]
    obs = gate_to_map(g, Pose2D(0.0, 0.0, 0.3), CAM, 1.0)
    assert obs.reversed and math.cos(obs.direction - (math.pi + 0.3)) == pytest.approx(1.0)
    single = compute_gates([cone_det(2.0, 0.5, "yellow")], CAM)[0]
    obs = gate_to_map(single, Pose2D(0.0, 0.0, 0.0), CAM, 1.0)
    assert obs.is_single_cone and obs.left.virtual and not obs.right.virtual

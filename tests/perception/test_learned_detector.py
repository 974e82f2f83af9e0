"""The ``learned`` detector: the shipped ONNX model through OpenCV's DNN (no torch needed).

Runs the model on a frame of the project's renderer with known cones (boxes and colours
from the renderer's cone-id layer), checks the decoding on a hand-made output, and that a
missing, corrupt or foreign model file gives one clear error (exit 2 from the CLI).
"""
import math

import cv2
import numpy as np
import pytest

from mission.cli import main
from mission.sim.render import RenderParams, render_layers, sensor_rgb
from perception.camera import CameraModel
from perception.detection import iou
from perception.detectors import make_detector
from perception.detectors.learned import DEFAULT_MODEL, LearnedDetector, Padding, decode, merge_flipped, prepare
from perception.errors import PerceptionInputError
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.sim.worlds import room

CONES = [Cone(3.0, 3.6, "red"), Cone(3.0, 2.4, "yellow"), Cone(4.5, 4.4, "orange"),
         Cone(4.5, 1.6, "blue"), Cone(2.2, 3.0, "green")]        # none hides another


def rendered_frame(cones=CONES, seed=0):
    """A 400 x 400 OAK-D frame of a room with ``cones`` and their true visible boxes."""
    grid = room(10.0, 6.0)
    cam = CameraModel()
    pose = Pose2D(0.8, 3.0, 0.0)
    params = RenderParams()
    layers = render_layers(grid, cones, [], pose, cam, params)
    bgr = sensor_rgb(layers, np.random.default_rng(seed), params)
    truth = []
    for i, c in enumerate(cones):
        ys, xs = np.nonzero(layers.object_id == i)
        truth.append(((float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)), c.colour))
    return bgr, truth


@pytest.fixture(scope="module")
def detector():
    return LearnedDetector()


def test_shipped_model_is_small_and_registered():
    assert DEFAULT_MODEL.is_file() and DEFAULT_MODEL.stat().st_size <= 10 * 1024 * 1024
    assert make_detector("learned").name == "learned"


def test_finds_every_cone_of_a_rendered_frame_with_its_colour(detector):
    bgr, truth = rendered_frame()
    dets = detector.detect(bgr)
    for box, colour in truth:
        best = max(dets, key=lambda d: iou(d.bbox, box))
        assert iou(best.bbox, box) >= 0.5, (colour, box, best)
        assert best.colour == colour
    assert len([d for d in dets if d.score >= 0.5]) == len(truth)


def test_the_orange_cone_of_a_rendered_frame_is_orange(detector):
    bgr, truth = rendered_frame()
    dets = detector.detect(bgr)
    box = next(b for b, c in truth if c == "orange")
    assert max(dets, key=lambda d: iou(d.bbox, box)).colour == "orange"


def test_empty_room_gives_no_confident_cone(detector):
    bgr, _ = rendered_frame(cones=[])
    assert [d for d in detector.detect(bgr) if d.score >= 0.5] == []


def test_other_image_sizes_map_back_to_their_pixels(detector):
    bgr, truth = rendered_frame()
    wide = cv2.resize(bgr, (600, 300))               # not a multiple of 32, other aspect
    dets = detector.detect(wide)
    for (x1, y1, x2, y2), colour in truth:
        box = (x1 * 1.5, y1 * 0.75, x2 * 1.5, y2 * 0.75)
        best = max(dets, key=lambda d: iou(d.bbox, box))
        assert iou(best.bbox, box) >= 0.4 and best.colour == colour


def test_prepare_pads_to_a_multiple_of_32_and_scales_big_images():
    blob, pad = prepare(np.zeros((252, 1024, 3), np.uint8))
    assert blob.shape == (1, 3, 256, 1024) and pad.scale == 1.0
    blob, pad = prepare(np.zeros((1000, 2000, 3), np.uint8), max_side=1024)
    assert blob.shape == (1, 3, 512, 1024) and pad.scale == pytest.approx(0.512)


def test_decode_reads_a_peak_as_a_box():
    out = np.zeros((1, 10, 16, 16), np.float32)
    out[0, 0, 5, 7] = 0.9                      # heat peak at cell (x 7, y 5)
    out[0, 1 + 3, 5, 7] = 1.0                  # blue
    out[0, 6:8, 5, 7] = 0.5                    # centre in the middle of the cell
    out[0, 8, 5, 7], out[0, 9, 5, 7] = math.log(2.0), math.log(5.0)   # 8 x 20 px
    dets = decode(out, Padding(1.0, 64, 64, 64, 64))
    assert len(dets) == 1
    d = dets[0]
    assert d.colour == "blue" and d.score == pytest.approx(0.9)
    assert d.bbox == pytest.approx((26.0, 12.0, 34.0, 32.0))
    assert decode(out, Padding(1.0, 64, 64, 64, 64), conf=0.95) == []
    with pytest.raises(ValueError):
        decode(np.zeros((1, 6, 4, 4), np.float32), Padding(1.0, 16, 16, 16, 16))


def neighbour_cells(second_dx_px):
    """A 20 x 40 px yellow cone's peak at cell (8, 8), and the next cell (9, 8), lower, whose
    box centre lies ``second_dx_px`` right of the first box's centre."""
    out = np.zeros((1, 10, 16, 16), np.float32)
    for x, heat, ox in ((8, 0.9, 0.5), (9, 0.7, 0.5 + (second_dx_px - 4) / 4)):
        out[0, 0, 8, x] = heat
        out[0, 1 + 2, 8, x] = 1.0                     # yellow
        out[0, 6, 8, x], out[0, 7, 8, x] = ox, 0.5
        out[0, 8, 8, x], out[0, 9, 8, x] = math.log(5.0), math.log(10.0)
    return out


@pytest.mark.parametrize("second_dx_px, cones", [(0, 1), (16, 2)])
def test_a_cell_beside_a_peak_proposes_a_cone_of_its_own(second_dx_px, cones):
    """Every cell over ``conf`` proposes a box, not only local maxima: two yellow cones
    overlapping in the image, centres 16 px apart, peak a cell apart and both are found;
    a peak's neighbour predicting the same box is the same cone (NMS)."""
    dets = decode(neighbour_cells(second_dx_px), Padding(1.0, 64, 64, 64, 64))
    assert len(dets) == cones
    assert dets[0].score == pytest.approx(0.9)
    assert dets[0].bbox == pytest.approx((24.0, 14.0, 44.0, 54.0))
    if cones == 2:
        assert dets[1].bbox == pytest.approx((40.0, 14.0, 60.0, 54.0)) and dets[1].colour == "yellow"
        assert len(decode(neighbour_cells(second_dx_px), Padding(1.0, 64, 64, 64, 64), peaks_only=True)) == 1


def overlapping_cells(dx_px, second_colour):
    """A 20 x 40 px yellow cone's peak at cell (8, 8), and a lower cell (9, 8) predicting a
    box of ``second_colour``, the same size, ``dx_px`` to the right (IoU (20 - dx) / (20 + dx))."""
    out = neighbour_cells(dx_px)
    out[0, 1:6, 8, 9] = 0.0
    out[0, 1 + ("red", "orange", "yellow", "blue", "green").index(second_colour), 8, 9] = 1.0
    return out


@pytest.mark.parametrize("dx_px, colour, iou_other, cones", [
    (7, "yellow", 0.5, 1),   # IoU 0.48, one colour: a cone's other cell
    (7, "red", 0.5, 2),      # IoU 0.48, two colours: a red cone half behind the yellow one
    (4, "red", 0.5, 1),      # IoU 0.67 over two colours: one cone, its colour unsure
    (7, "red", 0.4, 1),      # a colour-blind NMS at 0.4 (the earlier decoding) drops it
])
def test_nms_between_colours_is_looser_than_within_a_colour(dx_px, colour, iou_other, cones):
    dets = decode(overlapping_cells(dx_px, colour), Padding(1.0, 64, 64, 64, 64), iou=0.4, iou_other=iou_other)
    assert len(dets) == cones
    assert dets[0].colour == "yellow" and dets[0].score == pytest.approx(0.9)
    if cones == 2:
        assert dets[1].colour == colour and dets[1].bbox == pytest.approx((31.0, 14.0, 51.0, 54.0))


def contained_pair(inner_colour, inner_dx_cells=0):
    """A near blue cone 40 x 80 px round (66, 66), and a 16 x 20 px box of ``inner_colour``
    inside it round (66 + 4 * inner_dx_cells, 42), with a lower score."""
    out = np.zeros((1, 10, 32, 32), np.float32)
    colours = ("red", "orange", "yellow", "blue", "green")
    out[0, 0, 16, 16] = 0.9
    out[0, 1 + 3, 16, 16] = 1.0
    out[0, 6:8, 16, 16] = 0.5
    out[0, 8, 16, 16], out[0, 9, 16, 16] = math.log(10.0), math.log(20.0)
    x = 16 + inner_dx_cells
    out[0, 0, 10, x] = 0.6
    out[0, 1 + colours.index(inner_colour), 10, x] = 1.0
    out[0, 6:8, 10, x] = 0.5
    out[0, 8, 10, x], out[0, 9, 10, x] = math.log(4.0), math.log(5.0)
    return out


@pytest.mark.parametrize("inner_colour, kept", [("blue", False), ("red", True)])
def test_a_box_inside_a_better_one_is_dropped_only_when_it_has_the_same_colour(inner_colour, kept):
    """A blue cone's top found as a cone of its own is a duplicate; a red cone partly hidden
    behind the blue one (its visible part inside the blue cone's box) is a cone."""
    dets = decode(contained_pair(inner_colour), Padding(1.0, 128, 128, 128, 128))
    assert [d.colour for d in dets] == (["blue", inner_colour] if kept else ["blue"])


@pytest.mark.parametrize("dx_cells, kept", [(1, False), (2, True), (-2, True)])
def test_a_same_colour_box_inside_is_dropped_only_on_the_better_ones_axis(dx_cells, kept):
    """Centres 4 px apart (0.1 of the 40 px box): the cone's own top; 8 px apart (0.2): a
    farther blue cone seen beside the nearer one's narrow top, kept."""
    dets = decode(contained_pair("blue", dx_cells), Padding(1.0, 128, 128, 128, 128))
    assert len(dets) == (2 if kept else 1)
    assert dets[0].bbox == pytest.approx((46.0, 26.0, 86.0, 106.0))


def test_merge_flipped_mirrors_cells_and_offsets_back():
    """The mirrored input's output, mirrored back: cell j is cell W - 1 - j there, the x
    offset ox is 1 - ox there; every channel is the mean of the two."""
    w = 16
    a = np.zeros((1, 10, 8, w), np.float32)
    a[0, 0, 3, 5], a[0, 6, 3, 5], a[0, 7, 3, 5], a[0, 8, 3, 5] = 0.8, 0.25, 0.4, 1.0
    b = np.zeros_like(a)                                # the same peak, seen in the mirror image
    b[0, 0, 3, w - 1 - 5], b[0, 6, 3, w - 1 - 5], b[0, 7, 3, w - 1 - 5] = 0.6, 0.75, 0.6
    b[0, 8, 3, w - 1 - 5] = 2.0
    m = merge_flipped(a, b)
    assert m[0, 0, 3, 5] == pytest.approx(0.7)
    assert m[0, 6, 3, 5] == pytest.approx(0.25)          # (0.25 + (1 - 0.75)) / 2
    assert m[0, 7, 3, 5] == pytest.approx(0.5)
    assert m[0, 8, 3, 5] == pytest.approx(1.5)
    assert m[0, 0, 3, w - 1 - 5] == 0.0                  # nothing left at the mirrored cell
    assert b[0, 0, 3, w - 1 - 5] == pytest.approx(0.6)   # inputs untouched
    with pytest.raises(ValueError):
        merge_flipped(a, b[..., :-1])


def test_a_symmetric_output_is_its_own_flip():
    """An output whose mirror image (x offsets as 1 - ox) is itself comes back unchanged."""
    rng = np.random.default_rng(3)
    a = rng.random((1, 10, 6, 8)).astype(np.float32)
    b = a[..., ::-1].copy()
    b[:, 6] = 1.0 - b[:, 6]
    assert np.allclose(merge_flipped(a, b), a, atol=1e-6)


def test_the_flip_detector_finds_every_cone_of_a_rendered_frame():
    det = make_detector("learned-flip")
    assert det.name == "learned-flip" and det.flip
    bgr, truth = rendered_frame()
    dets = det.detect(bgr)
    for box, colour in truth:
        best = max(dets, key=lambda d: iou(d.bbox, box))
        assert iou(best.bbox, box) >= 0.5 and best.colour == colour
    assert len(dets) == len(truth)
    out, _ = det.forward(bgr)
    plain, _ = LearnedDetector().forward(bgr)
    assert not np.allclose(out, plain)                    # the mirror image did count


def test_missing_corrupt_and_foreign_models_raise_one_clear_error(tmp_path):
    with pytest.raises(PerceptionInputError, match="not found"):
        LearnedDetector(tmp_path / "none.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x07garbage" * 100)
    with pytest.raises(PerceptionInputError, match="bad.onnx"):
        LearnedDetector(bad)
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, 32, 32])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 3, 32, 32])
    model = helper.make_model(helper.make_graph([helper.make_node("Relu", ["x"], ["y"])], "g", [x], [y]),
                              opset_imports=[helper.make_opsetid("", 13)])
    foreign = tmp_path / "foreign.onnx"
    onnx.save(model, str(foreign))
    with pytest.raises(PerceptionInputError, match="not a cone model"):
        LearnedDetector(foreign)


def test_cli_detect_with_learned(tmp_path, capsys):
    bgr, truth = rendered_frame()
    img = tmp_path / "frame.png"
    cv2.imwrite(str(img), bgr)
    assert main(["detect", str(img), "--detector", "learned", "--json"]) == 0
    import json
    obj = json.loads(capsys.readouterr().out)
    said = [d["color"] for d in obj["detections"] if d["score"] >= 0.5]
    assert len(said) == len(truth)
    assert {c for _, c in truth} <= set(said)


def test_cli_corrupt_model_exits_2_with_one_line(tmp_path, capsys):
    bgr, _ = rendered_frame()
    img = tmp_path / "frame.png"
    cv2.imwrite(str(img), bgr)
    bad = tmp_path / "corrupt.onnx"
    bad.write_bytes(DEFAULT_MODEL.read_bytes()[:5000])      # a truncated copy
    assert main(["detect", str(img), "--detector", f"learned:{bad}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "corrupt.onnx" in err and "detector" in err
    assert main(["detect", str(img), "--detector", f"learned:{tmp_path / 'missing.onnx'}"]) == 2
    assert "missing.onnx" in capsys.readouterr().err


def test_sim_with_a_bad_detector_exits_2_before_the_run(tmp_path, capsys):
    assert main(["sim", "--camera", "rendered", "--detector", f"learned:{tmp_path / 'none.onnx'}",
                 "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none.onnx" in err
    assert not (tmp_path / "run").exists()

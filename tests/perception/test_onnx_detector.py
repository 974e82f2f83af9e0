"""The YOLOv8 ONNX backend: letterbox, output decoding, threshold, NMS, class colours, run
through cv2.dnn on a tiny YOLOv8-shaped model built here with the ``onnx`` package."""
import numpy as np
import pytest

from perception.detectors import make_detector
from perception.detectors.yolo_onnx import Letterbox, OnnxDetector, colours_from_names, decode_yolov8, letterbox
from perception.errors import PerceptionInputError


def raw_output(rows):
    """(1, 4 + nc, N) from a list of (cx, cy, w, h, score_class0, score_class1, ...)."""
    return np.asarray(rows, dtype=np.float32).T[None]


def test_letterbox_geometry():
    img = np.full((100, 200, 3), 7, np.uint8)
    out, lb = letterbox(img, 64)
    assert out.shape == (64, 64, 3)
    assert lb == Letterbox(scale=0.32, pad_x=0, pad_y=16, width=200, height=100)
    assert (out[:16] == 114).all() and (out[48:] == 114).all() and (out[16:48] == 7).all()


def test_decode_maps_back_through_the_letterbox():
    lb = Letterbox(0.32, 0, 16, 200, 100)
    dets = decode_yolov8(raw_output([[32, 32, 16, 16, 0.9, 0.1]]), lb, class_colours=["red", "yellow"])
    assert len(dets) == 1
    assert dets[0].bbox == pytest.approx((75.0, 25.0, 125.0, 75.0))
    assert dets[0].colour == "red" and dets[0].score == pytest.approx(0.9)


def test_decode_threshold_nms_and_class():
    lb = Letterbox(1.0, 0, 0, 640, 640)
    rows = [[100, 100, 20, 40, 0.95, 0.0],     # kept
            [101, 101, 20, 40, 0.80, 0.0],     # overlaps the first: suppressed
            [300, 300, 20, 40, 0.10, 0.70],    # class 1, kept
            [500, 500, 20, 40, 0.49, 0.20]]    # below the seed's 0.5: dropped
    dets = decode_yolov8(raw_output(rows), lb, conf=0.5, class_colours=["blue", "yellow"])
    assert [d.colour for d in dets] == ["blue", "yellow"]
    assert dets[0].bbox == pytest.approx((90, 80, 110, 120))
    assert dets[1].score == pytest.approx(0.7)
    # transposed layout (1, N, 4+nc) decodes the same
    again = decode_yolov8(raw_output(rows).transpose(0, 2, 1), lb, conf=0.5, class_colours=["blue", "yellow"])
    assert [d.bbox for d in again] == [d.bbox for d in dets]


def test_decode_clips_to_the_image_and_unknown_without_names():
    lb = Letterbox(1.0, 0, 0, 100, 100)
    dets = decode_yolov8(raw_output([[5, 95, 20, 20, 0.9]]), lb)
    assert dets[0].bbox == pytest.approx((0, 85, 15, 100))
    assert dets[0].colour == "unknown"
    assert decode_yolov8(raw_output([[5, 5, 2, 2, 0.1]]), lb) == []
    with pytest.raises(ValueError):
        decode_yolov8(np.zeros((1, 3, 4), np.float32), lb)


def test_colours_from_names():
    assert colours_from_names(["cone", "Blue Cone", "yellow_cone", "big orange"]) == \
        ["unknown", "blue", "yellow", "orange"]


def build_tiny_yolov8(path, rows, size=64):
    """input (1,3,S,S) -> GlobalAveragePool -> 1x1 Conv (zero weights, bias = the wanted output)
    -> Reshape (1, 4+nc, N): always outputs ``rows`` (YOLOv8 layout), whatever the image."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper
    out = np.asarray(rows, dtype=np.float32).T            # (4+nc, N)
    c, n = out.shape
    weight = np.zeros((c * n, 3, 1, 1), np.float32)
    bias = out.reshape(-1).astype(np.float32)
    graph = helper.make_graph(
        [helper.make_node("GlobalAveragePool", ["images"], ["pooled"]),
         helper.make_node("Conv", ["pooled", "W", "B"], ["conv"], kernel_shape=[1, 1]),
         helper.make_node("Reshape", ["conv", "shape"], ["output0"])],
        "tiny_yolov8",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, c, n])],
        initializer=[numpy_helper.from_array(weight, "W"), numpy_helper.from_array(bias, "B"),
                     numpy_helper.from_array(np.array([1, c, n], np.int64), "shape")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    entry = model.metadata_props.add()
    entry.key, entry.value = "names", "{0: 'blue_cone', 1: 'yellow_cone'}"
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def test_onnx_detector_runs_a_tiny_yolov8_model(tmp_path):
    rows = [[32, 32, 8, 16, 0.9, 0.05],      # letterbox coords
            [33, 33, 8, 16, 0.6, 0.05],      # duplicate -> NMS
            [12, 40, 4, 8, 0.1, 0.8],
            [50, 20, 4, 8, 0.3, 0.3]]        # below threshold
    path = build_tiny_yolov8(tmp_path / "tiny.onnx", rows)
    det = OnnxDetector(path, input_size=64)
    assert det.class_colours == ["blue", "yellow"]       # read from the export's names metadata
    img = np.zeros((100, 200, 3), np.uint8)               # letterbox: scale 0.32, pad_y 16
    dets = det.detect(img)
    assert len(dets) == 2
    assert dets[0].colour == "blue" and dets[0].bbox == pytest.approx((87.5, 25.0, 112.5, 75.0), abs=1e-3)
    assert dets[1].colour == "yellow" and dets[1].bbox == pytest.approx((31.25, 62.5, 43.75, 87.5), abs=1e-3)
    # through the factory (default input size 640 would not fit this model's fixed 64 input)
    assert make_detector(f"onnx:{path}").name == "onnx"


def test_onnx_errors(tmp_path):
    with pytest.raises(PerceptionInputError, match="not found"):
        make_detector(f"onnx:{tmp_path / 'missing.onnx'}")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(PerceptionInputError) as err:
        OnnxDetector(bad)
    assert "bad.onnx" in err.value.one_line() and "\n" not in err.value.one_line()
    with pytest.raises(PerceptionInputError, match="onnx:MODEL.onnx"):
        make_detector("onnx")
    with pytest.raises(PerceptionInputError, match="unknown detector"):
        make_detector("nosuch:cone.pt")      # ("torch:" is the learned model in torch, registered by the CLI)

"""Training of the learned detector (torch; skipped where torch is not installed).

One tiny epoch end to end on a few images (synthetic frames written as a YOLO folder, so no
shared data is needed), determinism for a seed, the torch path agreeing with OpenCV's DNN on
the shipped model, and safe loading of weights.
"""
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from mission.cli import main  # noqa: E402
from mission.detector_training.synth import make_frame  # noqa: E402
from mission.detector_training.torch_detector import TorchDetector  # noqa: E402
from mission.detector_training.train import HELDOUT_SEED0  # noqa: E402
from perception.detectors.learned import DEFAULT_MODEL, LearnedDetector  # noqa: E402
from perception.errors import PerceptionInputError  # noqa: E402

SHIPPED_PT = DEFAULT_MODEL.with_suffix(".pt")


def yolo_folder(root: Path, n: int = 4, seed0: int = 500) -> Path:
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    for i in range(n):
        f = make_frame(seed0 + i)
        h, w = f.bgr.shape[:2]
        cv2.imwrite(str(root / "images" / f"s{i}.jpg"), f.bgr)
        lines = [f"{c} {(b[0] + b[2]) / 2 / w:.6f} {(b[1] + b[3]) / 2 / h:.6f} {(b[2] - b[0]) / w:.6f} "
                 f"{(b[3] - b[1]) / h:.6f}" for b, c in zip(f.boxes, f.classes)]
        (root / "labels" / f"s{i}.txt").write_text("\n".join(lines))
    return root


def tiny_args(data: Path, out: Path):
    return ["train-detector", "--out", str(out), "--train-data", str(data), "--val-data", str(data / "none"),
            "--epochs", "1", "--samples-per-epoch", "8", "--batch", "4", "--crop", "128",
            "--synth-frames", "2", "--heldout-frames", "2", "--bn-batches", "2", "--no-progress"]


def test_one_tiny_epoch_end_to_end(tmp_path, capsys):
    data = yolo_folder(tmp_path / "data")
    out = tmp_path / "run"
    assert main(tiny_args(data, out)) == 0
    history = json.loads((out / "metrics.json").read_text())
    assert len(history) == 2 and history[0]["epoch"] == 1 and np.isfinite(history[0]["loss"])
    assert history[1]["stage"] == "precise-bn"            # the BatchNorm statistics recomputed
    assert set(history[0]["val"]) == {"rendered"} and "ap50" in history[0]["val"]["rendered"]
    curve = cv2.imread(str(out / "training_curve.png"))
    assert curve is not None and curve.shape[2] == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["onnx_opset"] == 13 and summary["data"]["real_images"] == 4
    assert summary["onnx_agreement"]["max_abs_output"] < 1e-3
    det = LearnedDetector(out / "cone_detector.onnx")       # the export loads in OpenCV
    assert isinstance(det.detect(make_frame(7, kind="oakd").bgr), list)
    # same seed => same weights
    out2 = tmp_path / "run2"
    assert main(tiny_args(data, out2)) == 0
    a = torch.load(out / "cone_detector.pt", weights_only=True)
    b = torch.load(out2 / "cone_detector.pt", weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_missing_training_data_exits_2(tmp_path, capsys):
    assert main(["train-detector", "--out", str(tmp_path / "o"), "--train-data", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nope" in err


@pytest.mark.parametrize("flag, value", [("--box-iou-weight", "-1"), ("--real-fraction", "-0.1"),
                                         ("--real-fraction", "1.5"), ("--width", "3"), ("--width", "129")])
def test_a_bad_training_flag_value_exits_2_naming_the_flag(tmp_path, capsys, flag, value):
    assert main(["train-detector", "--out", str(tmp_path / "o"), flag, value]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and flag in err


def test_a_box_head_of_its_own_trains_exports_and_loads_by_its_weights(tmp_path, capsys):
    from mission.detector_training.model import ConeNet
    data = yolo_folder(tmp_path / "data", n=2)
    out = tmp_path / "run"
    assert main(tiny_args(data, out) + ["--box-head", "8"]) == 0
    state = torch.load(out / "cone_detector.pt", weights_only=True)
    assert state["box.0.0.weight"].shape[0] == 8 and state["head.1.weight"].shape[0] == 6
    net = ConeNet.from_state_dict(state)                     # width and box head read from the weights
    assert (net.width, net.box_head) == (16, 8)
    assert tuple(net(torch.zeros(1, 3, 64, 96)).shape) == (1, 10, 16, 24)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["onnx_agreement"]["max_abs_output"] < 1e-3
    bgr = make_frame(7, kind="oakd").bgr
    a, b = TorchDetector(out / "cone_detector.pt").detect(bgr), LearnedDetector(out / "cone_detector.onnx").detect(bgr)
    assert [d.colour for d in a] == [d.colour for d in b]
    # the shipped weights load as the shared-head network
    shipped = ConeNet.from_state_dict(torch.load(SHIPPED_PT, weights_only=True))
    assert (shipped.width, shipped.box_head) == (16, 0)


def test_finish_from_a_runs_last_epoch_weights_exports_again(tmp_path, capsys):
    data = yolo_folder(tmp_path / "data", n=2)
    out = tmp_path / "run"
    assert main(tiny_args(data, out)) == 0
    weights = tmp_path / "last.pt"
    weights.write_bytes((out / "cone_detector.pt").read_bytes())
    (out / "cone_detector.onnx").unlink()
    assert main(tiny_args(data, out) + ["--finish-from", str(weights)]) == 0
    assert LearnedDetector(out / "cone_detector.onnx").detect(make_frame(7, kind="oakd").bgr) is not None
    history = json.loads((out / "metrics.json").read_text())
    assert [h.get("stage") for h in history].count("precise-bn") == 1   # the old final stage replaced


def test_a_bad_box_head_exits_2_naming_the_flag(tmp_path, capsys):
    assert main(["train-detector", "--out", str(tmp_path / "o"), "--box-head", "-2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--box-head" in err


def test_the_width_flag_sets_the_networks_width(tmp_path, capsys):
    """The saved weights are a width-8 network, read back as such (TorchDetector)."""
    data = yolo_folder(tmp_path / "data", n=2)
    out = tmp_path / "run"
    assert main(tiny_args(data, out) + ["--width", "8"]) == 0
    assert json.loads((out / "summary.json").read_text())["config"]["width"] == 8
    assert TorchDetector(out / "cone_detector.pt").model.net.width == 8


def test_the_real_fraction_flag_reaches_the_training_config(tmp_path, capsys):
    data = yolo_folder(tmp_path / "data", n=2)
    out = tmp_path / "run"
    assert main(tiny_args(data, out) + ["--real-fraction", "0.75"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["real_fraction"] == 0.75


@pytest.mark.parametrize("flip", [False, True])
def test_torch_and_opencv_give_the_same_boxes_on_the_shipped_model(flip):
    """Tolerance: boxes within 0.05 px, scores within 1e-4, colours equal (also with the
    flip test's mirrored second pass)."""
    torch_det, cv_det = TorchDetector(SHIPPED_PT, flip=flip), LearnedDetector(flip=flip)
    n = 0
    for seed in range(HELDOUT_SEED0, HELDOUT_SEED0 + 6):
        bgr = make_frame(seed).bgr
        a, b = torch_det.detect(bgr), cv_det.detect(bgr)
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert x.colour == y.colour
            assert np.allclose(x.bbox, y.bbox, atol=0.05) and abs(x.score - y.score) < 1e-4
            n += 1
    assert n > 0


def test_bad_weights_raise_one_clear_error(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(PerceptionInputError, match="bad.pt"):
        TorchDetector(bad)
    other = tmp_path / "other.pt"
    torch.save({"weight": torch.zeros(3)}, other)
    with pytest.raises(PerceptionInputError, match="other.pt"):
        TorchDetector(other)
    with pytest.raises(PerceptionInputError, match="not found"):
        TorchDetector(tmp_path / "none.pt")


def test_giou_box_loss_is_zero_for_the_true_box_and_grows_as_the_box_drifts():
    from mission.detector_training.train import _giou, _loss
    off = torch.full((1, 2, 1, 1), 0.5)
    size = torch.log(torch.full((1, 2, 1, 1), 4.0))                 # 4 x 4 cells
    assert float(_giou(off, size, off, size)) == pytest.approx(1.0)
    half = _giou(off + torch.tensor([2.0, 0.0]).view(1, 2, 1, 1), size, off, size)
    assert float(half) == pytest.approx(1 / 3)                        # IoU 8 / 24, hull = union
    apart = _giou(off + torch.tensor([8.0, 0.0]).view(1, 2, 1, 1), size, off, size)
    assert float(apart) == pytest.approx(-1 / 3)                      # IoU 0, hull 48, union 32
    # in the loss: only with a weight, and only at the centre cells
    out = torch.zeros(1, 10, 2, 2, requires_grad=True)
    heat = torch.zeros(1, 1, 2, 2)
    heat[0, 0, 0, 0] = 1.0
    reg = torch.zeros(1, 4, 2, 2)
    reg[0, :, 0, 0] = torch.tensor([0.5, 0.5, 1.0, 1.0])
    mask = torch.zeros(1, 2, 2)
    mask[0, 0, 0] = 1.0
    colour = torch.full((1, 2, 2), -1, dtype=torch.long)
    args = (out, heat, torch.ones(1, 1, 2, 2), colour, reg, mask)
    plain, parts = _loss(*args)
    with_iou, parts_iou = _loss(*args, iou_weight=2.0)
    assert parts[4] == 0.0 and parts_iou[:4] == parts[:4]
    # the predicted box (1 x 1 cell at the centre) lies inside the true e x e one
    assert parts_iou[4] == pytest.approx(1.0 - 1.0 / math.e ** 2, rel=1e-4)
    assert float(with_iou - plain) == pytest.approx(2.0 * parts_iou[4], rel=1e-4)
    with_iou.backward()
    assert float(out.grad[0, 8, 0, 0]) < 0.0 and float(out.grad[0, 8, 1, 1]) == 0.0   # grow the box

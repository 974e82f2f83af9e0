"""The ``torch`` detector: the learned cone model run by torch instead of OpenCV's DNN.

Same pre- and post-processing as ``perception.detectors.learned`` (its ``prepare``,
``decode`` and, with ``flip``, ``merge_flipped``), so the two give the same boxes: the tests
hold them to 0.05 px and 1e-4 in score. Weights are a state_dict file (``cone_detector.pt``) loaded with
``torch.load(..., weights_only=True)``: no pickled code runs. For training machines and
checks; the robot runs the ONNX export (``learned``) without torch.
"""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import numpy as np

from perception.detection import Detection
from perception.detectors.learned import NMS_CONF, NMS_IOU
from perception.errors import PerceptionInputError


class TorchDetector:
    """``detect(bgr) -> list[Detection]`` through torch; ``weights``: a ConeNet state_dict file
    (the network's width and box head are read from it); ``flip`` as in LearnedDetector."""

    name = "torch"

    def __init__(self, weights: str | Path, conf: float = NMS_CONF, iou: float = NMS_IOU, max_side: int = 1024,
                 threads: Optional[int] = None, flip: bool = False):
        try:
            import torch
        except ImportError:
            raise PerceptionInputError('the torch detector needs torch: pip install ".[train]"',
                                       field="detector") from None
        from mission.detector_training.model import ConeNet, ExportModel
        path = Path(weights)
        if not path.is_file():
            raise PerceptionInputError("weights file not found", file=str(path), field="detector")
        try:
            state = torch.load(str(path), map_location="cpu", weights_only=True)
            net = ConeNet.from_state_dict(state)
        except Exception as err:  # noqa: BLE001 - any unreadable or mismatched file: one line
            msg = (str(err).strip().splitlines() or ["unreadable"])[0]
            raise PerceptionInputError(f"cannot load cone model weights ({msg[:160]})", file=str(path),
                                       field="detector") from None
        if threads:
            torch.set_num_threads(int(threads))
        self.model = ExportModel(net).eval()
        self.path, self.conf, self.iou, self.max_side = path, float(conf), float(iou), int(max_side)
        self.flip = bool(flip)

    def forward(self, bgr: np.ndarray):
        import torch

        from perception.detectors.learned import flipped, merge_flipped, prepare
        blob, pad = prepare(bgr, self.max_side)
        with torch.no_grad():
            out = self.model(torch.from_numpy(blob)).numpy()
            if self.flip:
                out = merge_flipped(out, self.model(torch.from_numpy(flipped(blob))).numpy())
        return out, pad

    def detect(self, bgr: np.ndarray) -> List[Detection]:
        from perception.detectors.learned import decode
        if bgr is None or bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.size == 0:
            raise ValueError("TorchDetector.detect needs a BGR image of shape (H, W, 3)")
        out, pad = self.forward(bgr)
        return decode(out, pad, self.conf, self.iou)


def _factory(arg: Optional[str]):
    if not arg:
        raise PerceptionInputError("expected torch:WEIGHTS.pt", field="detector")
    return TorchDetector(arg)


def register() -> None:
    """Make ``make_detector("torch:WEIGHTS.pt")`` build a TorchDetector."""
    from perception.detectors import register_backend
    register_backend("torch", _factory)


__all__ = ["TorchDetector", "register"]

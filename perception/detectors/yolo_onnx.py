"""The ``onnx`` detector: a YOLOv8-format ONNX model run with OpenCV's DNN module.

What ``yolo export format=onnx`` writes: input (1, 3, S, S) RGB in [0, 1], output
(1, 4 + nc, N) with rows cx, cy, w, h (input pixels) then nc class scores. Pre-processing is
the usual letterbox (keep aspect ratio, pad with grey 114 to S x S, centred); decoding keeps
boxes whose best class score is at least ``conf`` (the seed's 0.5), runs ``cv2.dnn.NMSBoxes``
(class-agnostic by default: a cone has one colour) and maps the boxes back to the original
image's pixels. ``class_colours`` maps class ids to colour names ("unknown" for a plain
"cone" class, which the pipeline's colour classifier then fills in). No ultralytics needed.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from perception.detection import DETECTION_COLOURS, UNKNOWN, Detection
from perception.errors import PerceptionInputError


@dataclass(frozen=True)
class Letterbox:
    """How an image was fitted into the square network input: scale r, then padding (px)."""

    scale: float
    pad_x: int
    pad_y: int
    width: int      # original image size
    height: int


def letterbox(bgr: np.ndarray, size: int, pad_value: int = 114) -> Tuple[np.ndarray, Letterbox]:
    """Resize keeping the aspect ratio and pad to ``size`` x ``size`` (centred)."""
    h, w = bgr.shape[:2]
    r = min(size / h, size / w)
    nw, nh = int(round(w * r)), int(round(h * r))
    resized = cv2.resize(bgr, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (w, h) else bgr
    dw, dh = (size - nw) / 2.0, (size - nh) / 2.0
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    out = cv2.copyMakeBorder(resized, top, size - nh - top, left, size - nw - left,
                             cv2.BORDER_CONSTANT, value=(pad_value,) * 3)
    return out, Letterbox(r, left, top, w, h)


def decode_yolov8(output: np.ndarray, lb: Letterbox, conf: float = 0.5, iou: float = 0.45,
                  class_colours: Optional[Sequence[str]] = None, agnostic: bool = True,
                  max_detections: int = 300, num_classes: Optional[int] = None) -> List[Detection]:
    """YOLOv8 raw output (1, 4+nc, N) -> detections in original pixels.

    The transposed layout (1, N, 4+nc) is recognised when the number of classes is known
    (``num_classes`` or ``len(class_colours)``) or when the first axis is too short for it.
    """
    out = np.asarray(output, dtype=np.float32)
    if out.ndim == 3:
        out = out[0]
    if out.ndim != 2:
        raise ValueError(f"YOLOv8 output must be (1, 4+nc, N), got shape {np.shape(output)}")
    nc = num_classes if num_classes is not None else (len(class_colours) if class_colours is not None else None)
    if out.shape[0] < 5 or (nc is not None and out.shape[0] != 4 + nc and out.shape[1] == 4 + nc):
        out = out.T                        # (N, 4+nc) layout
    if out.shape[0] < 5:
        raise ValueError(f"YOLOv8 output needs at least 5 rows (4 box + 1 class), got {out.shape[0]}")
    scores_all = out[4:]
    cls = np.argmax(scores_all, axis=0)
    scores = scores_all[cls, np.arange(out.shape[1])]
    keep = scores >= conf
    if not np.any(keep):
        return []
    cx, cy, bw, bh = out[0, keep], out[1, keep], out[2, keep], out[3, keep]
    scores, cls = scores[keep], cls[keep]
    x1 = (cx - bw / 2 - lb.pad_x) / lb.scale
    y1 = (cy - bh / 2 - lb.pad_y) / lb.scale
    x2 = (cx + bw / 2 - lb.pad_x) / lb.scale
    y2 = (cy + bh / 2 - lb.pad_y) / lb.scale
    x1, x2 = np.clip(x1, 0, lb.width), np.clip(x2, 0, lb.width)
    y1, y2 = np.clip(y1, 0, lb.height), np.clip(y2, 0, lb.height)
    rects = [[float(a), float(b), float(c - a), float(d - b)] for a, b, c, d in zip(x1, y1, x2, y2)]
    if agnostic or not hasattr(cv2.dnn, "NMSBoxesBatched"):
        idx = cv2.dnn.NMSBoxes(rects, scores.tolist(), conf, iou)
    else:
        idx = cv2.dnn.NMSBoxesBatched(rects, scores.tolist(), cls.astype(np.int32).tolist(), conf, iou)
    idx = np.asarray(idx, dtype=int).reshape(-1)
    idx = sorted(idx.tolist(), key=lambda i: -float(scores[i]))[:max_detections]
    dets = []
    for i in idx:
        c = int(cls[i])
        colour = class_colours[c] if class_colours is not None and c < len(class_colours) else UNKNOWN
        dets.append(Detection((float(x1[i]), float(y1[i]), float(x2[i]), float(y2[i])), colour, float(scores[i])))
    return dets


def colours_from_names(names: Sequence[str]) -> List[str]:
    """Class names -> colour names: a name containing a colour word gets it, else "unknown"."""
    out = []
    for name in names:
        low = str(name).lower()
        hit = [c for c in DETECTION_COLOURS if c != UNKNOWN and c in low]
        out.append(hit[0] if hit else UNKNOWN)
    return out


def read_class_names(path: str | Path) -> Optional[List[str]]:
    """The ``names`` metadata an ultralytics export stores, read with the ``onnx`` package if
    installed; None when it is absent or unreadable."""
    try:
        import onnx  # optional dependency
    except ImportError:
        return None
    try:
        model = onnx.load(str(path), load_external_data=False)
        meta = {p.key: p.value for p in model.metadata_props}
        if "names" not in meta:
            return None
        names = ast.literal_eval(meta["names"])
        if isinstance(names, dict):
            return [str(names[k]) for k in sorted(names)]
        return [str(n) for n in names]
    except Exception:       # metadata is a nicety: never fail the detector on it
        return None


class OnnxDetector:
    """YOLOv8 ONNX through ``cv2.dnn``. ``detect(bgr) -> list[Detection]``."""

    name = "onnx"

    def __init__(self, model_path: str | Path, input_size: int = 640, conf: float = 0.5,
                 iou: float = 0.45, class_colours: Optional[Sequence[str]] = None,
                 agnostic_nms: bool = True):
        path = Path(model_path)
        if not path.is_file():
            raise PerceptionInputError("model file not found", file=str(path), field="detector")
        try:
            self.net = cv2.dnn.readNetFromONNX(str(path))
        except cv2.error as err:
            msg = str(err).strip().splitlines()[-1] if str(err).strip() else "unreadable"
            raise PerceptionInputError(f"cannot load ONNX model ({msg})", file=str(path), field="detector") from None
        self.path = path
        self.input_size = int(input_size)
        self.conf, self.iou, self.agnostic = float(conf), float(iou), bool(agnostic_nms)
        if class_colours is None:
            names = read_class_names(path)
            class_colours = colours_from_names(names) if names else None
        self.class_colours = list(class_colours) if class_colours is not None else None

    def forward(self, bgr: np.ndarray) -> Tuple[np.ndarray, Letterbox]:
        """Raw network output and the letterbox used."""
        img, lb = letterbox(bgr, self.input_size)
        blob = cv2.dnn.blobFromImage(img, 1.0 / 255.0, (self.input_size, self.input_size),
                                     swapRB=True, crop=False)
        self.net.setInput(blob)
        return self.net.forward(), lb

    def detect(self, bgr: np.ndarray) -> List[Detection]:
        if bgr is None or bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.size == 0:
            raise ValueError("OnnxDetector.detect needs a BGR image of shape (H, W, 3)")
        out, lb = self.forward(bgr)
        return decode_yolov8(out, lb, self.conf, self.iou, self.class_colours, self.agnostic)

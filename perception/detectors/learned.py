"""The ``learned`` detector: the project's own trained cone model, run by OpenCV's DNN module.

The model (trained by ``cone-mission train-detector``, see perception/models/MODEL_CARD.md)
is a CenterNet-style detector ("Objects as Points", Zhou, Wang and Kraehenbuehl 2019): a
fully convolutional network whose output, at stride 4 of its input, holds per cell

    channel 0      cone-centre heatmap (sigmoid, 0..1)
    channels 1-5   colour probabilities (softmax) red, orange, yellow, blue, green
    channels 6-7   sub-cell offset of the centre (sigmoid, cells)
    channels 8-9   log of the box width and height (in cells)

Input: RGB in [0, 1], NCHW, any size that is a multiple of 32 (the image is padded on the
right and bottom with grey; images whose longer side exceeds ``max_side`` are scaled down
first; the robot's 400 x 400 preview runs at 416 x 416, native resolution). Decoding: local
maxima of the heatmap (3 x 3) at least ``conf``, boxes from offset and size, then
``cv2.dnn.NMSBoxes`` and the removal of boxes lying mostly inside a better one of the same
colour, on its axis. Optionally (``flip``) the outputs for the image and its mirror image are
averaged. No torch needed; :func:`decode` and :func:`merge_flipped` are shared with the torch path.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Tuple

import cv2
import numpy as np

from perception.detection import Detection
from perception.errors import PerceptionInputError

MODEL_DIR = Path(__file__).resolve().parents[1] / "models"
DEFAULT_MODEL = MODEL_DIR / "cone_detector.onnx"
COLOURS = ("red", "orange", "yellow", "blue", "green")
STRIDE = 4
MULTIPLE = 32
OUT_CHANNELS = 10
PAD_VALUE = 114
NMS_CONF = 0.3    # the operating score: the lowest heat a cell proposes a box at
NMS_IOU = 0.4     # chosen with dense proposals on synthetic tuning frames (model card)
NMS_IOU_OTHER = 0.5  # between boxes of different colours (two cones, one behind the other); tuning frames


@dataclass(frozen=True)
class Padding:
    """How an image became the network input: scaled by ``scale``, padded right/bottom."""

    scale: float
    width: int      # original size (px)
    height: int
    in_width: int   # network input size (px)
    in_height: int


def prepare(bgr: np.ndarray, max_side: int = 1024) -> Tuple[np.ndarray, Padding]:
    """BGR uint8 image -> NCHW float32 RGB blob in [0, 1] (padded to a multiple of 32)."""
    h, w = bgr.shape[:2]
    scale = min(1.0, float(max_side) / max(h, w))
    img = bgr
    if scale < 1.0:
        img = cv2.resize(bgr, (max(1, int(round(w * scale))), max(1, int(round(h * scale)))),
                         interpolation=cv2.INTER_AREA)
    ih, iw = img.shape[:2]
    ph, pw = -(-ih // MULTIPLE) * MULTIPLE, -(-iw // MULTIPLE) * MULTIPLE
    if (ph, pw) != (ih, iw):
        img = cv2.copyMakeBorder(img, 0, ph - ih, 0, pw - iw, cv2.BORDER_CONSTANT, value=(PAD_VALUE,) * 3)
    blob = cv2.dnn.blobFromImage(img, 1.0 / 255.0, (pw, ph), swapRB=True, crop=False)
    return blob, Padding(scale, w, h, pw, ph)


def _drop_contained(order: List[int], x1, y1, x2, y2, cls, share: float, centred: float) -> List[int]:
    """Greedy, best first: drop a box whose area lies at least ``share`` inside a kept box of
    the same colour class ``cls`` and whose horizontal centre is within ``centred`` of that
    box's width from the kept box's centre: a cone's top or bottom found as a cone of its own
    lies on the cone's axis, and NMS's IoU misses it. Kept: a box of another colour inside
    (a cone partly hidden behind a nearer one) and an off-axis box of the same colour (a
    farther cone of that colour seen beside the nearer cone's narrow top)."""
    kept: List[int] = []
    for i in order:
        a = max((x2[i] - x1[i]) * (y2[i] - y1[i]), 1e-9)
        inside = False
        for j in kept:
            if cls[i] != cls[j]:
                continue
            if abs((x1[i] + x2[i]) - (x1[j] + x2[j])) > 2.0 * centred * (x2[j] - x1[j]):
                continue
            iw = min(x2[i], x2[j]) - max(x1[i], x1[j])
            ih = min(y2[i], y2[j]) - max(y1[i], y1[j])
            if iw > 0 and ih > 0 and iw * ih >= share * a:
                inside = True
                break
        if not inside:
            kept.append(i)
    return kept


def merge_flipped(out: np.ndarray, out_flipped: np.ndarray) -> np.ndarray:
    """Flip test (CenterNet's test-time augmentation): the mean of the output for an input and
    the output for that input mirrored left-right (``out_flipped``, as the network gave it).

    The padded input's width is a multiple of the stride, so cell ``j`` of one is cell
    ``W/4 - 1 - j`` of the other; a centre at sub-cell offset ``ox`` there is at ``1 - ox`` here.
    Heat, colour probabilities, offsets and log sizes are averaged cell by cell."""
    a = np.asarray(out, dtype=np.float32)
    b = np.array(np.asarray(out_flipped, dtype=np.float32)[..., ::-1])
    if a.shape != b.shape or a.ndim != 4 or a.shape[1] != OUT_CHANNELS:
        raise ValueError(f"expected two outputs (1, {OUT_CHANNELS}, H, W), got {a.shape} and {b.shape}")
    b[:, 6] = 1.0 - b[:, 6]
    return 0.5 * (a + b)


def flipped(blob: np.ndarray) -> np.ndarray:
    """The NCHW input blob mirrored left-right (padding and all)."""
    return np.ascontiguousarray(blob[..., ::-1])


def decode(out: np.ndarray, pad: Padding, conf: float = NMS_CONF, iou: float = NMS_IOU,
           max_detections: int = 100, contained: float = 0.7, centred: float = 0.1,
           candidates: int = 2000, peaks_only: bool = False,
           iou_other: float = NMS_IOU_OTHER) -> List[Detection]:
    """Network output (1, 10, H/4, W/4) -> detections in the original image's pixels.

    Every cell whose heat is >= ``conf`` proposes its box (the ``candidates`` best), as dense
    one-stage detectors decode (YOLO, FCOS), not only the heatmap's 3x3 local maxima as
    CenterNet does: where two cones overlap in the image their centres can lie a cell apart,
    and a local maximum keeps only one (``peaks_only``: those alone, for comparison). NMS at
    ``iou`` between boxes of one colour removes a cone's other cells, and at ``iou_other``
    between boxes of different colours (looser: a cone partly hidden behind one of another
    colour overlaps it more than a cone's own cells do); ``iou_other <= iou`` gives one
    colour-blind NMS at ``iou``, the earlier decoding (:func:`_nms`). Then a box lying ``contained`` (share of its
    area) inside a better one of the same colour, its centre within ``centred`` of that box's
    width from the better one's axis, is dropped."""
    o = np.asarray(out, dtype=np.float32)
    if o.ndim == 4:
        o = o[0]
    if o.ndim != 3 or o.shape[0] != OUT_CHANNELS:
        raise ValueError(f"expected output (1, {OUT_CHANNELS}, H, W), got {np.shape(out)}")
    heat = o[0]
    proposes = heat >= conf
    if peaks_only:
        proposes &= heat >= cv2.dilate(heat, np.ones((3, 3), np.uint8))
    ys, xs = np.nonzero(proposes)
    if ys.size == 0:
        return []
    scores = heat[ys, xs]
    order = np.argsort(-scores, kind="stable")[: max(int(candidates), 1)]
    ys, xs, scores = ys[order], xs[order], scores[order]
    cx = (xs + o[6, ys, xs]) * STRIDE
    cy = (ys + o[7, ys, xs]) * STRIDE
    bw = np.exp(np.clip(o[8, ys, xs], -4.0, 6.0)) * STRIDE
    bh = np.exp(np.clip(o[9, ys, xs], -4.0, 6.0)) * STRIDE
    s = 1.0 / pad.scale
    x1 = np.clip((cx - bw / 2) * s, 0, pad.width)
    x2 = np.clip((cx + bw / 2) * s, 0, pad.width)
    y1 = np.clip((cy - bh / 2) * s, 0, pad.height)
    y2 = np.clip((cy + bh / 2) * s, 0, pad.height)
    cls = np.argmax(o[1:6, ys, xs], axis=0)
    rects = np.stack([x1, y1, x2 - x1, y2 - y1], axis=1).astype(float).tolist()
    keep = _nms(rects, scores.astype(float).tolist(), cls, float(conf), float(iou), float(iou_other))
    keep = sorted(keep.tolist(), key=lambda i: (-float(scores[i]), i))
    keep = _drop_contained(keep, x1, y1, x2, y2, cls, contained, centred)[:max_detections]
    return [Detection((float(x1[i]), float(y1[i]), float(x2[i]), float(y2[i])), COLOURS[int(cls[i])],
                      float(scores[i])) for i in keep if x2[i] > x1[i] and y2[i] > y1[i]]


def _nms(rects: list, scores: list, cls: np.ndarray, conf: float, iou: float, iou_other: float) -> np.ndarray:
    """Greedy NMS over ``rects`` (x, y, w, h), best score first: a box is dropped when its IoU
    with a kept box exceeds ``iou`` (same colour) or ``iou_other`` (another colour). With
    ``iou_other <= iou`` one colour-blind pass, OpenCV's ``NMSBoxes`` at ``iou``. OpenCV has
    per-class NMS (``NMSBoxesBatched``) but not a pass with both thresholds at once; run one
    after the other they drop a box whose suppressor is itself dropped (worse on the tuning
    frames)."""
    if iou_other <= iou:
        return np.asarray(cv2.dnn.NMSBoxes(rects, scores, conf, iou), dtype=int).reshape(-1)
    r = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64)
    order = np.argsort(-s, kind="stable")
    order = order[s[order] >= conf]
    x1, y1 = r[order, 0], r[order, 1]
    x2, y2 = x1 + r[order, 2], y1 + r[order, 3]
    area = r[order, 2] * r[order, 3]
    c = np.asarray(cls)[order]
    dropped = np.zeros(order.size, dtype=bool)
    keep = []
    for i in range(order.size):
        if dropped[i]:
            continue
        keep.append(order[i])
        rest = slice(i + 1, order.size)
        iw = np.clip(np.minimum(x2[i], x2[rest]) - np.maximum(x1[i], x1[rest]), 0.0, None)
        ih = np.clip(np.minimum(y2[i], y2[rest]) - np.maximum(y1[i], y1[rest]), 0.0, None)
        inter = iw * ih
        union = area[i] + area[rest] - inter
        overlap = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0.0)
        dropped[rest] |= overlap > np.where(c[rest] == c[i], iou, iou_other)
    return np.asarray(keep, dtype=int)


class LearnedDetector:
    """The shipped (or a given) cone model through ``cv2.dnn``. ``detect(bgr) -> list[Detection]``.

    ``conf``: the lowest heat a cell proposes a box at (0.3, chosen on the training data's
    synthetic hold-out, see the model card); ``iou``: NMS within a colour (0.4, chosen on the
    tuning frames; between colours :data:`NMS_IOU_OTHER`, 0.5);
    ``max_side``: longer image side above which images are scaled down; ``flip``: also run
    the mirrored image and average the outputs (:func:`merge_flipped`; twice the time; spec
    ``learned-flip``).
    A missing, corrupt or wrongly shaped model raises PerceptionInputError naming the file.
    """

    name = "learned"

    def __init__(self, model_path: Optional[str | Path] = None, conf: float = NMS_CONF, iou: float = NMS_IOU,
                 max_side: int = 1024, flip: bool = False):
        path = Path(model_path) if model_path else DEFAULT_MODEL
        if not path.is_file():
            raise PerceptionInputError("model file not found", file=str(path), field="detector")
        try:
            net = cv2.dnn.readNetFromONNX(str(path))
            probe = np.zeros((1, 3, MULTIPLE, MULTIPLE), np.float32)
            net.setInput(probe)
            shape = tuple(net.forward().shape)
        except (cv2.error, SystemError, ValueError) as err:
            text = str(err).strip()
            msg = text.splitlines()[-1].strip() if text else "unreadable"
            raise PerceptionInputError(f"cannot load the ONNX cone model ({msg[:160]})", file=str(path),
                                       field="detector") from None
        if shape != (1, OUT_CHANNELS, MULTIPLE // STRIDE, MULTIPLE // STRIDE):
            raise PerceptionInputError(f"not a cone model of this project: output {shape} for a 32 x 32 input, "
                                       f"expected (1, {OUT_CHANNELS}, 8, 8)", file=str(path), field="detector")
        self.net, self.path = net, path
        self.conf, self.iou, self.max_side = float(conf), float(iou), int(max_side)
        self.flip = bool(flip)
        if self.flip:
            self.name = "learned-flip"

    def forward(self, bgr: np.ndarray) -> Tuple[np.ndarray, Padding]:
        """Network output (1, 10, H/4, W/4) (with ``flip``, merged with the mirrored image's)
        and the padding used."""
        blob, pad = prepare(bgr, self.max_side)
        self.net.setInput(blob)
        out = self.net.forward()
        if self.flip:
            out = out.copy()          # OpenCV reuses its output buffer on the next forward
            self.net.setInput(flipped(blob))
            out = merge_flipped(out, self.net.forward())
        return out, pad

    def detect(self, bgr: np.ndarray) -> List[Detection]:
        if bgr is None or bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.size == 0:
            raise ValueError("LearnedDetector.detect needs a BGR image of shape (H, W, 3)")
        out, pad = self.forward(bgr)
        return decode(out, pad, self.conf, self.iou)


__all__ = ["LearnedDetector", "decode", "prepare", "merge_flipped", "flipped", "Padding", "DEFAULT_MODEL", "COLOURS", "STRIDE"]

"""Training samples: the real YOLO-labelled photos and synthetic frames, augmented, with
CenterNet targets. numpy/OpenCV only (no torch), deterministic for a seed.

A *source image* is an :class:`Item` (BGR uint8, boxes (N, 4) px, classes (N,) colour ids
0-4 or -1 = colour unknown, ignore boxes (M, 4)). :func:`augment` turns one into a square
crop of ``size`` px: a random scale (and horizontal squash, as the OAK-D's squashed
preview), a crop that usually holds a cone, HSV jitter within the colour classes (hue +-2,
saturation and value scaled), a horizontal flip, blur. Boxes cut to under 40 % of their area, or under
4 px tall, become ignore regions. :func:`targets` builds the stride-4 maps: the heatmap
(elliptical Gaussians, sigma = box size / 6 per axis, after TTFNet), the loss weight (0 in
ignore regions), the colour id per cell near a centre (-1 elsewhere), offset and log size at
the centre cells, and their mask.

The real cones of ``cones-train`` are amber on camera (median hue about 34 deg, OpenCV 17:
between orange and yellow) but labelled yellow; :func:`load_yolo_folder` can shift their hue
into the yellow band (``hue_shift``), so that the model does not learn amber as yellow and
confuse orange with yellow (a side-flipping swap). Since they are the only real cones, some
are repainted into the other four classes (:func:`recolour_cones`, ``recolour``): real cone
shapes and textures on real backgrounds in every colour.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

STRIDE = 4


@dataclass
class Item:
    bgr: np.ndarray
    boxes: np.ndarray
    classes: np.ndarray
    ignore: np.ndarray
    hue_shift: Tuple[float, float] = (0.0, 0.0)   # range of the hue shift applied (OpenCV units)
    scale: Tuple[float, float] = (0.6, 1.5)        # range of the random scale (log-uniform)
    name: str = ""
    recolour: float = 0.0                          # chance that each yellow cone is repainted


#: hue bands (OpenCV 0-179) of the colour classes and a value factor range for repainting
#: a yellow cone into another class (blue, red and green cones are darker than yellow ones)
RECOLOUR = {0: ((-7.0, 4.0), (0.7, 0.95)), 1: ((7.0, 17.0), (0.85, 1.0)), 3: ((100.0, 122.0), (0.55, 0.9)),
            4: ((45.0, 75.0), (0.6, 0.9))}


def recolour_cones(rng, bgr: np.ndarray, boxes: np.ndarray, classes: np.ndarray, chance: float):
    """Repaint some yellow cones (class 2) as another colour class: in each chosen box the
    saturated yellow-amber pixels (hue 12-40, S >= 70, V >= 50) get a hue of the new class
    and their value scaled; the class id follows. Returns (bgr, classes)."""
    if chance <= 0 or boxes.shape[0] == 0:
        return bgr, classes
    classes = classes.copy()
    hsv = None
    H, W = bgr.shape[:2]
    for k, (b, c) in enumerate(zip(boxes, classes)):
        if c != 2 or rng.random() >= chance:
            continue
        target = int(rng.choice([0, 1, 3, 4]))
        (h_lo, h_hi), (v_lo, v_hi) = RECOLOUR[target]
        x0, y0 = max(int(b[0]), 0), max(int(b[1]), 0)
        x1, y1 = min(int(np.ceil(b[2])), W), min(int(np.ceil(b[3])), H)
        if x1 <= x0 or y1 <= y0:
            continue
        if hsv is None:
            hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        roi = hsv[y0:y1, x0:x1]
        m = (roi[..., 0] >= 12) & (roi[..., 0] <= 40) & (roi[..., 1] >= 70) & (roi[..., 2] >= 50)
        if m.sum() < 10:
            continue
        roi[..., 0][m] = int(round(rng.uniform(h_lo, h_hi))) % 180
        v = roi[..., 2][m].astype(np.float32) * rng.uniform(v_lo, v_hi)
        roi[..., 2][m] = np.clip(v, 0, 255).astype(np.uint8)
        classes[k] = target
    if hsv is None:
        return bgr, classes
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR), classes


def read_yolo(image: Path, label: Path, class_map: Optional[dict] = None):
    """(bgr, boxes (N, 4) px, classes (N,)) of one YOLO-labelled image; class 5 -> -1."""
    bgr = cv2.imread(str(image), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"{image}: cannot read image")
    h, w = bgr.shape[:2]
    boxes, classes = [], []
    if label.is_file():
        for line in label.read_text().splitlines():
            parts = line.split()
            if len(parts) != 5:
                continue
            c = int(parts[0])
            cx, cy, bw, bh = (float(v) for v in parts[1:])
            boxes.append(((cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h))
            classes.append(c if 0 <= c <= 4 else -1)
    return (bgr, np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(classes, np.int64))


def load_yolo_folder(folder: Path, hue_shift=(0.0, 0.0), scale=(0.25, 1.3), limit: int = 0,
                     recolour: float = 0.0) -> List[Item]:
    """Every ``images/*.jpg`` of a YOLO folder (sorted by name) as Items."""
    images = sorted((Path(folder) / "images").glob("*.jpg"))
    if limit:
        images = images[:limit]
    out = []
    for p in images:
        bgr, boxes, classes = read_yolo(p, Path(folder) / "labels" / (p.stem + ".txt"))
        out.append(Item(bgr, boxes, classes, np.zeros((0, 4), np.float32), tuple(hue_shift), tuple(scale), p.stem,
                        recolour))
    return out


def _hsv_jitter(rng, bgr: np.ndarray, hue_shift: float) -> np.ndarray:
    """Hue shifted (OpenCV units, +-2 random), saturation and value scaled: uint8 LUTs."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    dh = hue_shift + rng.uniform(-2.0, 2.0)
    lut_h = np.mod(np.round(np.arange(256) + dh), 180).astype(np.uint8)
    lut_s = np.clip(np.round(np.arange(256) * rng.uniform(0.7, 1.3)), 0, 255).astype(np.uint8)
    lut_v = np.clip(np.round(np.arange(256) * rng.uniform(0.6, 1.4)), 0, 255).astype(np.uint8)
    h, s, v = cv2.split(hsv)
    hsv = cv2.merge([cv2.LUT(h, lut_h), cv2.LUT(s, lut_s), cv2.LUT(v, lut_v)])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


def augment(rng: np.random.Generator, item: Item, size: int = 256):
    """A (size, size, 3) BGR crop and its boxes, classes and ignore boxes (px)."""
    lo, hi = item.scale
    s = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    sx = s * (rng.uniform(0.7, 1.1) if rng.random() < 0.5 else 1.0)
    sy = s
    h, w = item.bgr.shape[:2]
    src, ax, ay = item.bgr, sx, sy
    if s < 0.7:       # downscale first with the area filter: no aliasing of small cones
        src = cv2.resize(item.bgr, (max(1, int(round(w * sx))), max(1, int(round(h * sy)))),
                         interpolation=cv2.INTER_AREA)
        sx, sy = src.shape[1] / w, src.shape[0] / h
        ax = ay = 1.0
    nw, nh = w * sx, h * sy
    k = np.array([sx, sy, sx, sy], np.float32)
    boxes, ignore = item.boxes * k, item.ignore * k
    # the crop window in scaled pixels, usually around a cone
    if boxes.shape[0] and rng.random() < 0.8:
        b = boxes[int(rng.integers(0, boxes.shape[0]))]
        cx, cy = (b[0] + b[2]) / 2 + rng.uniform(-0.4, 0.4) * size, (b[1] + b[3]) / 2 + rng.uniform(-0.4, 0.4) * size
        x0, y0 = cx - size / 2, cy - size / 2
    else:
        x0 = rng.uniform(min(0, nw - size), max(0, nw - size))
        y0 = rng.uniform(min(0, nh - size), max(0, nh - size))
    x0 = float(np.clip(round(x0), min(0, nw - size), max(0, nw - size)))
    y0 = float(np.clip(round(y0), min(0, nh - size), max(0, nh - size)))
    fill = int(rng.integers(0, 256))
    M = np.array([[ax, 0, -x0], [0, ay, -y0]], np.float64)
    canvas = cv2.warpAffine(src, M, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=(fill, fill, fill))
    hue = rng.uniform(*item.hue_shift) if item.hue_shift[1] > item.hue_shift[0] else item.hue_shift[0]
    canvas = _hsv_jitter(rng, canvas, hue)
    off = np.array([x0, y0, x0, y0], np.float32)
    boxes, ignore = boxes - off, ignore - off
    canvas, classes = recolour_cones(rng, canvas, boxes, item.classes, item.recolour)
    if rng.random() < 0.5:
        canvas = canvas[:, ::-1].copy()
        boxes = np.stack([size - boxes[:, 2], boxes[:, 1], size - boxes[:, 0], boxes[:, 3]], axis=1) if boxes.size else boxes
        ignore = np.stack([size - ignore[:, 2], ignore[:, 1], size - ignore[:, 0], ignore[:, 3]], axis=1) if ignore.size else ignore
    r = rng.random()
    if r < 0.15:
        canvas = cv2.GaussianBlur(canvas, (0, 0), rng.uniform(0.5, 1.5))
    elif r < 0.25:
        noise = rng.normal(0, rng.uniform(2, 8), (size, size, 1)).astype(np.float32)
        canvas = cv2.add(canvas.astype(np.float32), np.repeat(noise, 3, axis=2))
        canvas = np.clip(canvas, 0, 255).astype(np.uint8)
    # clip boxes; mostly-cut or tiny ones become ignore regions
    keep_b, keep_c, ign = [], [], [b for b in np.clip(ignore, 0, size)] if ignore.size else []
    for b, c in zip(boxes, classes):
        a0 = max((b[2] - b[0]) * (b[3] - b[1]), 1e-6)
        cb = np.clip(b, 0, size)
        a1 = max(cb[2] - cb[0], 0) * max(cb[3] - cb[1], 0)
        if a1 <= 0:
            continue
        if a1 / a0 < 0.4 or cb[3] - cb[1] < 4 or cb[2] - cb[0] < 2:
            ign.append(cb)
        else:
            keep_b.append(cb)
            keep_c.append(c)
    ign = [b for b in ign if b[2] > b[0] and b[3] > b[1]]
    return (canvas, np.asarray(keep_b, np.float32).reshape(-1, 4), np.asarray(keep_c, np.int64),
            np.asarray(ign, np.float32).reshape(-1, 4))


def targets(boxes: np.ndarray, classes: np.ndarray, ignore: np.ndarray, size: int):
    """Stride-4 training maps for one crop: heat (1, S, S), weight (1, S, S), colour (S, S)
    int64 (-1 = none), reg (4, S, S) = offset x, y, log w, log h (cells), reg_mask (S, S)."""
    S = size // STRIDE
    heat = np.zeros((S, S), np.float32)
    weight = np.ones((S, S), np.float32)
    colour = np.full((S, S), -1, np.int64)
    best = np.zeros((S, S), np.float32)
    reg = np.zeros((4, S, S), np.float32)
    reg_mask = np.zeros((S, S), np.float32)
    for b in ignore:
        x0, y0 = int(math.floor(b[0] / STRIDE)), int(math.floor(b[1] / STRIDE))
        x1, y1 = int(math.ceil(b[2] / STRIDE)), int(math.ceil(b[3] / STRIDE))
        weight[max(y0, 0):max(y1, 0), max(x0, 0):max(x1, 0)] = 0.0
    ys, xs = np.mgrid[0:S, 0:S].astype(np.float32)
    for b, c in sorted(zip(boxes, classes), key=lambda t: -(t[0][2] - t[0][0]) * (t[0][3] - t[0][1])):
        cx, cy = (b[0] + b[2]) / 2 / STRIDE, (b[1] + b[3]) / 2 / STRIDE
        w, h = (b[2] - b[0]) / STRIDE, (b[3] - b[1]) / STRIDE
        ix, iy = min(int(cx), S - 1), min(int(cy), S - 1)
        sgx, sgy = max(w / 6.0, 0.5), max(h / 6.0, 0.5)
        rx, ry = int(3 * sgx) + 1, int(3 * sgy) + 1
        ya, yb, xa, xb = max(iy - ry, 0), min(iy + ry + 1, S), max(ix - rx, 0), min(ix + rx + 1, S)
        g = np.exp(-((xs[ya:yb, xa:xb] - ix) ** 2) / (2 * sgx ** 2) - ((ys[ya:yb, xa:xb] - iy) ** 2) / (2 * sgy ** 2))
        heat[ya:yb, xa:xb] = np.maximum(heat[ya:yb, xa:xb], g)
        weight[ya:yb, xa:xb] = 1.0
        if c >= 0:
            sel = (g > 0.3) & (g > best[ya:yb, xa:xb])
            colour[ya:yb, xa:xb][sel] = c
            best[ya:yb, xa:xb][sel] = g[sel]
        heat[iy, ix] = 1.0
        reg[:, iy, ix] = (cx - ix, cy - iy, math.log(max(w, 0.25)), math.log(max(h, 0.25)))
        reg_mask[iy, ix] = 1.0
    return heat[None], weight[None], colour, reg, reg_mask


__all__ = ["Item", "read_yolo", "load_yolo_folder", "augment", "targets", "STRIDE"]

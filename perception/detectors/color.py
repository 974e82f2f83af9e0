"""The ``color`` detector (the default): traffic cones by HSV segmentation and shape tests.

No model file. Per colour family (red+orange, yellow, green, blue): an HSV threshold mask,
a morphological close, connected components; parts of one cone split by its white (or
black) band are merged when they are stacked, horizontally aligned and the upper one is not
wider; then each blob must look like a cone: taller than wide (within a tolerance for tiny
blobs), not a thin pole, tapering upward (the top third narrower than the bottom third) and
filling a cone-like share of its box. The colour comes from the family (red vs orange by
the blob's median hue). Boxes are in the input image's pixels; sizes are in pixels, so the
defaults suit the robot's 400 x 400 preview and work on other sizes too.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence, Tuple

import cv2
import numpy as np

from perception.detection import Detection

# (name, [(h_lo, h_hi_inclusive), ...]) in OpenCV hue units 0-179
_CCL = getattr(cv2, "CCL_GRANA", getattr(cv2, "CCL_DEFAULT", -1))   # the fastest 8-connected labelling

FAMILIES: Tuple[Tuple[str, Tuple[Tuple[int, int], ...]], ...] = (
    ("red", ((0, 19), (165, 179))),
    ("yellow", ((20, 37),)),
    ("green", ((40, 85),)),
    ("blue", ((96, 130),)),
)


@dataclass(frozen=True)
class ColorDetectorParams:
    """Thresholds (OpenCV HSV units) and shape tests (pixels, ratios) of ``ColorDetector``."""

    families: Tuple[str, ...] = ("red", "yellow", "green", "blue")
    s_min: int = 110
    v_min: int = 60
    s_min_yellow: int = 90        # yellow washes out in bright light
    close_px: int = 3             # morphological close kernel (0: none)
    min_area_px: int = 12         # of the merged blob's mask pixels
    max_area_fraction: float = 0.5  # of the image
    max_width_over_height: float = 1.0    # "taller than wide" ...
    small_blob_h_px: int = 8      # ... blobs lower than this may be up to small_blob_max_w_over_h
    small_blob_max_w_over_h: float = 1.3
    min_width_over_height: float = 0.35   # thinner blobs are poles, not cones
    max_taper: float = 0.7        # top-third width / bottom-third width
    min_fill: float = 0.3         # mask pixels / box area
    max_fill: float = 0.78
    merge_gap_fraction: float = 1.0   # vertical gap between band-split parts / lower part's height
    max_detections: int = 64
    red_hue_high: int = 6         # blobs of the red family with median hue in [6, 20) are orange


DEFAULT_COLOR_DETECTOR_PARAMS = ColorDetectorParams()


class ColorDetector:
    """HSV + morphology + contour shape tests. ``detect(bgr) -> list[Detection]``."""

    name = "color"

    def __init__(self, params: ColorDetectorParams = DEFAULT_COLOR_DETECTOR_PARAMS):
        self.params = params
        self._kernel = (cv2.getStructuringElement(cv2.MORPH_RECT, (params.close_px, params.close_px))
                        if params.close_px > 1 else None)

    # -- masks -----------------------------------------------------------------------------
    def masks(self, hsv: np.ndarray) -> List[Tuple[str, np.ndarray]]:
        """(family, uint8 mask) for each enabled colour family of an HSV image."""
        p = self.params
        out = []
        table = dict(FAMILIES)
        for fam in p.families:
            s_min = p.s_min_yellow if fam == "yellow" else p.s_min
            mask = None
            for lo, hi in table[fam]:
                m = cv2.inRange(hsv, (lo, s_min, p.v_min), (hi, 255, 255))
                mask = m if mask is None else cv2.bitwise_or(mask, m)
            if self._kernel is not None:
                mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._kernel)
            out.append((fam, mask))
        return out

    # -- main --------------------------------------------------------------------------------
    def detect(self, bgr: np.ndarray) -> List[Detection]:
        if bgr is None or bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.size == 0:
            raise ValueError("ColorDetector.detect needs a BGR image of shape (H, W, 3)")
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        return self.detect_hsv(hsv)

    def detect_hsv(self, hsv: np.ndarray) -> List[Detection]:
        """Detections from an image already converted with ``cv2.COLOR_BGR2HSV``."""
        p = self.params
        H, W = hsv.shape[:2]
        max_area = p.max_area_fraction * H * W
        dets: List[Detection] = []
        for fam, mask in self.masks(hsv):
            n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, _CCL)
            if n <= 1:
                continue
            stats = stats[1:]
            keep = stats[:, cv2.CC_STAT_AREA] >= 3
            idx = np.nonzero(keep)[0]
            if idx.size == 0:
                continue
            groups = _merge_stacked(labels, stats, idx, p.merge_gap_fraction)
            for members in groups:
                if len(members) == 1:
                    k = members[0]
                    area = int(stats[k, cv2.CC_STAT_AREA])
                    if area < p.min_area_px or area > max_area:
                        continue
                    box = tuple(int(v) for v in stats[k, :4])
                else:
                    area = int(stats[members, cv2.CC_STAT_AREA].sum())
                    if area < p.min_area_px or area > max_area:
                        continue
                    box = _union_box(stats, members)
                score = self._shape_score(labels, members, box, area)
                if score <= 0.0:
                    continue
                colour = fam
                if fam == "red":
                    colour = self._red_or_orange(hsv, labels, members, box)
                x, y, w, h = box
                dets.append(Detection((float(x), float(y), float(x + w), float(y + h)), colour, score))
        dets.sort(key=lambda d: (-d.score, d.bbox))
        return dets[:p.max_detections]

    # -- shape tests ---------------------------------------------------------------------------
    def _shape_score(self, labels: np.ndarray, members: Sequence[int], box, area: int) -> float:
        """0 when the blob is not cone-like, else a score in (0, 1]."""
        p = self.params
        x, y, w, h = box
        ratio = w / float(h)
        max_ratio = p.max_width_over_height if h >= p.small_blob_h_px else p.small_blob_max_w_over_h
        if ratio > max_ratio or ratio < p.min_width_over_height:
            return 0.0
        fill = area / float(w * h)
        if fill < p.min_fill or fill > p.max_fill:
            return 0.0
        if h < p.small_blob_h_px:
            return 0.5
        crop = labels[y:y + h, x:x + w]
        ids = np.asarray(members, dtype=labels.dtype) + 1
        blob = np.isin(crop, ids) if len(ids) > 1 else (crop == ids[0])
        cols = np.nonzero(blob.any(axis=0))[0]
        rows_w = _row_extent(blob)
        third = max(1, h // 3)
        top, bottom = rows_w[:third], rows_w[-third:]
        top = top[top > 0]
        bottom = bottom[bottom > 0]
        if bottom.size == 0 or top.size == 0 or cols.size == 0:
            return 0.0
        taper = float(top.mean()) / float(bottom.mean())
        if taper > p.max_taper:
            return 0.0
        taper_score = 1.0 - taper / p.max_taper          # 0 (barely) .. 1 (a point)
        fill_score = 1.0 - abs(fill - 0.55) / 0.45       # a solid cone fills about half its box
        return float(np.clip(0.5 + 0.3 * taper_score + 0.2 * fill_score, 0.05, 1.0))

    def _red_or_orange(self, hsv, labels, members, box) -> str:
        x, y, w, h = box
        crop = labels[y:y + h, x:x + w]
        ids = np.asarray(members, dtype=labels.dtype) + 1
        blob = np.isin(crop, ids)
        hue = hsv[y:y + h, x:x + w, 0][blob].astype(np.int32)
        if hue.size == 0:
            return "red"
        hue = np.where(hue >= 90, hue - 180, hue)    # red wraps around 0
        return "orange" if np.median(hue) >= self.params.red_hue_high else "red"


def _row_extent(blob: np.ndarray) -> np.ndarray:
    """Per row, the distance between the leftmost and rightmost set pixel (+1), 0 if none."""
    any_row = blob.any(axis=1)
    w = blob.shape[1]
    left = np.argmax(blob, axis=1)
    right = w - 1 - np.argmax(blob[:, ::-1], axis=1)
    return np.where(any_row, right - left + 1, 0)


def _union_box(stats: np.ndarray, members: Sequence[int]) -> Tuple[int, int, int, int]:
    s = stats[list(members)]
    x1 = int(s[:, cv2.CC_STAT_LEFT].min())
    y1 = int(s[:, cv2.CC_STAT_TOP].min())
    x2 = int((s[:, cv2.CC_STAT_LEFT] + s[:, cv2.CC_STAT_WIDTH]).max())
    y2 = int((s[:, cv2.CC_STAT_TOP] + s[:, cv2.CC_STAT_HEIGHT]).max())
    return x1, y1, x2 - x1, y2 - y1


class _Part:
    """One connected component: its box (from the stats) and, computed on first use, the
    widths and centres of its rows (pixels)."""

    __slots__ = ("k", "x", "y", "w", "h", "bottom", "_labels", "_done",
                 "cut_y", "top_w", "top_cx", "bottom_w", "bottom_cx", "open_top")

    def __init__(self, k: int, labels: np.ndarray, stats_row):
        self.k = k
        self.x, self.y, self.w, self.h = (int(v) for v in stats_row[:4])
        self.bottom = self.y + self.h
        self._labels = labels
        self._done = False

    def profile(self) -> "_Part":
        if self._done:
            return self
        blob = self._labels[self.y:self.bottom, self.x:self.x + self.w] == (self.k + 1)
        any_row = blob.any(axis=1)
        left = np.argmax(blob, axis=1)
        right = self.w - 1 - np.argmax(blob[:, ::-1], axis=1)
        widths = np.where(any_row, right - left + 1, 0)
        centres = self.x + (left + right + 1) / 2.0
        wmax = float(widths.max())
        axis = float(np.median(centres[widths >= 0.5 * wmax]))    # the part's vertical axis
        # skip thin off-axis slivers at the top (a band's anti-aliased edge), not a centred tip
        i0 = 0
        while (i0 < self.h - 1 and widths[i0] < 0.3 * wmax
               and abs(centres[i0] - axis) > 0.25 * wmax):
            i0 += 1
        n = 2 + self.h // 20                    # a few rows, robust to a stray pixel
        i_top = i0 + int(np.argmax(widths[i0:i0 + n]))
        i_bot = self.h - n + int(np.argmax(widths[-n:]))
        self.cut_y = self.y + i0
        self.top_w, self.top_cx = float(widths[i_top]), float(centres[i_top])
        self.bottom_w, self.bottom_cx = float(widths[i_bot]), float(centres[i_bot])
        # a band-split part ends in a cut, not in the cone's tip
        self.open_top = self.top_w >= 0.3 * wmax and self.top_w >= 2
        self._done = True
        return self


def _merge_stacked(labels: np.ndarray, stats: np.ndarray, idx: np.ndarray,
                   gap_fraction: float) -> List[List[int]]:
    """Group components that are parts of one cone split by its band(s).

    Going from the lowest part up, a part joins the group below it when it continues the
    group's silhouette: the group's top part ends in a cut (its top row is at least 0.3 of
    its widest, not a tip), the vertical gap is at most ``gap_fraction`` of the group's
    height (+1 px), the part's bottom row is centred over the group's top row and not wider
    than it (+15 %, +2 px), nor much narrower (0.3 of it). A solid cone ends in its tip, so
    nothing is stacked on it.
    """
    if idx.size > 400:                       # texture noise: keep the largest components
        idx = idx[np.argsort(-stats[idx, cv2.CC_STAT_AREA], kind="stable")[:400]]
    parts = [_Part(int(k), labels, stats[k]) for k in idx]
    parts.sort(key=lambda q: (-q.bottom, q.x))
    groups: List[dict] = []
    for part in parts:
        for g in groups:
            if _continues(g, part, gap_fraction):
                g["members"].append(part.k)
                g["top_part"] = part
                break
        else:
            groups.append({"members": [part.k], "top_part": part, "bottom": part.bottom})
    return [g["members"] for g in groups]


def _continues(g: dict, part: _Part, gap_fraction: float) -> bool:
    """Whether ``part`` (above) continues the silhouette of group ``g`` (below)."""
    top: _Part = g["top_part"]
    # cheap tests on the boxes first
    if part.y >= top.y or part.bottom > top.bottom:
        return False
    cx = part.x + part.w / 2.0
    if not (top.x - 1 <= cx <= top.x + top.w + 1) or part.w > 1.15 * top.w + 2:
        return False
    height = g["bottom"] - top.y
    if part.bottom < top.y - gap_fraction * height - 2 or part.bottom > top.y + 0.5 * top.h + 1:
        return False
    top.profile()
    if not top.open_top:
        return False
    gap = top.cut_y - part.bottom
    if gap < -1 or gap > gap_fraction * (g["bottom"] - top.cut_y) + 1:
        return False
    part.profile()
    if abs(part.bottom_cx - top.top_cx) > 0.25 * top.top_w + 2:
        return False
    return 0.3 * top.top_w - 1 <= part.bottom_w <= 1.15 * top.top_w + 2

"""Cone colour from the pixels of its box: the seed's method and a robust classifier.

Both take a BGR uint8 image and a box (x1, y1, x2, y2) in its pixels and return a colour
name (planning.rules.COLOURS or "unknown"). Hue is OpenCV's 0-179 scale, saturation and
value 0-255.

- ``seed_colour``: the seed's detector (report 3.2): the dominant colour of the lower half of
  the box by ``cv2.kmeans`` with K = 1 (10 attempts), converted to HSV, then hue bands
  red < 16, yellow < 35, green < 92, blue < 130, else red. It never says "unknown" and
  cannot tell orange from red (the seed counts orange as red). With K = 1 the centre is the
  mean colour, so background and the white band pull it towards grey.
- ``classify_colour``: votes per pixel instead of averaging. Only *chromatic* pixels vote
  (saturation and value above thresholds: the white band, black band, asphalt and glare do
  not), each in its hue band; the winner must hold a clear majority
  of the votes and enough of the region must be chromatic, otherwise the answer is
  "unknown" rather than a guess. Bright light lowers saturation and raises value: the
  saturation threshold falls with value (``s_min_bright`` above ``v_bright``), so washed-out
  yellow and green still vote, while the hue bands stay narrow. Pass the frame's HSV image
  (``hsv=``) to share one conversion between all boxes of a frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from perception.detection import UNKNOWN

# --- the seed's method -------------------------------------------------------------------

SEED_HUE_BANDS = ((16, "red"), (35, "yellow"), (92, "green"), (130, "blue"))
_SEED_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 10, 1.0)


def seed_hue_colour(hue: float) -> str:
    """The seed's hue bands (OpenCV hue 0-179): red < 16, yellow < 35, green < 92, blue < 130, else red."""
    for upper, name in SEED_HUE_BANDS:
        if hue < upper:
            return name
    return "red"


def _clip_box(shape, bbox) -> Tuple[int, int, int, int]:
    h, w = shape[:2]
    x1 = int(np.clip(np.floor(bbox[0]), 0, w))
    y1 = int(np.clip(np.floor(bbox[1]), 0, h))
    x2 = int(np.clip(np.ceil(bbox[2]), 0, w))
    y2 = int(np.clip(np.ceil(bbox[3]), 0, h))
    return x1, y1, x2, y2


def seed_colour(bgr: np.ndarray, bbox: Sequence[float]) -> str:
    """The seed's colour of a box: K=1 k-means on the lower half, BGR->HSV, hue bands.

    Returns red|yellow|green|blue, or "unknown" only for an empty box.
    """
    x1, y1, x2, y2 = _clip_box(bgr.shape, bbox)
    top = y1 + (y2 - y1) // 2
    roi = bgr[top:y2, x1:x2]
    if roi.size == 0:
        return UNKNOWN
    data = roi.reshape(-1, 3).astype(np.float32)
    _, _, centres = cv2.kmeans(data, 1, None, _SEED_CRITERIA, 10, cv2.KMEANS_RANDOM_CENTERS)
    centre = np.clip(centres[0], 0, 255).astype(np.uint8).reshape(1, 1, 3)
    hue = int(cv2.cvtColor(centre, cv2.COLOR_BGR2HSV)[0, 0, 0])
    return seed_hue_colour(hue)


# --- the robust classifier ------------------------------------------------------------------

VOTE_COLOURS = ("red", "orange", "yellow", "green", "blue")


@dataclass(frozen=True)
class ColourParams:
    """Thresholds of ``classify_colour`` (OpenCV HSV units: hue 0-179, S and V 0-255).

    Hue bands: red [red_low_end, 180) u [0, red_high), orange [red_high, orange_high),
    yellow [orange_high, yellow_high), green [yellow_high, green_high),
    blue [green_high, blue_high); hues in [blue_high, red_low_end) (purple) do not vote.
    """

    red_high: int = 6
    orange_high: int = 19
    yellow_high: int = 44
    green_high: int = 86
    blue_high: int = 135
    red_low_end: int = 165
    s_min: int = 90             # saturation a pixel needs to vote ...
    s_min_bright: int = 55      # ... or this much when its value is at least v_bright
    v_bright: int = 190
    v_min: int = 45             # darker pixels (black band, shadow) do not vote
    min_chromatic_fraction: float = 0.05   # of the region's pixels
    min_chromatic_px: int = 2
    min_majority: float = 0.6   # winner's share of the votes (red and orange count together)
    merge_orange: bool = False  # report orange as red (the seed's habit)
    top_fraction: float = 0.4   # region: from this fraction of the height down to ...
    bottom_fraction: float = 0.95   # ... this one (skips the shadowed foot)
    side_margin: float = 0.1    # fraction of the width skipped at each side


DEFAULT_COLOUR_PARAMS = ColourParams()


def _band_edges(p: ColourParams) -> np.ndarray:
    return np.array([0, p.red_high, p.orange_high, p.yellow_high, p.green_high, p.blue_high, p.red_low_end],
                    dtype=np.intp)


_EDGES_CACHE: dict = {}


def colour_votes(hsv_region: np.ndarray, params: ColourParams = DEFAULT_COLOUR_PARAMS) -> Tuple[List[float], int, int]:
    """Votes of the chromatic pixels of an HSV region per VOTE_COLOURS (red, orange, yellow,
    green, blue) plus a last "no vote" bin (purple hues), the number of chromatic pixels
    and of all pixels. OpenCV does the per-pixel work (inRange, calcHist)."""
    p = params
    region = np.ascontiguousarray(hsv_region)
    chroma = cv2.inRange(region, (0, p.s_min, p.v_min), (179, 255, 255))
    if p.s_min_bright < p.s_min:
        bright = cv2.inRange(region, (0, p.s_min_bright, max(p.v_min, p.v_bright)), (179, 255, 255))
        chroma = cv2.bitwise_or(chroma, bright)
    hist = cv2.calcHist([region], [0], chroma, [180], [0, 180]).reshape(-1)
    edges = _EDGES_CACHE.get(p)
    if edges is None:
        edges = _EDGES_CACHE.setdefault(p, _band_edges(p))
    b = np.add.reduceat(hist, edges).tolist()  # [0,rh) [rh,oh) [oh,yh) [yh,gh) [gh,bh) [bh,rl) [rl,180)
    votes = [b[0] + b[6], b[1], b[2], b[3], b[4], b[5]]
    return votes, int(sum(b)), int(region.shape[0] * region.shape[1])


def classify_region(bbox: Sequence[float], shape,
                    params: ColourParams = DEFAULT_COLOUR_PARAMS) -> Tuple[int, int, int, int]:
    """The pixel region (x1, y1, x2, y2) of a box that ``classify_colour`` looks at."""
    return _region(bbox, shape, params)


def _clamp(v: int, hi: int) -> int:
    return 0 if v < 0 else (hi if v > hi else v)


def _region(bbox, shape, p: ColourParams) -> Tuple[int, int, int, int]:
    x1, y1, x2, y2 = (float(c) for c in bbox)
    w, h = x2 - x1, y2 - y1
    H, W = shape[0], shape[1]
    ix1 = _clamp(math.floor(x1 + p.side_margin * w), W)
    ix2 = _clamp(math.ceil(x2 - p.side_margin * w), W)
    iy1 = _clamp(math.floor(y1 + p.top_fraction * h), H)
    iy2 = _clamp(math.ceil(y1 + p.bottom_fraction * h), H)
    if ix2 <= ix1 and ix1 < W:
        ix2 = ix1 + 1
    if iy2 <= iy1 and iy1 < H:
        iy2 = iy1 + 1
    return ix1, iy1, ix2, iy2


def classify_colour(bgr: Optional[np.ndarray], bbox: Sequence[float],
                    params: ColourParams = DEFAULT_COLOUR_PARAMS,
                    hsv: Optional[np.ndarray] = None) -> str:
    """Colour of the cone in ``bbox``: red|orange|yellow|green|blue, or "unknown" when unsure.

    ``bgr`` is the uint8 BGR frame (may be None when ``hsv``, the frame already converted
    with ``cv2.COLOR_BGR2HSV``, is given).
    """
    src = hsv if hsv is not None else bgr
    x1, y1, x2, y2 = _region(bbox, src.shape, params)
    if x2 <= x1 or y2 <= y1:
        return UNKNOWN
    if hsv is not None:
        region = hsv[y1:y2, x1:x2]
    else:
        region = cv2.cvtColor(np.ascontiguousarray(bgr[y1:y2, x1:x2]), cv2.COLOR_BGR2HSV)
    votes, n_chromatic, n_total = colour_votes(region, params)
    if n_chromatic < params.min_chromatic_px or n_chromatic < params.min_chromatic_fraction * n_total:
        return UNKNOWN
    total = sum(votes)
    # red and orange keep the same side: they win or lose the majority together
    grouped = [votes[0] + votes[1], votes[2], votes[3], votes[4]]
    best = max(range(4), key=grouped.__getitem__)
    if total <= 0 or grouped[best] < params.min_majority * total:
        return UNKNOWN
    if best == 0:
        if params.merge_orange or votes[0] >= votes[1]:
            return "red"
        return "orange"
    return ("yellow", "green", "blue")[best - 1]

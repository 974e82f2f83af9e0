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
  not), each in its hue band, weighted by saturation; the winner must hold a clear majority
  of the votes and enough of the region must be chromatic, otherwise the answer is
  "unknown" rather than a guess. Bright light lowers saturation and raises value: the
  saturation threshold falls with value (``s_min_bright`` above ``v_bright``), so washed-out
  yellow and green still vote, while the hue bands stay narrow. Pass the frame's HSV image
  (``hsv=``) to share one conversion between all boxes of a frame.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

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
    min_majority: float = 0.6   # winner's share of the (saturation-weighted) votes
    merge_orange: bool = False  # report orange as red (the seed's habit)
    top_fraction: float = 0.4   # region: from this fraction of the height down to ...
    bottom_fraction: float = 0.95   # ... this one (skips the shadowed foot)
    side_margin: float = 0.1    # fraction of the width skipped at each side


DEFAULT_COLOUR_PARAMS = ColourParams()


def _hue_lut(p: ColourParams) -> np.ndarray:
    """Hue (0-179) -> index into VOTE_COLOURS, or len(VOTE_COLOURS) for "no vote"."""
    lut = np.full(180, len(VOTE_COLOURS), dtype=np.intp)
    lut[:p.red_high] = 0
    lut[p.red_low_end:] = 0
    lut[p.red_high:p.orange_high] = 1
    lut[p.orange_high:p.yellow_high] = 2
    lut[p.yellow_high:p.green_high] = 3
    lut[p.green_high:p.blue_high] = 4
    return lut


_LUT_CACHE: dict = {}


def colour_votes(hsv_region: np.ndarray, params: ColourParams = DEFAULT_COLOUR_PARAMS) -> Tuple[np.ndarray, int, int]:
    """Saturation-weighted votes per VOTE_COLOURS (+ a last "no vote" bin) of an HSV region,
    with the number of chromatic pixels and of all pixels."""
    lut = _LUT_CACHE.get(params)
    if lut is None:
        lut = _LUT_CACHE.setdefault(params, _hue_lut(params))
    pix = hsv_region.reshape(-1, 3)
    h, s, v = pix[:, 0], pix[:, 1], pix[:, 2]
    chromatic = (v >= params.v_min) & ((s >= params.s_min) | ((s >= params.s_min_bright) & (v >= params.v_bright)))
    hs = h[chromatic]
    votes = np.bincount(lut[np.minimum(hs, 179)], weights=s[chromatic].astype(np.float64),
                        minlength=len(VOTE_COLOURS) + 1)
    return votes, int(hs.size), int(pix.shape[0])


def classify_region(bbox: Sequence[float], shape,
                    params: ColourParams = DEFAULT_COLOUR_PARAMS) -> Tuple[int, int, int, int]:
    """The pixel region (x1, y1, x2, y2) of a box that ``classify_colour`` looks at."""
    return _region(bbox, shape, params)


def _region(bbox, shape, p: ColourParams) -> Tuple[int, int, int, int]:
    x1, y1, x2, y2 = (float(c) for c in bbox)
    w, h = x2 - x1, y2 - y1
    rx1, rx2 = x1 + p.side_margin * w, x2 - p.side_margin * w
    ry1, ry2 = y1 + p.top_fraction * h, y1 + p.bottom_fraction * h
    H, W = shape[:2]
    ix1 = int(np.clip(np.floor(rx1), 0, W))
    ix2 = int(np.clip(np.ceil(rx2), 0, W))
    iy1 = int(np.clip(np.floor(ry1), 0, H))
    iy2 = int(np.clip(np.ceil(ry2), 0, H))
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
    total = votes.sum()
    # red and orange keep the same side: they win or lose the majority together
    grouped = np.array([votes[0] + votes[1], votes[2], votes[3], votes[4]])
    best = int(np.argmax(grouped))
    if total <= 0 or grouped[best] < params.min_majority * total:
        return UNKNOWN
    if best == 0:
        if params.merge_orange or votes[0] >= votes[1]:
            return "red"
        return "orange"
    return ("yellow", "green", "blue")[best - 1]

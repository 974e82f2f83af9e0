"""The seed's visualisation (report 3.5) drawn with OpenCV on a copy of the RGB image.

Boxes in the cone's colour with a label above (white for colours it does not know), the
base points and the midpoint as small white circles, a line between the two bases and an
arrow from the midpoint along the traversal direction (pointing down the image when the
gate is seen reversed). Like the seed, only the nearest gate's points are drawn unless
``all_gates``. Pixels are the RGB image's; colours are BGR.
"""
from __future__ import annotations

from typing import Iterable, Optional, Sequence

import cv2
import numpy as np

from perception.detection import Detection
from perception.waypoint import CameraGate

BOX_COLOURS_BGR = {
    "red": (0, 0, 255),
    "orange": (0, 140, 255),
    "yellow": (0, 255, 255),
    "green": (0, 200, 0),
    "blue": (255, 0, 0),
}
WHITE = (255, 255, 255)
REVERSED_BGR = (0, 0, 255)


def _pt(p) -> Optional[tuple]:
    if p is None:
        return None
    u, v = p
    if not (np.isfinite(u) and np.isfinite(v)):
        return None
    return int(round(u)), int(round(v))


def draw_points(img: np.ndarray, points: Sequence[Optional[tuple]], reversed_: bool = False) -> None:
    """The seed's four points in place: base, base, midpoint, direction point."""
    pts = [_pt(p) for p in list(points)[:4]] + [None] * max(0, 4 - len(points))
    for p in pts[:3]:
        if p is not None:
            cv2.circle(img, p, 3, WHITE, -1, cv2.LINE_AA)
    if pts[0] is not None and pts[1] is not None:
        cv2.line(img, pts[0], pts[1], WHITE, 1, cv2.LINE_AA)
    if pts[2] is not None and pts[3] is not None and pts[2] != pts[3]:
        cv2.arrowedLine(img, pts[2], pts[3], REVERSED_BGR if reversed_ else WHITE, 2, cv2.LINE_AA,
                        tipLength=0.3)


def draw_overlay(bgr: np.ndarray, detections: Iterable[Detection],
                 gates: Sequence[CameraGate] = (), all_gates: bool = False) -> np.ndarray:
    """A copy of ``bgr`` with the boxes, labels and the gate points drawn."""
    img = np.ascontiguousarray(bgr).copy()
    for det in detections:
        x1, y1, x2, y2 = (int(round(c)) for c in det.bbox)
        colour = BOX_COLOURS_BGR.get(det.colour, WHITE)
        cv2.rectangle(img, (x1, y1), (x2, y2), colour, 2)
        label = f"{det.colour} {det.score:.2f}"
        (tw, th), base = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
        ty = y1 - 4 if y1 - 4 - th >= 0 else y2 + th + 4
        cv2.putText(img, label, (x1, ty), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    for gate in (gates if all_gates else list(gates)[:1]):
        draw_points(img, gate.pixels, gate.reversed)
    return img

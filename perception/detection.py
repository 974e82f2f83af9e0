"""A detected cone in one RGB image: pixel box, colour name, score, optional known depth.

Boxes are (x1, y1, x2, y2) in RGB pixels, x right and y down, x2/y2 the right/bottom edge.
``colour`` is one of red|orange|yellow|blue|green|unknown (planning.rules.COLOURS plus
"unknown"). ``depth_m`` is set by cameras that know it (the simulator's geometric camera);
otherwise the waypoint computation reads it from the aligned depth image.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Tuple

from planning.rules import COLOURS

UNKNOWN = "unknown"
DETECTION_COLOURS = tuple(COLOURS) + (UNKNOWN,)


@dataclass(frozen=True)
class Detection:
    """One cone box: ``bbox`` (x1, y1, x2, y2) RGB pixels, ``colour``, ``score`` in [0, 1],
    ``depth_m`` (m along the optical axis) when known."""

    bbox: Tuple[float, float, float, float]
    colour: str = UNKNOWN
    score: float = 1.0
    depth_m: Optional[float] = None

    @property
    def width(self) -> float:
        return float(self.bbox[2] - self.bbox[0])

    @property
    def height(self) -> float:
        return float(self.bbox[3] - self.bbox[1])

    @property
    def area(self) -> float:
        return self.width * self.height

    @property
    def foot(self) -> Tuple[float, float]:
        """Bottom centre (u, v) of the box: where the cone stands on the floor."""
        return (self.bbox[0] + self.bbox[2]) / 2.0, float(self.bbox[3])

    @property
    def centre(self) -> Tuple[float, float]:
        return (self.bbox[0] + self.bbox[2]) / 2.0, (self.bbox[1] + self.bbox[3]) / 2.0

    def with_colour(self, colour: str) -> "Detection":
        return replace(self, colour=colour)

    def to_json(self) -> dict:
        """The CLI's JSON form: ``{"bbox": [x1, y1, x2, y2], "color": ..., "score": ...}``."""
        out = {"bbox": [round(float(c), 2) for c in self.bbox], "color": self.colour,
               "score": round(float(self.score), 4)}
        if self.depth_m is not None:
            out["depth_m"] = round(float(self.depth_m), 4)
        return out


def iou(a: Tuple[float, float, float, float], b: Tuple[float, float, float, float]) -> float:
    """Intersection over union of two (x1, y1, x2, y2) boxes."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0

"""Plain 2D geometry shared by every layer.

Frames follow REP-103/REP-105: x forward, y left, z up; poses live in the ``map``
frame unless a name says otherwise. Units are SI: metres and radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_angle(a: float) -> float:
    """Wrap an angle in radians to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Point2D:
    """A point in a named 2D frame (metres)."""

    x: float
    y: float

    def distance_to(self, other: "Point2D") -> float:
        return math.hypot(self.x - other.x, self.y - other.y)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position in metres, heading ``yaw`` in radians (counter-clockwise from +x)."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def point(self) -> Point2D:
        return Point2D(self.x, self.y)

    def distance_to(self, other: "Pose2D | Point2D") -> float:
        return math.hypot(self.x - other.x, self.y - other.y)

    def transform_point(self, x: float, y: float) -> Point2D:
        """Map a point given in this pose's body frame (x forward, y left) to the parent frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Point2D(self.x + c * x - s * y, self.y + s * x + c * y)

    def inverse_transform_point(self, x: float, y: float) -> Point2D:
        """Map a point given in the parent frame into this pose's body frame."""
        dx, dy = x - self.x, y - self.y
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Point2D(c * dx + s * dy, -s * dx + c * dy)

"""Gate observations: what perception reports to the mission for one camera frame.

Positions are in the map frame (metres) once the backend has transformed them with the
pose at the image's stamp; ``direction`` is the gate's legal traversal heading in the map
frame (radians). A single cone yields a gate with one ``virtual`` partner (the seed's
6x box width offset). A cone with no side rule (green) is a :class:`ConeObservation`: an
obstacle, never a gate.
"""
from __future__ import annotations

from dataclasses import dataclass

from planning.geometry import Point2D


@dataclass(frozen=True)
class ConeSighting:
    """One cone of an observed gate: map-frame centre (m), colour, and whether it is virtual."""

    x: float
    y: float
    colour: str
    virtual: bool = False

    @property
    def point(self) -> Point2D:
        return Point2D(self.x, self.y)


@dataclass(frozen=True)
class GateObservation:
    """One gate (or single cone) seen in one frame.

    stamp:     backend time of the image (s)
    target:    point to pass through (gate midpoint on the floor), map frame (m)
    direction: legal traversal heading, map frame (rad)
    left:      the cone to keep on the left (red/orange)
    right:     the cone to keep on the right (yellow/blue)
    distance:  distance from the camera to the target when seen (m)
    reversed:  True when the camera saw the gate from its wrong side: a one-way door
    """

    stamp: float
    target: Point2D
    direction: float
    left: ConeSighting
    right: ConeSighting
    distance: float
    reversed: bool = False

    @property
    def is_single_cone(self) -> bool:
        return self.left.virtual or self.right.virtual


@dataclass(frozen=True)
class ConeObservation:
    """A cone with no side rule (green, SPEC section 1) seen in one frame: an obstacle to keep
    clear of, never a target. stamp: backend time of the image (s); cone: its map-frame centre
    (m) and colour; distance: from the camera when seen (m)."""

    stamp: float
    cone: ConeSighting
    distance: float

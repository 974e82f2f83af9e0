"""The rules of the mission (shared/SPEC.md section 1): cone colours, sides and gates.

Red and orange cones are kept on the robot's **left**, yellow and blue on its **right**
(blue is configurable: Formula Student uses blue = left), green has no rule. Two cones of
opposite sides 0.6-2.5 m apart form a gate whose **direction** is the heading from which
the left-side cone is on the left. All positions are in the map frame, metres; directions
in radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Mapping, Optional

from planning.geometry import Point2D

COLOURS = ("red", "orange", "yellow", "blue", "green")

CONE_BASE_RADIUS_M = 0.075
CONE_HEIGHT_M = 0.18
GATE_MIN_WIDTH_M = 0.6
GATE_MAX_WIDTH_M = 2.5


class Side(Enum):
    """Which side of the robot a cone must stay on while it is passed."""

    LEFT = "left"
    RIGHT = "right"
    NONE = "none"


DEFAULT_SIDES: Mapping[str, Side] = {
    "red": Side.LEFT,
    "orange": Side.LEFT,
    "yellow": Side.RIGHT,
    "blue": Side.RIGHT,
    "green": Side.NONE,
}


def side_of(colour: str, sides: Mapping[str, Side] = DEFAULT_SIDES) -> Side:
    """The side a cone of ``colour`` must be kept on; unknown colours have no rule."""
    return sides.get(colour, Side.NONE)


@dataclass(frozen=True)
class Cone:
    """A cone on the floor: centre (map frame, m) and colour name."""

    x: float
    y: float
    colour: str

    @property
    def point(self) -> Point2D:
        return Point2D(self.x, self.y)


@dataclass(frozen=True)
class Gate:
    """Two cones of opposite sides; ``left`` is the cone to keep on the left."""

    left: Cone
    right: Cone

    @property
    def midpoint(self) -> Point2D:
        return Point2D((self.left.x + self.right.x) / 2.0, (self.left.y + self.right.y) / 2.0)

    @property
    def width(self) -> float:
        return math.hypot(self.left.x - self.right.x, self.left.y - self.right.y)

    @property
    def direction(self) -> float:
        """Legal traversal heading (rad, map frame): the left cone is then on the left.

        The vector right->left rotated by -90 degrees points along the way through.
        """
        dx, dy = self.left.x - self.right.x, self.left.y - self.right.y
        return math.atan2(-dx, dy)


def make_gate(a: Cone, b: Cone, sides: Mapping[str, Side] = DEFAULT_SIDES) -> Optional[Gate]:
    """Pair two cones into a gate when their sides are opposite and the width is legal."""
    sa, sb = side_of(a.colour, sides), side_of(b.colour, sides)
    if {sa, sb} != {Side.LEFT, Side.RIGHT}:
        return None
    left, right = (a, b) if sa is Side.LEFT else (b, a)
    gate = Gate(left, right)
    if not GATE_MIN_WIDTH_M <= gate.width <= GATE_MAX_WIDTH_M:
        return None
    return gate

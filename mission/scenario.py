"""Scenario files (shared/SPEC.md section 2): the world a simulated mission runs in.

This module owns the scenario data types and the YAML loader. Poses are in the map frame
(m, rad inside; the file gives yaw in degrees). Obstacles are unknown to the robot's map.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from planning.geometry import Pose2D
from planning.rules import Cone


@dataclass(frozen=True)
class Obstacle:
    """An obstacle unknown to the map.

    Static box: ``box = (xmin, ymin, xmax, ymax)``. Circle: ``circle = (x, y, r)``.
    Moving circle: also ``path`` (points visited in order from the start, then back:
    ping-pong) at ``speed`` m/s.
    """

    box: Optional[tuple[float, float, float, float]] = None
    circle: Optional[tuple[float, float, float]] = None
    path: tuple[tuple[float, float], ...] = ()
    speed: float = 0.0

    @property
    def moving(self) -> bool:
        return self.circle is not None and bool(self.path) and self.speed > 0.0

    def position_at(self, t: float) -> tuple[float, float]:
        """Centre of a circle obstacle at sim time ``t`` (s); boxes return their centre."""
        if self.box is not None:
            x0, y0, x1, y1 = self.box
            return ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        assert self.circle is not None
        x, y, _ = self.circle
        if not self.moving:
            return (x, y)
        legs = [(x, y), *self.path]
        loop = legs + legs[-2::-1]  # ping-pong: there and back along the same points
        lengths = [math.dist(a, b) for a, b in zip(loop, loop[1:])]
        total = sum(lengths)
        if total <= 0.0:
            return (x, y)
        s = (t * self.speed) % total
        for (a, b), length in zip(zip(loop, loop[1:]), lengths):
            if s <= length and length > 0.0:
                f = s / length
                return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
            s -= length
        return loop[-1]


@dataclass(frozen=True)
class Kidnap:
    """At sim time ``at`` (s) the robot is lifted for ``lift_s`` seconds (kidnap flag true
    while ``sensed``), then set down at ``to``; ``sensed=False`` moves it instantly, no flag."""

    at: float
    to: Pose2D
    sensed: bool = True
    lift_s: float = 3.0


@dataclass
class Scenario:
    """A whole mission world. ``map_path`` None means the bundled default map."""

    start: Pose2D
    goal: Pose2D
    map_path: Optional[Path] = None
    cones: list[Cone] = field(default_factory=list)
    obstacles: list[Obstacle] = field(default_factory=list)
    kidnaps: list[Kidnap] = field(default_factory=list)
    time_limit: float = 900.0
    seed: int = 0
    source: Optional[Path] = None  # the YAML file it came from

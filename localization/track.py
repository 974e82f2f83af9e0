"""One gate track: a gate or single cone in the map frame, as :mod:`localization.tracks`
keeps it (its filterpy Kalman filters, its legal direction, which side of it the robot is on),
and the tracker's settings. Map-frame metres, radians, the caller's clock (s)."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, NamedTuple, Optional

import numpy as np

from planning.geometry import Point2D, Pose2D
from planning.rules import Cone, Gate

GATE_SIGHT_MAX_RAD = math.radians(60.0)  # SPEC section 1: a gate crosses the way within this sight angle


class TrackKind(str, Enum):
    """What a track follows; the value is what events.jsonl records."""

    GATE = "gate"       # both cones real
    SINGLE = "single"   # one cone (the seed's virtual partner)

    def __str__(self) -> str:
        return self.value


@dataclass
class TrackParams:
    """Tracking settings (m, s, rad)."""

    gate_radius: float = 0.6
    confirm_after: int = 3
    max_age_tentative: float = 15.0
    meas_std_base: float = 0.05
    meas_std_per_m: float = 0.05
    process_std: float = 0.01          # m per sqrt(s)
    pass_margin: float = 0.3           # beyond the cones, still "through" the gate
    max_pose_jump: float = 1.0         # robot moves longer than this between ticks are jumps
    history: int = 60                  # observations kept per track (for rebuilds)
    target_clearance: float = 0.2      # targets at least this far from walls (m; 0 = only free)


if TYPE_CHECKING:  # filterpy.kalman imports scipy.stats (~0.6 s): only when a track is made
    from filterpy.kalman import KalmanFilter


def new_kf(x: float, y: float, var: float) -> "KalmanFilter":
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=2, dim_z=2)
    kf.x = np.array([[x], [y]], dtype=float)
    kf.F = np.eye(2)
    kf.H = np.eye(2)
    kf.P = np.eye(2) * var
    kf.R = np.eye(2) * var
    kf.Q = np.zeros((2, 2))
    return kf


def kf_point(kf: KalmanFilter) -> Point2D:
    return Point2D(float(kf.x[0, 0]), float(kf.x[1, 0]))


@dataclass
class GateTrack:
    """One gate (both cones real) or single cone (``kind == TrackKind.SINGLE``) in the map frame."""

    id: int
    kind: TrackKind
    target_kf: KalmanFilter
    left_kf: Optional[KalmanFilter]
    right_kf: Optional[KalmanFilter]
    left_colour: str
    right_colour: str
    first_seen: float
    last_seen: float
    n_obs: int = 1
    confirmed: bool = False
    passed: bool = False
    passed_at: Optional[float] = None
    passed_through: Optional[bool] = None       # gate: between the cones (True) or around them
    legal: bool = True
    reject_reason: str = ""
    seen_reversed: int = 0
    _dir_c: float = 0.0
    _dir_s: float = 0.0
    _aim: Optional[Point2D] = None              # single cone: target aimed into its legal gap
    aimable: bool = True                        # single cone: a free aim point exists
    history: deque = field(default_factory=deque)

    @property
    def target(self) -> Point2D:
        """The point to drive through: the gate's midpoint; for a single cone the seed's
        virtual midpoint, aimed into its free gap (SPEC section 1) when a map is known."""
        if self._aim is not None:
            return self._aim
        return kf_point(self.target_kf)

    @property
    def left(self) -> Optional[Point2D]:
        return kf_point(self.left_kf) if self.left_kf is not None else None

    @property
    def right(self) -> Optional[Point2D]:
        return kf_point(self.right_kf) if self.right_kf is not None else None

    @property
    def direction(self) -> float:
        """Legal traversal heading (rad, map frame)."""
        if self.kind == TrackKind.GATE:
            return self.gate().direction
        return math.atan2(self._dir_s, self._dir_c)

    def gate(self) -> Gate:
        """The track as a planning.rules.Gate (gate tracks only)."""
        if self.kind != TrackKind.GATE:
            raise ValueError(f"track {self.id} is a single cone, not a gate")
        lp, rp = self.left, self.right
        return Gate(Cone(lp.x, lp.y, self.left_colour), Cone(rp.x, rp.y, self.right_colour))

    def cones(self) -> list[Cone]:
        out = []
        if self.left_kf is not None:
            out.append(Cone(self.left.x, self.left.y, self.left_colour))
        if self.right_kf is not None:
            out.append(Cone(self.right.x, self.right.y, self.right_colour))
        return out

    @property
    def anchor(self) -> Point2D:
        """Where the track is passed: the target of a gate, the real cone of a single cone."""
        if self.kind == TrackKind.GATE:
            return self.target
        return self.left if self.left_kf is not None else self.right

    def signed_distance(self, x: float, y: float) -> float:
        """(point - anchor) . direction: < 0 on the entry side, > 0 on the exit side (m)."""
        return signed_distance(self.anchor, self.direction, x, y)

    def reversed_for(self, pose: Pose2D) -> bool:
        """True when the robot is on the gate's exit side: from there it is a one-way door."""
        return self.signed_distance(pose.x, pose.y) > 0.0

    def faces(self, pose: Pose2D) -> bool:
        """Whether the gate crosses the robot's way from ``pose`` (SPEC section 1): its normal
        within ``GATE_SIGHT_MAX_RAD`` (60 deg) of the line of sight to its midpoint."""
        return crosses_way(self.target, self.direction, pose)

    def selectable_from(self, robot: Pose2D) -> bool:
        """Whether :meth:`GateTracker.targets_ahead` lists this track for ``robot``."""
        return selectable(self, robot, self.target, self.direction, self.anchor)

    def position_std(self) -> float:
        """Standard deviation (m) of the target estimate (sqrt of the larger variance)."""
        return float(math.sqrt(max(np.linalg.eigvalsh(self.target_kf.P).max(), 0.0)))


class TrackConstraints(NamedTuple):
    """What the planner must respect: real cones and gates (with their legal direction)."""

    cones: list
    gates: list
    passed_gates: list


def signed_distance(anchor: Point2D, direction: float, x: float, y: float) -> float:
    """(point - anchor) . direction for a track passed at ``anchor`` along ``direction``."""
    return (x - anchor.x) * math.cos(direction) + (y - anchor.y) * math.sin(direction)


def selectable(tr: GateTrack, robot: Pose2D, target: Point2D, direction: float, anchor: Point2D) -> bool:
    """Whether ``tr`` (whose ``target``, ``direction`` and ``anchor`` are given, so that a caller
    holding them need not compute them again) can be a target from ``robot``: confirmed, legal,
    aimable, not passed, the robot on its entry side and, a gate, crossing its way."""
    if not (tr.confirmed and tr.legal and tr.aimable and not tr.passed):
        return False
    if signed_distance(anchor, direction, robot.x, robot.y) > 0.0:
        return False
    return tr.kind != TrackKind.GATE or crosses_way(target, direction, robot)


def crosses_way(midpoint: Point2D, direction: float, pose: Pose2D) -> bool:
    """Whether a gate (``midpoint``, legal ``direction``) crosses the way seen from ``pose``
    (SPEC section 1): its normal within ``GATE_SIGHT_MAX_RAD`` of the line of sight to it."""
    dx, dy = midpoint.x - pose.x, midpoint.y - pose.y
    dist = math.hypot(dx, dy)
    if dist <= 1e-9:
        return True
    along = abs(dx * math.cos(direction) + dy * math.sin(direction)) / dist
    return along > math.cos(GATE_SIGHT_MAX_RAD)

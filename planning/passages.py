"""One-way passages: the rules of SPEC section 1 as segments the planner may cross one way only.

Owns :class:`Passage`, :func:`one_way_passages`, :func:`single_cone_passages`,
:class:`PassageState` (which passages are closed, with hysteresis),
:func:`passage_points` (closed passages as obstacle points) and the checks of a planned path
against them (:func:`distance_to_passage`, :func:`crosses_against`). Used alike by the simulator's
navigation server (``mission.sim.nav``) and the ROS constraint cloud
(``mission.ros.constraints``), so the robot and the simulator plan by the same rules.

- **A gate** is a one-way door: the segment between its cones may be crossed only along the
  gate's direction (the left-side cone then on the robot's left).
- **A single cone** has no fixed forbidden side: its legal side depends on the direction of
  travel. Keeping a left-side (red/orange) cone on the left at every pass means going round
  it counter-clockwise, whichever way the robot comes from; a right-side (yellow/blue) cone
  clockwise. So each side of a single cone is a one-way passage: the cone is cut to the
  walls along the corridor's cross-section through it (the shortest wall-to-wall line through
  the cone, :func:`cut_direction`), and each half of the cut may be crossed only in the
  direction that goes round the cone the legal way. For a red cone in a corridor running
  east, the gap on its south (its right, going east) may be crossed eastwards only, the gap on
  its north westwards only. Each half reaches the wall, or ``CUT_REACH_M`` where the wall is
  farther: beyond 1.5 m from a cone nothing is a pass, but a robot that turns round the end of
  a shorter cut sweeps the cone from ahead to behind while still within 1.5 m of it. A green cone (no side) is an
  obstacle, no passage.

A half-cut too narrow for the robot (``SINGLE_MIN_GAP_M``) is closed both ways.

A passage is *closed* (an obstacle for the planner) while the robot is on its exit side: the
planner then cannot cross it against its direction. :class:`PassageState` adds the
hysteresis of the one-way doors (a passage closes once the robot is more than ``margin``
beyond its line, and opens again only once the robot is that far back on the entry side), so
a passage never closes on the robot while it crosses.

Map frame, metres; directions in radians (counter-clockwise from +x).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from planning.geometry import Point2D, wrap_angle
from planning.rules import DEFAULT_SIDES, Cone, Gate, Side, side_of
from planning.tables import padded

PASS_RADIUS_M = 1.5          # SPEC section 1: a cone is passed only within 1.5 m
CUT_REACH_M = PASS_RADIUS_M + 1.0   # a single cone's cut ends at a wall or this far (module doc)
CUT_SEARCH_M = 4.0           # walls farther than this do not steer the cut's orientation
SAME_CONE_M = 0.3            # a cone this close to a gate's cone is that cone, not a single one
MATCH_RADIUS_M = 0.5         # the same passage between calls: midpoint this close, same way
#: A single cone's half-cut shorter than this (cone centre to wall, m) is too narrow to drive
#: through: cone base 0.075 + the TurtleBot4's 0.34 m disc + about 0.1 m to the cone and to
#: the wall. It is closed both ways (``Passage.narrow``) unless the robot is already at it.
SINGLE_MIN_GAP_M = 0.65
NARROW_AT_M = 0.5            # a narrow passage this close to the robot follows the one-way rule


@dataclass(frozen=True)
class Passage:
    """A segment ``a``-``b`` (map frame, m) that may be crossed only along ``direction`` (rad).

    ``kind``: ``"gate"`` (the gap between a gate's cones) or ``"single"`` (one half of a
    single cone's cut, ``a`` the cone); ``narrow``: a half-cut shorter than
    ``SINGLE_MIN_GAP_M``, closed both ways. Points on the line through a and b have depth 0.
    """

    a: Point2D
    b: Point2D
    direction: float
    kind: str
    narrow: bool = False

    @property
    def midpoint(self) -> Point2D:
        return Point2D((self.a.x + self.b.x) / 2.0, (self.a.y + self.b.y) / 2.0)

    def depth(self, x: float, y: float) -> float:
        """Signed distance (m) of (x, y) beyond the passage's line: > 0 on the exit side."""
        return (x - self.a.x) * math.cos(self.direction) + (y - self.a.y) * math.sin(self.direction)


def gate_passage(gate: Gate) -> Passage:
    """A gate as a one-way door: its cone-to-cone segment, crossed along its direction."""
    return Passage(gate.left.point, gate.right.point, gate.direction, "gate")


def _occupied(grid, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Occupied cells (outside the grid counts as a wall) of anything with ``occupied``
    ([iy, ix] bool), ``origin`` (x, y) and ``resolution``: one gather on the padded table of
    :func:`_occupied_table`."""
    table, h, w = _occupied_table(grid)
    ix = np.floor((x - grid.origin[0]) / grid.resolution).astype(np.int64)
    iy = np.floor((y - grid.origin[1]) / grid.resolution).astype(np.int64)
    # np.minimum/np.maximum, not np.clip: the same values at a fraction of the overhead
    ix = np.minimum(np.maximum(ix, -1), w)
    iy = np.minimum(np.maximum(iy, -1), h)
    iy *= w + 2
    iy += ix
    iy += w + 3
    return table[iy]


def _occupied_table(grid) -> tuple[np.ndarray, int, int]:
    """(flat table, height, width): ``grid.occupied`` with a ring of occupied cells around it,
    flattened, so that an index clipped to [-1, width] x [-1, height] is a lookup. Kept in the
    grid's ``_cache`` when it has one (an OccupancyGrid's arrays are read-only)."""
    cache = getattr(grid, "_cache", None)
    if cache is not None:
        hit = cache.get("passages.occupied_table")
        if hit is not None and hit[0] is grid.occupied:
            return hit[1]
    occ = np.asarray(grid.occupied, dtype=bool)
    h, w = occ.shape
    out = (padded(occ, 1, True).ravel(), h, w)
    if cache is not None:
        cache["passages.occupied_table"] = (grid.occupied, out)
    return out


def wall_distances(grid, x: float, y: float, angles: np.ndarray, reach: float) -> np.ndarray:
    """Distance (m) from (x, y) along each heading in ``angles`` to the first occupied cell,
    at most ``reach``; ``reach`` everywhere without a grid."""
    angles = np.asarray(angles, dtype=float)
    if grid is None:
        return np.full(angles.shape, float(reach))
    step = 0.5 * float(grid.resolution)
    t = np.arange(step, reach + step, step)
    px = x + np.cos(angles)[:, None] * t[None, :]
    py = y + np.sin(angles)[:, None] * t[None, :]
    hit = _occupied(grid, px, py)
    first = np.where(hit.any(axis=1), np.argmax(hit, axis=1), t.size)
    d = np.where(first < t.size, t[np.minimum(first, t.size - 1)] - step, reach)
    return np.minimum(d, reach)


def cut_direction(grid, cone: Cone) -> float:
    """Heading (rad, in [0, pi)) of the line from ``cone`` towards the nearest occupied cells
    within ``CUT_SEARCH_M`` (the mean axis of those within one cell of the nearest): across a
    corridor, its cross-section through the cone (the nearest wall of a straight corridor lies
    square to it). No wall near (or no grid): pi/2."""
    if grid is None:
        return math.pi / 2.0
    occ = np.asarray(grid.occupied)
    res = float(grid.resolution)
    ox, oy = float(grid.origin[0]), float(grid.origin[1])
    n = int(math.ceil(CUT_SEARCH_M / res))
    cx, cy = int(math.floor((cone.x - ox) / res)), int(math.floor((cone.y - oy) / res))
    x0, x1 = max(cx - n, 0), min(cx + n + 1, occ.shape[1])
    y0, y1 = max(cy - n, 0), min(cy + n + 1, occ.shape[0])
    if x0 >= x1 or y0 >= y1:
        return math.pi / 2.0
    iy, ix = np.nonzero(occ[y0:y1, x0:x1])
    if iy.size == 0:
        return math.pi / 2.0
    dx = ox + (ix + x0 + 0.5) * res - cone.x
    dy = oy + (iy + y0 + 0.5) * res - cone.y
    d = np.hypot(dx, dy)
    near = d <= float(d.min()) + res   # the nearest wall cells (both walls when centred)
    if d.min() > CUT_SEARCH_M:
        return math.pi / 2.0
    a2 = 2.0 * np.arctan2(dy[near], dx[near])   # an axis, not a heading: average doubled angles
    c, s2 = float(np.round(np.cos(a2).sum(), 9)), float(np.round(np.sin(a2).sum(), 9))
    if c == 0.0 and s2 == 0.0:
        return math.pi / 2.0
    return (0.5 * math.atan2(s2, c)) % math.pi


def single_cone_passages(cone: Cone, grid=None, sides: Mapping[str, Side] = DEFAULT_SIDES,
                         phi: Optional[float] = None) -> List[Passage]:
    """The two one-way halves of a single cone's cut (module doc); none for a cone with no
    side. ``phi``: the cut's heading (default :func:`cut_direction`)."""
    side = side_of(cone.colour, sides)
    if side is Side.NONE or not (math.isfinite(cone.x) and math.isfinite(cone.y)):
        return []
    if phi is None:
        phi = cut_direction(grid, cone)
    turn = 1.0 if side is Side.LEFT else -1.0   # counter-clockwise round a cone kept on the left
    out = []
    for heading in (phi, phi + math.pi):
        (reach,) = wall_distances(grid, cone.x, cone.y, np.array([heading]), CUT_REACH_M)
        end = Point2D(cone.x + reach * math.cos(heading), cone.y + reach * math.sin(heading))
        out.append(Passage(cone.point, end, wrap_angle(heading + turn * math.pi / 2.0), "single",
                           narrow=bool(reach < SINGLE_MIN_GAP_M)))
    return out


def narrow_shut(p: Passage, robot_xy: Optional[Sequence[float]]) -> bool:
    """Whether a narrow passage is closed both ways now: always, unless the robot is within
    ``NARROW_AT_M`` of it (then only the one-way rule applies, so it never closes on the robot)."""
    if not p.narrow:
        return False
    return robot_xy is None or distance_to_passage(p, float(robot_xy[0]), float(robot_xy[1])) > NARROW_AT_M


def single_cones(cones: Iterable[Cone], gates: Sequence[Gate]) -> List[Cone]:
    """The cones that belong to no gate (farther than ``SAME_CONE_M`` from every gate cone)."""
    gate_cones = [c for g in gates for c in (g.left, g.right)]
    return [c for c in cones
            if all(math.hypot(c.x - g.x, c.y - g.y) > SAME_CONE_M for g in gate_cones)]


def one_way_passages(cones: Iterable[Cone], gates: Sequence[Gate], grid=None,
                     sides: Mapping[str, Side] = DEFAULT_SIDES) -> List[Passage]:
    """Every one-way passage of the known cones and gates: the gates' doors, then the halves of
    the single cones' cuts (``grid``: where the cuts end; any object with ``occupied``,
    ``origin`` and ``resolution``, e.g. planning.maps.OccupancyGrid)."""
    gates = list(gates)
    out = [gate_passage(g) for g in gates]
    for c in single_cones(cones, gates):
        out.extend(single_cone_passages(c, grid, sides))
    return out


class PassageState:
    """Which passages are closed, with hysteresis ``margin`` (m) between calls.

    A passage is matched to one of the previous call (midpoint within ``MATCH_RADIUS_M``, the
    same kind, directions within 60 degrees), so that a cone's estimate moving a little keeps
    its state. A new passage starts closed when the robot is on its exit side.
    """

    def __init__(self, margin: float = 0.4):
        self.margin = float(margin)
        self._prev: List[Tuple[Passage, bool]] = []

    def _previous(self, p: Passage) -> Optional[bool]:
        mid = p.midpoint
        best, state = MATCH_RADIUS_M, None
        for q, closed in self._prev:
            if q.kind != p.kind or abs(wrap_angle(q.direction - p.direction)) > math.pi / 3.0:
                continue
            d = mid.distance_to(q.midpoint)
            if d < best:
                best, state = d, closed
        return state

    def update(self, passages: Sequence[Passage], robot_xy: Optional[Sequence[float]]) -> List[bool]:
        """Whether each passage is closed now, the robot at ``robot_xy`` (None: keep the
        states, new passages open)."""
        out = []
        for p in passages:
            state = self._previous(p)
            if robot_xy is not None:
                s = p.depth(float(robot_xy[0]), float(robot_xy[1]))
                if state is None:
                    state = s > 0.0
                if s > self.margin:
                    state = True
                elif s < -self.margin:
                    state = False
            if narrow_shut(p, robot_xy):
                state = True
            out.append(bool(state))
        self._prev = list(zip(passages, out))
        return out

    def reset(self) -> None:
        """Forget every state (a new map or a kidnap)."""
        self._prev = []


def distance_to_passage(p: Passage, x: float, y: float) -> float:
    """Distance (m) from (x, y) to the passage's segment a-b."""
    ax, ay, bx, by = p.a.x, p.a.y, p.b.x, p.b.y
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    f = 0.0 if den <= 0.0 else min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / den))
    return math.hypot(x - (ax + f * dx), y - (ay + f * dy))


def crosses_against(p: Passage, points: np.ndarray) -> bool:
    """Whether the polyline ``points`` ((N, 2), map frame) crosses the passage's segment
    against its direction (from its exit side to its entry side) anywhere."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return False
    ux, uy = math.cos(p.direction), math.sin(p.direction)
    depth = (pts[:, 0] - p.a.x) * ux + (pts[:, 1] - p.a.y) * uy
    back = np.flatnonzero((depth[:-1] > 0.0) & (depth[1:] <= 0.0))  # exit side -> entry side
    if back.size == 0:
        return False
    d0, d1 = depth[back], depth[back + 1]
    f = d0 / (d0 - d1)
    cx = pts[back, 0] + f * (pts[back + 1, 0] - pts[back, 0])
    cy = pts[back, 1] + f * (pts[back + 1, 1] - pts[back, 1])
    # where the step meets the passage's line: within the segment?
    tx, ty = p.b.x - p.a.x, p.b.y - p.a.y
    length2 = tx * tx + ty * ty
    along = ((cx - p.a.x) * tx + (cy - p.a.y) * ty) / max(length2, 1e-12)
    return bool(np.any((along >= 0.0) & (along <= 1.0)))


def passage_points(passages: Sequence[Passage], closed: Sequence[bool], spacing: float) -> np.ndarray:
    """Points every ``spacing`` m along the closed passages, (N, 2) map frame."""
    parts = []
    for p, shut in zip(passages, closed):
        if not shut:
            continue
        n = max(2, int(math.ceil(p.a.distance_to(p.b) / spacing)) + 1)
        f = np.linspace(0.0, 1.0, n)
        parts.append(np.column_stack([p.a.x + f * (p.b.x - p.a.x), p.a.y + f * (p.b.y - p.a.y)]))
    return np.vstack(parts) if parts else np.zeros((0, 2))

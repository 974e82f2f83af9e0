"""The bench's scenario generator: one random scenario on a map's free space.

:func:`generate_scenario` picks a start and a goal far apart and the route between them, then
places the scenario's features one after the other, each with its own placer: a reversed gate
(where closing its cross-section leaves a detour), a slalom, gates across corridors, the legal
route through them, a moving obstacle, single cones, static obstacles, kidnaps. The placers draw
from one random generator in a fixed order, so the same generator state gives the same
scenario (keep that order when changing a placer: bench seeds name scenarios). Map frame,
metres, radians.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np

from planning.freespace import STEP_M, FreeSpace, Route, block_line, make_route
from mission.bench.legality import crosses, legal_mask, legal_reachability, segment_distance
from mission.bench.placing import Placer, away_from, gate_at, sample_index, section_ends
from mission.scenario import Kidnap, Obstacle, Scenario
from planning.geometry import Pose2D, wrap_angle
from planning.rules import Cone

MAX_SPEED = 0.26  # m/s, the seed's velocity smoother: "shortest possible" time = length / this

#: The frozen scenario class mix: its name is printed with every bench table, so numbers
#: compare across versions only under the same name; change the rates (or a placer's
#: geometry) only together with a new name. Rates are per scenario, where the map leaves room.
MIX_VERSION = "issue9-3"
CLASS_MIX = {
    "reversed_gate": "35 % (only where closing its cross-section leaves a detour; the route is the detour)",
    "slalom": "70 % attempted: 3 single cones 2.8 m apart alternating sides of a straight corridor",
    "gates": "1-3 across corridors on the route, 0.9-2.5 m wide, legal along it, each on the way: "
             "closing its corridor makes the legal way at least 10 % longer (or leaves none), and on the "
             "way a robot re-plans 2, 4 and 6 m before a reversed gate",
    "person": "80 %: one crossing the route at 0.15-0.30 m/s, back and forth from near one wall to "
              "0.8 m before the other (passing room)",
    "single_cones": "0-2, 2.5 m down a straight stretch (red 30 %, orange 10 %, yellow 30 %, blue 20 %, "
                    "green 10 %)",
    "static_obstacles": "0-2 against a wall, leaving >= 1.0 m",
    "kidnaps": "0 / 1 / 2 with 45 / 45 / 10 %, 80 % of them sensed (lifted 3 s), landing where the goal "
               "stays legally reachable",
}


def mix_table() -> str:
    """The frozen mix as a Markdown table (the README's copy is checked against it)."""
    rows = [f"| {name.replace('_', ' ')} | {rate} |" for name, rate in CLASS_MIX.items()]
    return "\n".join([f"Scenario mix `{MIX_VERSION}`:", "", "| feature | rate and placement |", "|---|---|"] + rows)


#: A gate is on the way when closing its corridor lengthens the legal way start -> goal at least
#: this much (or leaves none): with a near-equal way round it, a robot that knows only the map
#: has no reason to come by the gate (issue9-1's gates_missed runs were all such gates).
ON_THE_WAY_RATIO = 1.10
#: A robot that knows only the map drives its map route until it sees a reversed gate, then
#: re-plans from there: from this far before the gate (m; the camera sees cones at 2-6 m). A
#: route gate must lie on each such re-planned way as well as on the legal route, or no robot
#: without foreknowledge of the cones could come by it (issue9-2's gates_missed runs).
DISCOVERY_BEFORE_M = (2.0, 4.0, 6.0)
DISCOVERY_NEAR_M = 0.5  # a route sample this close to a re-planned way lies on it
LEFT_COLOURS = ("red", "orange")
RIGHT_COLOURS = ("yellow", "blue")


@dataclass
class Generated:
    """A generated scenario and what the generator knows about it."""

    scenario: Scenario
    shortest_m: float  # length of the shortest legal route start -> goal (m)
    route: np.ndarray  # (M, 2) that route
    features: dict = field(default_factory=dict)  # counts: gates, reversed_gates, singles, slaloms, ...
    gate_sections: list = field(default_factory=list)  # (left_cone, right_cone, wall_a, wall_b, route_dir)
    discovery: list = field(default_factory=list)  # ways re-planned at the reversed gate (DISCOVERY_BEFORE_M)

    @property
    def shortest_time_s(self) -> float:
        return self.shortest_m / MAX_SPEED


def _r3(v: float) -> float:
    return round(float(v), 3)


def _yaw_deg_rounded(yaw: float) -> float:
    """A yaw (rad) rounded to whole degrees, so the YAML reads cleanly."""
    return wrap_angle(math.radians(round(math.degrees(yaw))))


@dataclass
class _Draft:
    """A scenario being drawn: the free space, the random generator, start and goal, the route
    (replaced when a reversed gate or the gates change it) and what the placers put so far.

    ``usable``: route samples where a feature may go (away from the reversed gate);
    ``placer``: the arc-length intervals and cone positions taken on the current route;
    ``spans``: each slalom's first and last cone (to reserve it again on a new route)."""

    fs: FreeSpace
    rng: np.random.Generator
    start_xy: np.ndarray
    goal_xy: np.ndarray
    route: Route
    cell_xy: np.ndarray  # (N, 2) centres of the coarse passable cells
    features: Counter = field(default_factory=Counter)
    cones: list[Cone] = field(default_factory=list)
    gate_sections: list = field(default_factory=list)  # (left, right, wall_a, wall_b, direction)
    obstacles: list[Obstacle] = field(default_factory=list)
    spans: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    placer: Optional[Placer] = None
    usable: Optional[np.ndarray] = None
    discovery: list[np.ndarray] = field(default_factory=list)  # re-planned ways (K, 2), see DISCOVERY_BEFORE_M

    def on_discovery_ways(self) -> np.ndarray:
        """Route samples that lie on every re-planned way (all samples when there is none)."""
        ok = np.ones(len(self.route.s), dtype=bool)
        for way in self.discovery:
            d2 = ((self.route.p[:, None, :] - way[None, :, :]) ** 2).sum(axis=2).min(axis=1)
            ok &= d2 <= DISCOVERY_NEAR_M ** 2
        return ok

    def reserve(self, k: int, half: float) -> bool:
        """Take the route interval s[k] +- half (m) when it is still free."""
        s0, s1 = self.route.s[k] - half, self.route.s[k] + half
        if not self.placer.free_interval(s0, s1):
            return False
        self.placer.intervals.append((s0, s1))
        return True

    def single_cone(self, k: int, colour: str, offset: Optional[float] = None) -> Optional[np.ndarray]:
        """A cone across sample k (offset from the corridor centre, random when None) that keeps
        room on its required passing side, or None when the corridor has none."""
        half = self.route.width[k] / 2.0
        # room on the passing side >= 0.8 m beyond the cone's base; the cone >= 0.15 m from the wall
        lo, hi = -0.35, 0.35
        if colour in LEFT_COLOURS:
            lo = max(lo, 0.8 + 0.075 - half)
        else:
            hi = min(hi, half - 0.8 - 0.075)
        lo, hi = max(lo, -(half - 0.15)), min(hi, half - 0.15)
        if lo > hi:
            return None
        o = float(self.rng.uniform(lo, hi)) if offset is None else offset
        if not lo <= o <= hi:
            return None
        return self.route.centre(k) + self.route.n[k] * o

    def far_from_cones(self, xy: np.ndarray, d: float) -> bool:
        return all(math.hypot(c.x - xy[0], c.y - xy[1]) >= d for c in self.cones)


def _pick_start_goal(fs: FreeSpace, rng: np.random.Generator, tries: int) -> _Draft:
    """Start and goal far apart on roomy cells (goal among the farthest along the way), the
    route the shortest path between them."""
    ys, xs = np.nonzero(fs.passable)
    if len(xs) == 0:
        raise ValueError("the map has no free space where the robot fits")
    cx, cy = fs.coarse_centre(xs, ys)
    roomy = fs.clearance_at(np.stack([cx, cy], axis=1)) >= 0.45
    diag = math.hypot(fs.w * fs.res, fs.h * fs.res)
    for _ in range(tries):
        i = int(rng.choice(np.nonzero(roomy)[0])) if roomy.any() else int(rng.integers(len(xs)))
        dist, prev = fs.dijkstra((int(xs[i]), int(ys[i])))
        d = dist[ys, xs]
        finite = np.isfinite(d)
        far = finite & roomy & (d >= 0.7 * np.max(d[finite])) & \
            (np.hypot(cx - cx[i], cy - cy[i]) >= 0.25 * diag)
        if far.any():
            j = int(rng.choice(np.nonzero(far)[0]))
            route = make_route(fs, fs.path_to(prev, (int(xs[j]), int(ys[j]))))
            return _Draft(fs, rng, np.array([cx[i], cy[i]]), np.array([cx[j], cy[j]]), route,
                          np.stack([cx, cy], axis=1))
    raise ValueError("found no start and goal far apart on this map")


def _place_reversed_gate(d: _Draft) -> None:
    """Maybe a reversed gate (a one-way door against the route) where closing that cross-section
    leaves a detour; the route becomes the detour."""
    fs, rng, route = d.fs, d.rng, d.route
    if not rng.random() < 0.35:
        return
    mask = route.straight & route.stable & (route.width <= 3.3) & (route.width >= 1.2)
    mask &= (route.s > 0.2 * route.length) & (route.s < 0.8 * route.length)
    for _ in range(6):
        k = sample_index(rng, mask)
        if k is None:
            break
        pos = gate_at(route, k, rng)
        if pos is None:
            mask[k] = False
            continue
        wa, wb = section_ends(route, k)
        blocked = fs.passable.copy()
        block_line(fs, blocked, wa, wb)
        dist2, prev2 = fs.dijkstra(fs.to_coarse(*d.start_xy), blocked)
        gcell = fs.to_coarse(*d.goal_xy)
        if not np.isfinite(dist2[gcell[1], gcell[0]]):
            mask[max(0, k - 15):k + 15] = False  # the only way: no reversed gate here
            continue
        left_pos, right_pos = pos  # w.r.t. the route; reversed: the left-side colour on the right
        d.cones.append(Cone(float(right_pos[0]), float(right_pos[1]), str(rng.choice(LEFT_COLOURS))))
        d.cones.append(Cone(float(left_pos[0]), float(left_pos[1]), str(rng.choice(RIGHT_COLOURS))))
        rdir = math.atan2(route.t[k][1], route.t[k][0])
        d.gate_sections.append((right_pos, left_pos, wa, wb, wrap_angle(rdir + math.pi)))
        d.features["reversed_gates"] += 1
        d.discovery = _discovery_ways(fs, route, k, blocked, gcell)
        d.route = make_route(fs, fs.path_to(prev2, gcell))
        break


def _discovery_ways(fs: FreeSpace, route: Route, k: int, blocked: np.ndarray,
                    gcell: tuple[int, int]) -> list[np.ndarray]:
    """The ways of a robot that drives the map route until DISCOVERY_BEFORE_M before the reversed
    gate at sample k, then takes the shortest way to the goal with that gate closed."""
    ways = []
    for before in DISCOVERY_BEFORE_M:
        j = int(np.searchsorted(route.s, max(0.0, route.s[k] - before)))
        src = fs.to_coarse(*route.p[j])
        if not (0 <= src[0] < blocked.shape[1] and 0 <= src[1] < blocked.shape[0] and blocked[src[1], src[0]]):
            continue
        dist, prev = fs.dijkstra(src, blocked)
        if np.isfinite(dist[gcell[1], gcell[0]]):
            ways.append(np.vstack([route.p[:j + 1], make_route(fs, fs.path_to(prev, gcell)).p]))
    return ways


def _slalom_starts(d: _Draft, gap: int) -> np.ndarray:
    """Samples where a slalom may start: each of its cones on a steady stretch of one corridor,
    the whole slalom nearly straight."""
    route = d.route
    m = len(route.s)
    ok = d.usable & route.straight & route.stable & (route.width >= 1.6) & (route.width <= 3.5)
    run_ok = np.zeros(m, dtype=bool)
    span = 2 * gap
    if m > span:
        k = np.arange(m - span)
        w = route.width
        run_ok[k] = (ok[k] & ok[k + gap] & ok[k + span]
                     & (np.maximum.reduce([w[k], w[k + gap], w[k + span]])
                        - np.minimum.reduce([w[k], w[k + gap], w[k + span]]) < 0.3)  # one corridor
                     & (np.einsum("ij,ij->i", route.t[k], route.t[k + span]) > math.cos(math.radians(25.0))))
    return run_ok


def _place_slalom(d: _Draft) -> None:
    """Maybe a slalom: 3 cones 2.8 m apart, alternating sides of the centre line."""
    rng = d.rng
    if not rng.random() < 0.7:
        return
    gap = int(round(2.8 / STEP_M))
    run_ok = _slalom_starts(d, gap)
    for _ in range(10):
        k = sample_index(rng, run_ok)
        if k is None:
            break
        run_ok[k] = False
        first_left = bool(rng.random() < 0.5)
        placed = []
        for c in range(3):
            on_left = first_left ^ (c % 2 == 1)
            colour = str(rng.choice(LEFT_COLOURS if on_left else RIGHT_COLOURS))
            xy = d.single_cone(k + c * gap, colour, offset=0.35 if on_left else -0.35)
            if xy is None:
                placed = None
                break
            placed.append((xy, colour))
        if not placed or not all(d.placer.cone_ok(xy) for xy, _ in placed):
            continue
        s0, s1 = d.route.s[k] - 1.5, d.route.s[k + 2 * gap] + 1.5
        if not d.placer.free_interval(s0, s1):
            continue
        d.placer.intervals.append((s0, s1))
        d.spans.append((placed[0][0], placed[-1][0]))
        for xy, colour in placed:
            d.cones.append(Cone(float(xy[0]), float(xy[1]), colour))
            d.placer.cones.append(xy)
        d.features["slaloms"] += 1
        break


def _on_the_way(d: _Draft, wall_a: np.ndarray, wall_b: np.ndarray) -> bool:
    """Does closing the cross-section wall_a-wall_b lengthen the legal way start -> goal (the
    gates so far in place) by at least ON_THE_WAY_RATIO, or leave none? (A section through the
    start or goal cell is on the way.)"""
    fs = d.fs
    mask = legal_mask(fs, d.gate_sections, d.features["reversed_gates"])
    src, goal = fs.to_coarse(*d.start_xy), fs.to_coarse(*d.goal_xy)
    before = fs.dijkstra(src, mask)[0][goal[1], goal[0]]
    block_line(fs, mask, wall_a, wall_b)
    if not (mask[src[1], src[0]] and mask[goal[1], goal[0]]):
        return True
    after = fs.dijkstra(src, mask)[0][goal[1], goal[0]]
    return not np.isfinite(after) or after >= ON_THE_WAY_RATIO * before


def _place_gates(d: _Draft) -> None:
    """1 to 3 gates across corridors, legal along the route, each on the way (_on_the_way) and on
    the ways re-planned at a reversed gate (DISCOVERY_BEFORE_M)."""
    rng, route = d.rng, d.route
    n_gates = int(rng.integers(1, 4))
    mask = d.usable & route.straight & route.stable & (route.width <= 3.3) & (route.width >= 1.2)
    mask &= d.on_discovery_ways()
    for _ in range(n_gates * 8):
        if d.features["gates"] >= n_gates:
            break
        k = sample_index(rng, mask)
        if k is None:
            break
        mask[k] = False
        pos = gate_at(route, k, rng)
        if pos is None:
            continue
        left_pos, right_pos = pos
        if not (d.placer.cone_ok(left_pos) and d.placer.cone_ok(right_pos)):
            continue
        wa, wb = section_ends(route, k)
        if not _on_the_way(d, wa, wb):
            continue
        if not d.reserve(k, 1.5):
            continue
        d.cones.append(Cone(float(left_pos[0]), float(left_pos[1]), str(rng.choice(LEFT_COLOURS))))
        d.cones.append(Cone(float(right_pos[0]), float(right_pos[1]), str(rng.choice(RIGHT_COLOURS))))
        d.placer.cones += [left_pos, right_pos]
        d.gate_sections.append((left_pos, right_pos, wa, wb, math.atan2(route.t[k][1], route.t[k][0])))
        d.features["gates"] += 1


def _legalise_route(d: _Draft) -> None:
    """The legal route: through the gates' gaps (flanks closed, cones kept clear of, reversed
    gates closed); a gate the legal route does not cross is taken away again."""
    fs = d.fs
    n_reversed = d.features["reversed_gates"]
    for _ in range(4):
        mask = legal_mask(fs, d.gate_sections, n_reversed)
        dist3, prev3 = fs.dijkstra(fs.to_coarse(*d.start_xy), mask)
        gcell = fs.to_coarse(*d.goal_xy)
        legal = list(range(n_reversed, len(d.gate_sections)))
        if not np.isfinite(dist3[gcell[1], gcell[0]]):
            drop = legal[-1:]  # cannot happen with gap >= 0.9 m; be safe
        else:
            d.route = make_route(fs, fs.path_to(prev3, gcell))
            drop = [g for g in legal if not crosses(d.route.p, d.gate_sections[g][0], d.gate_sections[g][1])]
        if not drop:
            break
        for g in sorted(drop, reverse=True):
            left_pos, right_pos = d.gate_sections[g][:2]
            d.cones = [c for c in d.cones if not (np.hypot(c.x - left_pos[0], c.y - left_pos[1]) < 1e-9
                                                  or np.hypot(c.x - right_pos[0], c.y - right_pos[1]) < 1e-9)]
            del d.gate_sections[g]
            d.features["gates"] -= 1


def _reserve_cone_features(d: _Draft) -> None:
    """A fresh placer on the (legal) route with the gates and slaloms reserved on it; usable
    samples away from the reversed gates."""
    route = d.route
    n_reversed = d.features["reversed_gates"]
    d.placer = Placer(route, reserved=[np.array([c.x, c.y]) for c in d.cones])
    for left_pos, right_pos, *_ in d.gate_sections[n_reversed:]:
        k = int(np.argmin(np.hypot(*(route.p - (left_pos + right_pos) / 2.0).T)))
        d.placer.intervals.append((route.s[k] - 1.5, route.s[k] + 1.5))
    for a, b in d.spans:
        ka = int(np.argmin(np.hypot(*(route.p - a).T)))
        kb = int(np.argmin(np.hypot(*(route.p - b).T)))
        d.placer.intervals.append((route.s[min(ka, kb)] - 1.5, route.s[max(ka, kb)] + 1.5))
    d.usable = away_from(route, [c for sec in d.gate_sections[:n_reversed] for c in sec[:2]])


PERSON_SPEED_MAX = 0.30  # m/s: people walk at most this fast (feasible scenarios, issue 9)
PASSING_ROOM_M = 0.8  # a person's path leaves this much free between its far end and the wall


def _place_moving_obstacle(d: _Draft) -> None:
    """Maybe a person crossing the route, ping-pong from near one wall to a point that leaves
    ``PASSING_ROOM_M`` free before the other wall (room for the robot to pass), at 0.15 to
    ``PERSON_SPEED_MAX`` m/s."""
    rng, route = d.rng, d.route
    if not rng.random() < 0.8:
        return
    mask = d.usable & route.stable & (route.width >= 1.8)
    for _ in range(12):
        k = sample_index(rng, mask)
        if k is None:
            break
        mask[k] = False
        r = float(rng.uniform(0.15, 0.3))
        half = min(route.width[k] / 2.0, 2.5) - r - 0.15
        far = route.width[k] / 2.0 - PASSING_ROOM_M - r  # b's offset beyond the centre, towards -n
        if half + far < 0.2:
            continue
        a = route.centre(k) + route.n[k] * half
        b = route.centre(k) - route.n[k] * min(far, half)
        seg_mid = (a + b) / 2.0
        if not d.far_from_cones(seg_mid, half + r + 0.6) or min(np.hypot(*(seg_mid - d.start_xy)),
                                                                np.hypot(*(seg_mid - d.goal_xy))) < half + 2.0:
            continue
        if not d.reserve(k, 1.5):
            continue
        d.obstacles.append(Obstacle(circle=(_r3(a[0]), _r3(a[1]), _r3(r)), path=((_r3(b[0]), _r3(b[1])),),
                                    speed=_r3(rng.uniform(0.15, PERSON_SPEED_MAX))))
        d.features["moving_obstacles"] += 1
        d.placer.cones.append(seg_mid)  # no cone placed later comes close to its track
        break


SEEN_AHEAD_M = 2.5  # a single cone stands this far down a straight stretch: the camera sees it coming


def _straight_before(route: Route, metres: float) -> np.ndarray:
    """Route samples with a straight stretch of at least ``metres`` before them (a cone there
    comes into the camera's view before the robot reaches it, not round a corner)."""
    n = max(1, int(round(metres / STEP_M)))
    ok = route.straight.copy()
    for off in range(1, n + 1):
        ok[off:] &= route.straight[:-off]
        ok[:off] = False
    return ok


def _place_single_cones(d: _Draft) -> None:
    """0 to 2 single cones, each with room on its required passing side, down a straight
    stretch of the route (``SEEN_AHEAD_M``)."""
    rng, route = d.rng, d.route
    for _ in range(int(rng.integers(0, 3))):
        mask = (d.usable & route.straight & route.stable & (route.width >= 1.4) & (route.width <= 3.5)
                & _straight_before(route, SEEN_AHEAD_M))
        for _ in range(8):
            k = sample_index(rng, mask)
            if k is None:
                break
            mask[k] = False
            colour = str(rng.choice(LEFT_COLOURS + RIGHT_COLOURS + ("green",), p=[0.3, 0.1, 0.3, 0.2, 0.1]))
            xy = d.single_cone(k, colour if colour != "green" else "red")
            if xy is None or not d.placer.cone_ok(xy) or not d.reserve(k, 1.5):
                continue
            d.cones.append(Cone(float(xy[0]), float(xy[1]), colour))
            d.placer.cones.append(xy)
            d.features["single_cones"] += 1
            break


def _static_obstacle_ok(d: _Draft, c: np.ndarray, r: float) -> bool:
    """A static obstacle (centre c, radius r) away from cones, start, goal and moving tracks."""
    if not d.far_from_cones(c, r + 1.0) or np.hypot(*(c - d.start_xy)) < 1.5 or np.hypot(*(c - d.goal_xy)) < 1.5:
        return False
    return not any(segment_distance(c, np.array(o.circle[:2]), np.array(o.path[0])) < r + o.circle[2] + 1.0
                   for o in d.obstacles if o.moving)


def _place_static_obstacles(d: _Draft) -> None:
    """0 to 2 static obstacles (discs or boxes) against a wall of the route, leaving >= 1.0 m."""
    rng, route = d.rng, d.route
    for _ in range(int(rng.integers(0, 3))):
        mask = d.usable & route.stable & (route.width >= 1.6)
        for _ in range(8):
            k = sample_index(rng, mask)
            if k is None:
                break
            mask[k] = False
            r = float(rng.uniform(0.15, 0.35))
            w = route.width[k]
            if w - 2 * r - 0.05 < 1.0:
                continue
            side = 1.0 if rng.random() < 0.5 else -1.0
            c = route.centre(k) + route.n[k] * side * (w / 2.0 - r - 0.05)
            if not _static_obstacle_ok(d, c, r) or not d.reserve(k, 1.0):
                continue
            if rng.random() < 0.5:
                d.obstacles.append(Obstacle(circle=(_r3(c[0]), _r3(c[1]), _r3(r))))
            else:
                d.obstacles.append(Obstacle(box=(_r3(c[0] - r), _r3(c[1] - r), _r3(c[0] + r), _r3(c[1] + r))))
            d.features["static_obstacles"] += 1
            break


def _keep_goal_reachable(d: _Draft) -> Callable[[np.ndarray, np.ndarray], bool]:
    """The legal reachability test; static obstacles are dropped when they closed the way."""
    reach = legal_reachability(d.fs, d.gate_sections, d.obstacles)
    if not reach(d.start_xy, d.goal_xy):
        d.obstacles = [o for o in d.obstacles if o.moving]
        d.features["static_obstacles"] = 0
        reach = legal_reachability(d.fs, d.gate_sections, d.obstacles)
    return reach


def _landing_test(d: _Draft, reach: Callable[[np.ndarray, np.ndarray], bool]) -> Callable[[np.ndarray], bool]:
    """May a kidnap set the robot down at xy? Roomy, clear of cones and obstacles, the goal
    still legally reachable from there."""
    moving_segs = [(np.array(o.circle[:2]), np.array(o.path[0]), o.circle[2]) for o in d.obstacles if o.moving]

    def landing_ok(xy: np.ndarray) -> bool:
        # 2 m from cones: the relocalize circle after a sensed kidnap stays out of their pass range
        if d.fs.clearance_at(xy)[0] < 0.45 or not d.far_from_cones(xy, 2.0):
            return False
        for o in d.obstacles:
            if o.moving:
                continue
            ox, oy = o.position_at(0.0)
            rr = o.circle[2] if o.circle is not None else 0.5 * math.hypot(o.box[2] - o.box[0], o.box[3] - o.box[1])
            if math.hypot(xy[0] - ox, xy[1] - oy) < rr + 1.0:
                return False
        for a, b, rr in moving_segs:
            if segment_distance(xy, a, b) < rr + 1.5:
                return False
        return bool(np.hypot(*(xy - d.goal_xy)) >= 2.0) and reach(xy, d.goal_xy)
    return landing_ok


def _place_kidnaps(d: _Draft, n_kid: int, landing_ok: Callable[[np.ndarray], bool]) -> list[Kidnap]:
    """``n_kid`` kidnaps at least 30 s apart to random free poses (on the route or anywhere)."""
    rng, route = d.rng, d.route
    kidnaps: list[Kidnap] = []
    t_route = route.length / MAX_SPEED
    t_next = 20.0
    for _ in range(n_kid):
        t_hi = max(t_next + 5.0, 0.6 * t_route)
        at = round(float(rng.uniform(t_next, t_hi)), 1)
        for _ in range(30):
            if rng.random() < 0.5:
                k = int(rng.integers(0, len(route.s)))
                xy = route.centre(k) + route.n[k] * float(rng.uniform(-0.3, 0.3))
            else:
                q = int(rng.integers(len(d.cell_xy)))
                xy = d.cell_xy[q] + rng.uniform(-0.04, 0.04, 2)
            if landing_ok(xy):
                yaw = _yaw_deg_rounded(float(rng.uniform(-math.pi, math.pi)))
                kidnaps.append(Kidnap(at=at, to=Pose2D(_r3(xy[0]), _r3(xy[1]), yaw),
                                      sensed=bool(rng.random() < 0.8), lift_s=3.0))
                d.features["kidnaps"] += 1
                break
        t_next = at + 30.0
    return kidnaps


def _finish(d: _Draft, kidnaps: list[Kidnap], map_path: Optional[Union[str, Path]], seed: int) -> Generated:
    """The scenario: start heading along the route +- 60 deg, goal heading along its end,
    positions rounded to mm, the time limit from the route length and the kidnaps."""
    route = d.route
    start_dir = math.atan2(route.t[0][1], route.t[0][0])
    start = Pose2D(_r3(d.start_xy[0]), _r3(d.start_xy[1]),
                   _yaw_deg_rounded(start_dir + float(d.rng.uniform(-math.pi / 3, math.pi / 3))))
    goal_dir = math.atan2(route.t[-1][1], route.t[-1][0])
    goal = Pose2D(_r3(d.goal_xy[0]), _r3(d.goal_xy[1]), _yaw_deg_rounded(goal_dir))
    cones = [Cone(_r3(c.x), _r3(c.y), c.colour) for c in d.cones]
    t_route = route.length / MAX_SPEED
    time_limit = float(round(max(300.0, 4.0 * t_route + 120.0 * (1 + len(kidnaps))), -1))
    scenario = Scenario(start=start, goal=goal, map_path=Path(map_path).resolve() if map_path else None,
                        cones=cones, obstacles=d.obstacles, kidnaps=kidnaps, time_limit=time_limit, seed=int(seed))
    return Generated(scenario, route.length, route.p, dict(d.features), d.gate_sections, d.discovery)


def scenario_seed(base_seed: int, index: int) -> int:
    """The simulator seed of a batch's run ``index`` (generator seed ``base_seed``)."""
    return int(base_seed) * 1000 + int(index)


def generate_scenario(grid: Any, map_path: Optional[Union[str, Path]], rng: np.random.Generator,
                      seed: int = 0, fs: Optional[FreeSpace] = None, tries: int = 20) -> Generated:
    """One random scenario on ``grid`` (see the package docstring). Deterministic given ``rng``:
    the placers below draw from it in this order."""
    d = _pick_start_goal(fs or FreeSpace(grid), rng, tries)
    _place_reversed_gate(d)
    d.placer = Placer(d.route, reserved=[np.array([c.x, c.y]) for c in d.cones])
    d.usable = away_from(d.route, [np.array([c.x, c.y]) for c in d.cones])
    _place_slalom(d)
    _place_gates(d)
    _legalise_route(d)
    _reserve_cone_features(d)
    _place_moving_obstacle(d)
    _place_single_cones(d)
    _place_static_obstacles(d)
    reach = _keep_goal_reachable(d)
    n_kid = int(rng.choice([0, 1, 2], p=[0.45, 0.45, 0.1]))
    kidnaps = _place_kidnaps(d, n_kid, _landing_test(d, reach))
    return _finish(d, kidnaps, map_path, seed)

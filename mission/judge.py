"""The judge of a run (shared/SPEC.md section 1): cone passes, rule violations, gates, contact.

It uses only the TRUE trajectory (``t, x, y, yaw``: map frame, s, m, rad), the scenario and
the map, so any run folder can be judged after the fact (``cone-mission judge DIR``).

Passing a cone: the cone goes from ahead of the robot to behind it, "ahead" measured along
the direction of MOTION (not yaw), while it is within 1.5 m; its side at that moment is the
sign of ``cross(direction, cone - robot)`` (positive = left). The motion direction comes from
the translational path only: samples without translation (pure rotation, standing still) are
dropped, and the ahead/behind state is reset at cusps (the direction of motion turning by
more than 60 degrees at one point: a turn in place or a reversal), so rotation passes nothing.
Likewise a crossing made mostly by turning, not by moving on, is no pass: when the cone is
more than two turning radii to the side (the relocalize manoeuvre's 0.2 m circle sweeps every
cone around it from ahead to behind without going past any).

Gates are the cone pairs of :func:`planning.rules.make_gate` (each cone in at most one gate,
narrowest pairs first). A gate is passed when the robot's centre crosses the segment between
its cones along the gate's direction (``gates_passed`` counts distinct gates, not crossings);
the gates on the route are those the shortest legal route passes through
(:mod:`mission.route`): ``gates_total`` from the start; after a kidnap the route from its
landing pose must be completed, and gates of earlier routes on neither it nor passed are
``gates_skipped_by_kidnap``; ``gates_missed`` lists the route's gates not passed; crossing it against that direction breaks both cones'
rules through the cone rule, and going around a gate outside breaks one.

Contact: the robot disc (radius 0.17 m, plus 1 mm: touching counts) overlapping an occupied
map cell (a square), a cone
(base radius 0.075 m), a static obstacle of the scenario or a moving obstacle (positions from
``obstacles.csv``, else computed from the scenario). Contacts are counted as episodes: runs of
consecutive samples in contact with anything. A step longer than 0.5 m is a kidnap's
teleport: no motion, so nothing is passed or crossed along it.

A run folder is **incomplete** (SPEC section 1) when its summary.json is missing or says
``reason: interrupted``, or its trajectory has no sample: the judge then says so instead of
calling it clean (``cone-mission judge`` exits 3). The run's ``summary.json`` records the
checksum of the map it ran on (``map_sha256``, :func:`map_checksum`); a folder judged against
a map that differs from it is refused (a bad folder), since walls of another map would be
counted.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from planning.errors import InputError
from mission.scenario import Scenario, bundled_map_path, load_scenario
from planning.distance import distance_transform
from planning.rules import CONE_BASE_RADIUS_M, DEFAULT_SIDES, Cone, Gate, Side, make_gate, side_of

ROBOT_RADIUS_M = 0.17
PASS_RADIUS_M = 1.5
CUSP_ANGLE_RAD = math.radians(60.0)
MIN_STEP_M = 0.01  # translational resolution of the motion direction
HYSTERESIS_M = 0.005  # the ahead/behind state flips only beyond this distance
JUMP_M = 0.5  # one step longer than this is a teleport (kidnap), not motion
TURN_RATIO = 2.0  # a crossing with the cone beyond this many turning radii is made by turning
# touching counts as contact: the simulator stops a blocked robot where its disc first touches
# (a gap of micrometres), and that contact ended the run (collision_stop)
TOUCH_M = 1e-3

TRAJECTORY_HEADER = "t,x,y,yaw"
OBSTACLES_HEADER = "t,id,x,y,r"


@dataclass
class Verdict:
    """The judge's findings. ``events`` are dicts with ``t`` (sim s) and ``type`` in
    ``cone_pass`` | ``violation`` | ``gate_passed`` | ``gate_reversed`` | ``contact``,
    each with ``source: "judge"``, in time order."""

    collisions: int
    cone_violations: int
    gates_passed: int
    events: list[dict] = field(default_factory=list)
    passes: int = 0
    gates_reversed: int = 0
    gates: list[Gate] = field(default_factory=list)
    incomplete: Optional[str] = None  # why the run is incomplete (interrupted, empty), or None
    gates_total: int = 0
    gates_skipped_by_kidnap: int = 0
    gates_missed: list[int] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        """A complete run with no rule violation and no contact."""
        return self.incomplete is None and self.collisions == 0 and self.cone_violations == 0

    @property
    def all_gates_passed(self) -> bool:
        """Every gate on the route passed (gates skipped by a kidnap excepted)."""
        return not self.gates_missed

    def to_dict(self) -> dict:
        return {
            "clean": self.clean,
            "complete": self.incomplete is None,
            "incomplete": self.incomplete,
            "collisions": self.collisions,
            "cone_violations": self.cone_violations,
            "gates_passed": self.gates_passed,
            "gates_total": self.gates_total,
            "gates_skipped_by_kidnap": self.gates_skipped_by_kidnap,
            "gates_missed": self.gates_missed,
            "gates_reversed": self.gates_reversed,
            "passes": self.passes,
            "gates": [{"left": [g.left.x, g.left.y, g.left.colour],
                       "right": [g.right.x, g.right.y, g.right.colour],
                       "width_m": round(g.width, 4),
                       "direction_deg": round(math.degrees(g.direction), 2)} for g in self.gates],
            "events": self.events,
        }


# ------------------------------------------------------------------------------- gates
def pair_gates(cones: Sequence[Cone], sides: Mapping[str, Side] = DEFAULT_SIDES) -> list[tuple[int, int, Gate]]:
    """Pair cones into gates (planning.rules.make_gate), narrowest first, each cone once.

    Returns ``(left_index, right_index, gate)`` with indices into ``cones``.
    """
    candidates = []
    for i in range(len(cones)):
        for j in range(i + 1, len(cones)):
            gate = make_gate(cones[i], cones[j], sides)
            if gate is not None:
                li, ri = (i, j) if gate.left is cones[i] else (j, i)
                candidates.append((gate.width, li, ri, gate))
    candidates.sort(key=lambda c: (c[0], c[1], c[2]))
    used: set[int] = set()
    gates = []
    for _, li, ri, gate in candidates:
        if li in used or ri in used:
            continue
        used.update((li, ri))
        gates.append((li, ri, gate))
    return gates


# ------------------------------------------------------------------------------- passes
def split_at_jumps(traj: np.ndarray, jump_m: float = JUMP_M) -> list[np.ndarray]:
    """Split a trajectory where one step is longer than ``jump_m`` (a kidnap's teleport)."""
    if len(traj) < 2:
        return [traj] if len(traj) else []
    steps = np.hypot(np.diff(traj[:, 1]), np.diff(traj[:, 2]))
    cuts = np.nonzero(steps > jump_m)[0] + 1
    return [p for p in np.split(traj, cuts) if len(p)]


def _translational_path(traj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples at least MIN_STEP_M apart (pure rotation and standing still dropped)."""
    xy = traj[:, 1:3]
    keep = [0]
    last = xy[0]
    for i in range(1, len(xy)):
        p = xy[i]
        if (p[0] - last[0]) ** 2 + (p[1] - last[1]) ** 2 >= MIN_STEP_M * MIN_STEP_M:
            keep.append(i)
            last = p
    idx = np.asarray(keep)
    return traj[idx, 0], xy[idx]


def _runs(q: np.ndarray) -> list[tuple[int, int]]:
    """Split the path's node indices into runs [a, b] at cusps (direction turning > 60 deg)."""
    m = len(q)
    if m < 2:
        return []
    d = np.diff(q, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    cosang = np.einsum("ij,ij->i", u[:-1], u[1:])  # at interior nodes 1..m-2
    cusps = (np.nonzero(cosang < math.cos(CUSP_ANGLE_RAD))[0] + 1).tolist()
    runs, a = [], 0
    for c in cusps:
        runs.append((a, c))
        a = c
    runs.append((a, m - 1))
    return [(a, b) for a, b in runs if b > a]


def _cone_passes(tq: np.ndarray, q: np.ndarray, cones: Sequence[Cone],
                 sides: Mapping[str, Side]) -> list[dict]:
    events: list[dict] = []
    if not cones or len(q) < 2:
        return events
    c = np.array([[cone.x, cone.y] for cone in cones])  # (K, 2)
    for a, b in _runs(q):
        qr = q[a:b + 1]
        tr = tq[a:b + 1]
        d = np.diff(qr, axis=0)
        u = d / np.linalg.norm(d, axis=1)[:, None]  # segment directions (n-1, 2)
        v = np.empty_like(qr)  # node directions: mean of the adjacent segments
        v[0], v[-1] = u[0], u[-1]
        if len(u) > 1:
            mid = u[:-1] + u[1:]
            v[1:-1] = mid / np.linalg.norm(mid, axis=1)[:, None]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(d, axis=1))])
        rel = c[None, :, :] - qr[:, None, :]  # (n, K, 2)
        f = np.einsum("nkj,nj->nk", rel, v)  # ahead distance (n, K)
        state = np.where(f > HYSTERESIS_M, 1, np.where(f < -HYSTERESIS_M, -1, 0))
        for k in range(len(cones)):
            s = state[:, k]
            nz = np.nonzero(s)[0]
            if len(nz) < 2:
                continue
            flips = nz[1:][(s[nz[:-1]] == 1) & (s[nz[1:]] == -1)]
            for j1 in flips:
                # the zero crossing of f between the last node ahead (f > 0) and the next
                fk = f[:j1 + 1, k]
                j0 = int(np.nonzero(fk > 0.0)[0][-1])
                j0 = min(j0, j1 - 1)
                f0, f1 = fk[j0], f[j0 + 1, k]
                alpha = f0 / (f0 - f1) if f0 != f1 else 0.0
                p = qr[j0] + alpha * (qr[j0 + 1] - qr[j0])
                t = float(tr[j0] + alpha * (tr[j0 + 1] - tr[j0]))
                dirn = u[j0]
                off = c[k] - p
                dist = float(math.hypot(off[0], off[1]))
                if dist > PASS_RADIUS_M:
                    continue
                cross = float(dirn[0] * off[1] - dirn[1] * off[0])
                # turning radius around the crossing (+-2 nodes): a crossing made by turning
                # rather than by moving on (the cone farther out than TURN_RATIO radii) passes nothing
                a_, b_ = max(j0 - 2, 0), min(j0 + 3, len(qr) - 1)
                turn = abs(math.atan2(v[a_, 0] * v[b_, 1] - v[a_, 1] * v[b_, 0], float(v[a_] @ v[b_])))
                if turn > 1e-9 and abs(cross) > TURN_RATIO * (arc[b_] - arc[a_]) / turn:
                    continue
                side = Side.LEFT if cross >= 0.0 else Side.RIGHT
                rule = side_of(cones[k].colour, sides)
                legal = rule is Side.NONE or rule is side
                ev = {"t": round(t, 4), "type": "cone_pass", "source": "judge", "cone": k,
                      "colour": cones[k].colour, "side": side.value, "required": rule.value,
                      "legal": legal, "distance_m": round(dist, 4),
                      "x": round(float(p[0]), 4), "y": round(float(p[1]), 4)}
                events.append(ev)
                if not legal:
                    events.append({**ev, "type": "violation"})
    return events


def _gate_crossings(traj: np.ndarray, gates: list[tuple[int, int, Gate]]) -> list[dict]:
    events: list[dict] = []
    if len(traj) < 2:
        return events
    xy = traj[:, 1:3]
    t = traj[:, 0]
    for gi, (li, ri, gate) in enumerate(gates):
        mid = np.array([gate.midpoint.x, gate.midpoint.y])
        n = np.array([math.cos(gate.direction), math.sin(gate.direction)])  # legal direction
        along = np.array([gate.left.x - gate.right.x, gate.left.y - gate.right.y]) / gate.width
        s = (xy - mid) @ n
        forward = (s[:-1] < 0.0) & (s[1:] >= 0.0)
        backward = (s[:-1] >= 0.0) & (s[1:] < 0.0)
        for j in np.nonzero(forward | backward)[0]:
            alpha = s[j] / (s[j] - s[j + 1])
            p = xy[j] + alpha * (xy[j + 1] - xy[j])
            lateral = float((p - mid) @ along)
            if abs(lateral) > gate.width / 2.0:
                continue  # crossed the gate's line outside the cones
            legal = bool(forward[j])
            events.append({"t": round(float(t[j] + alpha * (t[j + 1] - t[j])), 4),
                           "type": "gate_passed" if legal else "gate_reversed", "source": "judge",
                           "gate": gi, "cones": [li, ri],
                           "x": round(float(p[0]), 4), "y": round(float(p[1]), 4)})
    return events


# ------------------------------------------------------------------------------- contact
def _wall_contact(xy: np.ndarray, grid: Any, radius: float) -> np.ndarray:
    """Per sample: does the disc overlap an occupied cell (exact disc-square test)?"""
    out = np.zeros(len(xy), dtype=bool)
    occ = np.asarray(grid.occupied, dtype=bool)
    if not occ.any() or len(xy) == 0:
        return out
    res = float(grid.resolution)
    ox, oy = float(grid.origin[0]), float(grid.origin[1])
    h, w = occ.shape
    # distance (cells) from each cell centre to the nearest occupied cell centre
    edt = distance_transform(np.where(occ, 0, 255).astype(np.uint8))
    ix = np.floor((xy[:, 0] - ox) / res).astype(np.int64)
    iy = np.floor((xy[:, 1] - oy) / res).astype(np.int64)
    inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
    near = np.zeros(len(xy), dtype=bool)
    near[inside] = edt[iy[inside], ix[inside]] * res - math.sqrt(2.0) * res < radius
    # a sample outside the grid is checked against the cells at the border
    near |= ~inside
    half = res / 2.0
    span = int(math.ceil(radius / res)) + 1
    for i in np.nonzero(near)[0]:
        x0, x1 = max(ix[i] - span, 0), min(ix[i] + span + 1, w)
        y0, y1 = max(iy[i] - span, 0), min(iy[i] + span + 1, h)
        if x0 >= x1 or y0 >= y1:
            continue
        cy, cx = np.nonzero(occ[y0:y1, x0:x1])
        if len(cx) == 0:
            continue
        px = ox + (cx + x0 + 0.5) * res
        py = oy + (cy + y0 + 0.5) * res
        dx = np.maximum(np.abs(xy[i, 0] - px) - half, 0.0)
        dy = np.maximum(np.abs(xy[i, 1] - py) - half, 0.0)
        out[i] = bool(np.any(dx * dx + dy * dy < radius * radius))
    return out


def _moving_tracks(t: np.ndarray, scenario: Scenario,
                   obstacles_track: Optional[np.ndarray]) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """(id, x(t), y(t), r(t)) per moving obstacle at the trajectory's times."""
    tracks = []
    if obstacles_track is not None and len(obstacles_track):
        ot = np.asarray(obstacles_track, dtype=float)
        for oid in np.unique(ot[:, 1]):
            rows = ot[ot[:, 1] == oid]
            rows = rows[np.argsort(rows[:, 0], kind="stable")]
            tracks.append((int(oid), np.interp(t, rows[:, 0], rows[:, 2]),
                           np.interp(t, rows[:, 0], rows[:, 3]), np.interp(t, rows[:, 0], rows[:, 4])))
        return tracks
    if obstacles_track is None:
        for oid, ob in enumerate(scenario.obstacles):
            if ob.moving:
                pos = np.array([ob.position_at(float(ti)) for ti in t]).reshape(-1, 2)
                tracks.append((oid, pos[:, 0], pos[:, 1], np.full(len(t), ob.circle[2])))
    return tracks


def _contacts(traj: np.ndarray, scenario: Scenario, grid: Any,
              obstacles_track: Optional[np.ndarray], radius: float) -> tuple[int, list[dict]]:
    radius = radius + TOUCH_M
    n = len(traj)
    t, xy = traj[:, 0], traj[:, 1:3]
    what: list[tuple[str, np.ndarray]] = []
    if grid is not None:
        what.append(("wall", _wall_contact(xy, grid, radius)))
    for k, cone in enumerate(scenario.cones):
        d = np.hypot(xy[:, 0] - cone.x, xy[:, 1] - cone.y)
        what.append((f"cone {k}", d < radius + CONE_BASE_RADIUS_M))
    for k, ob in enumerate(scenario.obstacles):
        if ob.box is not None:
            x0, y0, x1, y1 = ob.box
            dx = np.maximum(np.maximum(x0 - xy[:, 0], xy[:, 0] - x1), 0.0)
            dy = np.maximum(np.maximum(y0 - xy[:, 1], xy[:, 1] - y1), 0.0)
            what.append((f"obstacle {k}", dx * dx + dy * dy < radius * radius))
        elif not ob.moving:
            cx, cy, r = ob.circle
            what.append((f"obstacle {k}", np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) < radius + r))
    for oid, mx, my, mr in _moving_tracks(t, scenario, obstacles_track):
        what.append((f"moving {oid}", np.hypot(xy[:, 0] - mx, xy[:, 1] - my) < radius + mr))
    if not what or n == 0:
        return 0, []
    hits = np.vstack([w for _, w in what])
    any_hit = hits.any(axis=0)
    edges = np.diff(np.concatenate(([0], any_hit.astype(np.int8), [0])))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    events = []
    for s, e in zip(starts, ends):
        names = [name for (name, _), row in zip(what, hits) if row[s:e].any()]
        events.append({"t": round(float(t[s]), 4), "type": "contact", "source": "judge",
                       "t_end": round(float(t[e - 1]), 4), "with": names,
                       "x": round(float(xy[s, 0]), 4), "y": round(float(xy[s, 1]), 4)})
    return len(events), events


# ------------------------------------------------------------------------------- API
def route_gates(scenario: Scenario, grid: Any, gates: Sequence[Gate], until: float) -> tuple[list, list]:
    """Gate indices on the shortest legal route from the start, and from the landing pose of
    the last kidnap before sim time ``until`` (the same list when there was none)."""
    if not gates or grid is None:
        return [], []
    from mission.route import RouteGates
    rg = RouteGates(grid, gates, scenario.obstacles)
    goal = (scenario.goal.x, scenario.goal.y)
    first = rg.on_route((scenario.start.x, scenario.start.y), goal) or []
    routes = [first]
    for k in sorted(scenario.kidnaps, key=lambda k: k.at):
        if k.at <= until:
            routes.append(rg.on_route((k.to.x, k.to.y), goal) or [])
    return routes, routes[-1]


def judge_run(trajectory: np.ndarray, scenario: Scenario, grid: Any,
              obstacles_track: Optional[np.ndarray] = None,
              sides: Mapping[str, Side] = DEFAULT_SIDES,
              robot_radius: float = ROBOT_RADIUS_M) -> Verdict:
    """Judge a true trajectory (N, 4: t, x, y, yaw) against the scenario's cones and the map.

    ``grid``: an OccupancyGrid (planning.maps) or None to skip walls. ``obstacles_track``:
    (M, 5: t, id, x, y, r) moving obstacle positions; None computes them from the scenario,
    an empty array means there were none.
    """
    traj = np.asarray(trajectory, dtype=float).reshape(-1, 4)
    gates = pair_gates(scenario.cones, sides)
    events: list[dict] = []
    for piece in split_at_jumps(traj):  # a kidnap's teleport is no motion: judge each piece alone
        tq, q = _translational_path(piece)
        events += _cone_passes(tq, q, scenario.cones, sides)
        events += _gate_crossings(piece, gates)
    collisions, contact_events = _contacts(traj, scenario, grid, obstacles_track, robot_radius)
    events += contact_events
    events.sort(key=lambda e: e["t"])  # stable: same-time events keep their kind order
    passed = {e["gate"] for e in events if e["type"] == "gate_passed"}
    until = float(traj[-1, 0]) if len(traj) else 0.0
    routes, final = route_gates(scenario, grid, [g for _, _, g in gates], until)
    earlier = set().union(*routes[:-1]) if len(routes) > 1 else set()
    skipped = earlier - set(final) - passed
    return Verdict(
        collisions=collisions,
        cone_violations=sum(1 for e in events if e["type"] == "violation"),
        gates_passed=len(passed),
        events=events,
        passes=sum(1 for e in events if e["type"] == "cone_pass"),
        gates_reversed=sum(1 for e in events if e["type"] == "gate_reversed"),
        gates=[g for _, _, g in gates],
        gates_total=len(routes[0]) if routes else 0,
        gates_skipped_by_kidnap=len(skipped),
        gates_missed=sorted(set(final) - passed),
    )


def _bad_row(body: str, ncol: int, first_line: int = 2) -> Optional[tuple[int, str]]:
    """The first row of ``body`` (CSV text after the header) that is not ``ncol`` numbers:
    (line number in the file, what is wrong), or None."""
    for number, row in enumerate(body.splitlines(), start=first_line):
        if not row.strip():
            continue
        cells = row.split(",")
        if len(cells) != ncol:
            return number, (f"expected {ncol} comma-separated values, got {len(cells)}"
                            + (" (a truncated row?)" if len(cells) < ncol else ""))
        for cell in cells:
            try:
                float(cell)
            except ValueError:
                return number, f"{cell.strip()[:20]!r} is not a number"
    return None


def read_csv_table(path: Path, header: str, required: bool = True,
                   drop_partial_last: bool = False) -> Optional[np.ndarray]:
    """Read a run folder CSV with the given exact header into a float array (rows, cols).

    ``drop_partial_last``: a last line without its newline (a run killed while writing it)
    is dropped instead of being an error. Errors name the file and the line.
    """
    ncol = len(header.split(","))
    if not path.is_file():
        if required:
            raise InputError("missing file", file=str(path))
        return None
    try:
        with open(path, "r", encoding="utf-8") as fh:
            first = fh.readline().strip()
            body = fh.read()
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", file=str(path)) from None
    if first != header:
        raise InputError(f"bad header {first!r} (expected {header!r})", file=str(path), line=1,
                         field="header")
    if drop_partial_last and body and not body.endswith("\n"):
        body = body[:body.rfind("\n") + 1]
    if not body.strip():
        return np.zeros((0, ncol))
    bad = _bad_row(body, ncol)
    if bad is not None:
        raise InputError(bad[1], file=str(path), line=bad[0])
    data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2)
    if not np.all(np.isfinite(data)):
        row = int(np.nonzero(~np.all(np.isfinite(data), axis=1))[0][0])
        raise InputError("non-finite value", file=str(path), line=row + 2)
    return data


def map_checksum(grid: Any) -> str:
    """SHA-256 (hex) of a map as loaded: resolution, origin, size and every cell's occupancy
    (planning.maps.OccupancyGrid), so the same map gives the same checksum wherever it lies."""
    h = hashlib.sha256()
    h.update(f"{float(grid.resolution)!r},{float(grid.origin[0])!r},{float(grid.origin[1])!r},"
             f"{grid.width},{grid.height};".encode())
    h.update(np.ascontiguousarray(np.asarray(grid.occupancy, dtype=np.int8)).tobytes())
    return h.hexdigest()


def _read_summary(run_dir: Path) -> Optional[dict]:
    path = run_dir / "summary.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise InputError(f"not valid JSON ({str(err).splitlines()[0]})", file=str(path)) from None
    if not isinstance(data, dict):
        raise InputError("expected a JSON object", file=str(path))
    return data


def judge_folder(run_dir: Union[str, Path], sides: Mapping[str, Side] = DEFAULT_SIDES) -> Verdict:
    """Judge a run folder (SPEC section 3): scenario.yaml, trajectory.csv, obstacles.csv, and
    summary.json to tell an incomplete run (missing summary, ``reason: interrupted``, no
    trajectory sample: ``Verdict.incomplete`` says why) and to check the map's checksum.

    Raises a ValueError with ``one_line()`` (InputError, ScenarioError, MapError) on a bad
    folder, also when the map differs from the one the run was recorded on.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("not a run folder (no such directory)", file=str(run_dir))
    scenario = load_scenario(run_dir / "scenario.yaml") if (run_dir / "scenario.yaml").is_file() else None
    if scenario is None:
        raise InputError("missing file", file=str(run_dir / "scenario.yaml"))
    summary = _read_summary(run_dir)
    incomplete = None
    if summary is None:
        incomplete = "no summary.json: the run did not finish"
    elif summary.get("reason") == "interrupted":
        incomplete = "the run was interrupted (summary.json: reason interrupted)"
    from planning.maps import load_map
    map_path = scenario.map_path if scenario.map_path is not None else bundled_map_path()
    grid = load_map(map_path)
    recorded = (summary or {}).get("map_sha256")
    if recorded is not None and recorded != map_checksum(grid):
        raise InputError(f"the map differs from the one the run was recorded on (summary.json "
                         f"map_sha256 {str(recorded)[:12]}..., this map {map_checksum(grid)[:12]}...): "
                         f"judging against it would count another map's walls", file=str(map_path),
                         field="map")
    traj = read_csv_table(run_dir / "trajectory.csv", TRAJECTORY_HEADER,
                          drop_partial_last=incomplete is not None)
    obstacles = read_csv_table(run_dir / "obstacles.csv", OBSTACLES_HEADER, required=False,
                               drop_partial_last=incomplete is not None)
    if obstacles is None:
        obstacles = None if any(o.moving for o in scenario.obstacles) else np.zeros((0, 5))
    if incomplete is None and len(traj) == 0:
        incomplete = "trajectory.csv has no sample (header only)"
    verdict = judge_run(traj, scenario, grid, obstacles, sides=sides)
    verdict.incomplete = incomplete
    return verdict


def format_verdict(verdict: Verdict, run_dir: Optional[str] = None, max_events: int = 30) -> str:
    """Human-readable verdict: counts, then the violations, reversed gates and contacts."""
    lines = []
    if run_dir:
        lines.append(f"run: {run_dir}")
    lines.append(f"cone passes: {verdict.passes}   violations: {verdict.cone_violations}")
    lines.append(f"gates: {len(verdict.gates)}   passed: {verdict.gates_passed}   "
                 f"crossed reversed: {verdict.gates_reversed}")
    missed = ", ".join(str(g) for g in verdict.gates_missed) or "none"
    lines.append(f"gates on the route: {verdict.gates_total}   skipped by kidnap: "
                 f"{verdict.gates_skipped_by_kidnap}   missed: {missed}")
    lines.append(f"collisions (contact episodes): {verdict.collisions}")
    notable = [e for e in verdict.events if e["type"] in ("violation", "gate_reversed", "contact")]
    for e in notable[:max_events]:
        if e["type"] == "violation":
            lines.append(f"  t={e['t']:.2f}  violation: {e['colour']} cone {e['cone']} passed on the "
                         f"{e['side']} (must be {e['required']}) at ({e['x']:.2f}, {e['y']:.2f})")
        elif e["type"] == "gate_reversed":
            lines.append(f"  t={e['t']:.2f}  gate {e['gate']} crossed against its direction "
                         f"at ({e['x']:.2f}, {e['y']:.2f})")
        else:
            lines.append(f"  t={e['t']:.2f}-{e['t_end']:.2f}  contact with {', '.join(e['with'])} "
                         f"at ({e['x']:.2f}, {e['y']:.2f})")
    if len(notable) > max_events:
        lines.append(f"  ... {len(notable) - max_events} more")
    if verdict.incomplete is not None:
        lines.append(f"verdict: INCOMPLETE ({verdict.incomplete}); "
                     + ("no violation or contact in what was recorded"
                        if verdict.collisions == 0 and verdict.cone_violations == 0
                        else "violations or contact in what was recorded"))
    else:
        lines.append("verdict: " + ("CLEAN (no violation, no contact)" if verdict.clean else "NOT CLEAN"))
    return "\n".join(lines)


def verdict_json(verdict: Verdict) -> str:
    return json.dumps(verdict.to_dict(), indent=2)

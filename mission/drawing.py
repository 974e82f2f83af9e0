"""mission.png of a run folder: the map with the scenario, the run and the judge's findings.

:func:`draw_mission` draws the layers one function each, in order (later on top): plans,
static and moving obstacles, gates and cones, waypoints, particle clouds, gate tracks, the
true and estimated trajectories, kidnaps, the judge's contacts and violations, start and goal;
then a band above the map with the title line and the legend. The image is the map's known
part, cropped around everything drawn (+ 3 m) where that is less than half of it, at an
integer-ish scale;
a cropped image says so in its title line, with the part shown. Labels never overlap: each is
put at the first free place around its point. Map frame, metres, radians.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from mission.judge import JUMP_M
from mission.scenario import Scenario

# BGR colours
_CONE_BGR = {"red": (40, 40, 220), "orange": (0, 140, 255), "yellow": (0, 215, 235),
             "blue": (210, 110, 0), "green": (40, 170, 40)}
_TRUE_BGR = (140, 40, 0)
_EST_BGR = (200, 0, 200)
_PLAN_BGR = (160, 225, 160)
_LAST_PLAN_BGR = (0, 150, 0)
_WAYPOINT_BGR = (120, 0, 80)
_TARGET_BGR = (0, 110, 160)
_OBST_BGR = (90, 90, 90)
_TRACK_BGR = (110, 110, 250)
_KIDNAP_BGR = (0, 0, 200)
_CONTACT_BGR = (0, 0, 255)
_CLOUD_BGR = {"kidnap": (0, 0, 230), "reinit": (0, 165, 255), "recovered": (0, 170, 0)}
_GATE_TRACK_BGR = (160, 120, 0)
_MAX_SIDE_PX = 1800
#: the image is cropped to the part around the run only when that part is less than this share
#: of the map's known area
CROP_BELOW = 0.5
_SHIFT = 4  # sub-pixel bits for cv2 drawing


class _Canvas:
    """World (map frame, m) -> image pixels for a crop of the grid at an integer-ish scale."""

    def __init__(self, grid: Any, points: np.ndarray):
        import cv2
        self.cv2 = cv2
        res = float(grid.resolution) if grid is not None else 0.05
        if grid is not None:
            occ = np.asarray(grid.occupied, dtype=bool)
            free = np.asarray(grid.free, dtype=bool)
            h, w = occ.shape
            ox, oy = float(grid.origin[0]), float(grid.origin[1])
            known = occ | free
            ys, xs = np.nonzero(known)
            if len(xs):
                bx0, bx1, by0, by1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
            else:
                bx0, bx1, by0, by1 = 0, w, 0, h
        else:
            ox = float(points[:, 0].min()) - 2.0 if len(points) else -5.0
            oy = float(points[:, 1].min()) - 2.0 if len(points) else -5.0
            w = int(math.ceil(((points[:, 0].max() + 2.0 - ox) if len(points) else 10.0) / res))
            h = int(math.ceil(((points[:, 1].max() + 2.0 - oy) if len(points) else 10.0) / res))
            occ = np.zeros((h, w), bool)
            free = np.ones((h, w), bool)
            bx0, bx1, by0, by1 = 0, w, 0, h
        margin = int(round(1.0 / res))
        known_box = (bx0, bx1, by0, by1)
        if len(points):  # the part of the map around everything drawn (+ 3 m)
            pix = np.floor((points - [ox, oy]) / res).astype(int)
            pad = int(round(3.0 / res))
            cx0, cx1 = max(bx0, pix[:, 0].min() - pad), min(bx1, pix[:, 0].max() + 1 + pad)
            cy0, cy1 = max(by0, pix[:, 1].min() - pad), min(by1, pix[:, 1].max() + 1 + pad)
            # (if everything drawn lies off the map, or its part is more than half the map: all of it)
            if cx1 > cx0 and cy1 > cy0 and (cx1 - cx0) * (cy1 - cy0) < CROP_BELOW * (bx1 - bx0) * (by1 - by0):
                bx0, bx1, by0, by1 = cx0, cx1, cy0, cy1
        cropped = (bx0, bx1, by0, by1) != known_box
        bx0, by0 = max(bx0 - margin, 0), max(by0 - margin, 0)
        bx1, by1 = min(bx1 + margin, w), min(by1 + margin, h)
        #: (x0, x1, y0, y1) m of the map shown when that is less than its known part, else None
        self.cropped = (ox + bx0 * res, ox + bx1 * res, oy + by0 * res, oy + by1 * res) if cropped else None
        self.res, self.ox, self.oy = res, ox, oy
        self.labels: list[tuple[int, int, int, int]] = []  # pixel boxes of the labels placed
        self.bx0, self.by0, self.ch = bx0, by0, by1 - by0
        cw = bx1 - bx0
        self.scale = float(max(1, min(8, _MAX_SIDE_PX // max(cw, self.ch, 1))))
        if max(cw, self.ch) > _MAX_SIDE_PX:
            self.scale = _MAX_SIDE_PX / max(cw, self.ch)
        img = np.full((self.ch, cw, 3), 185, np.uint8)  # unknown: grey
        crop_free = free[by0:by1, bx0:bx1]
        crop_occ = occ[by0:by1, bx0:bx1]
        img[crop_free] = (255, 255, 255)
        img[crop_occ] = (45, 45, 45)
        img = img[::-1]  # row 0 of the grid is the bottom
        size = (max(1, int(round(cw * self.scale))), max(1, int(round(self.ch * self.scale))))
        self.img = cv2.resize(img, size, interpolation=cv2.INTER_NEAREST if self.scale >= 1 else cv2.INTER_AREA)
        self.px_per_m = self.scale / res

    def px(self, xy: np.ndarray) -> np.ndarray:
        """Fixed-point pixel coordinates (for cv2 ``shift``) of (N, 2) map points."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        u = ((xy[:, 0] - self.ox) / self.res - self.bx0) * self.scale
        v = (self.ch - ((xy[:, 1] - self.oy) / self.res - self.by0)) * self.scale
        return np.round(np.stack([u, v], axis=1) * (1 << _SHIFT)).astype(np.int32)

    def ipx(self, x: float, y: float) -> tuple[int, int]:
        p = self.px(np.array([[x, y]]))[0] >> _SHIFT
        return int(p[0]), int(p[1])

    def polyline(self, xy: np.ndarray, colour, thickness: int = 1) -> None:
        if len(xy) >= 2:
            self.cv2.polylines(self.img, [self.px(xy)], False, colour, thickness, self.cv2.LINE_AA, _SHIFT)

    def circle(self, x: float, y: float, r_px: float, colour, thickness: int = -1) -> None:
        c = self.px(np.array([[x, y]]))[0]
        self.cv2.circle(self.img, (int(c[0]), int(c[1])), int(round(r_px * (1 << _SHIFT))), colour,
                        thickness, self.cv2.LINE_AA, _SHIFT)

    def cross(self, x: float, y: float, size: int, colour, thickness: int = 1) -> None:
        u, v = self.ipx(x, y)
        self.cv2.line(self.img, (u - size, v - size), (u + size, v + size), colour, thickness, self.cv2.LINE_AA)
        self.cv2.line(self.img, (u - size, v + size), (u + size, v - size), colour, thickness, self.cv2.LINE_AA)

    def text(self, x: float, y: float, s: str, colour, scale: float = 0.4) -> None:
        """A label beside map point (x, y): the first of the places around it that overlaps
        no label drawn before (right above, right below, left above, left below, then further
        out), else stacked above the highest of them."""
        u, v = self.ipx(x, y)
        (tw, th), base = self.cv2.getTextSize(s, self.cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        h = th + base
        box = None
        for ring in range(4):
            d = 5 + ring * (h + 2)
            for du, dv in ((5, -d), (5, d + th), (-5 - tw, -d), (-5 - tw, d + th)):
                cand = (u + du, v + dv - th, u + du + tw, v + dv + base)  # x0, y0, x1, y1
                if not any(_overlap(cand, b) for b in self.labels):
                    box = cand
                    break
            if box is not None:
                break
        if box is None:  # crowded: above everything placed near here
            top = min(b[1] for b in self.labels) - 2
            box = (u + 5, top - h, u + 5 + tw, top)
        self.labels.append(box)
        self.cv2.putText(self.img, s, (box[0], box[3] - base), self.cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1,
                         self.cv2.LINE_AA)


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _split_jumps(xy: np.ndarray) -> list[np.ndarray]:
    """Split a path at teleports (kidnaps) so no line is drawn across them."""
    if len(xy) < 2:
        return [xy]
    cut = np.nonzero(np.hypot(*np.diff(xy, axis=0).T) > JUMP_M)[0] + 1
    return np.split(xy, cut)


def _decimate(xy: np.ndarray, min_step: float) -> np.ndarray:
    if len(xy) < 3:
        return xy
    keep = [0]
    last = xy[0]
    d2 = min_step * min_step
    for i in range(1, len(xy) - 1):
        if (xy[i, 0] - last[0]) ** 2 + (xy[i, 1] - last[1]) ** 2 >= d2:
            keep.append(i)
            last = xy[i]
    keep.append(len(xy) - 1)
    return xy[keep]


def _draw_plans(cv: _Canvas, plans: Sequence[tuple[float, np.ndarray]]) -> None:
    """The plans, old ones faint, the last one darker."""
    for i, (_, p) in enumerate(plans):
        cv.polyline(_decimate(p.astype(float), 0.05), _LAST_PLAN_BGR if i == len(plans) - 1 else _PLAN_BGR, 1)


def _draw_static_obstacles(cv: _Canvas, scenario: Scenario) -> None:
    """Static obstacles filled (boxes and discs), labelled O<k>."""
    for k, ob in enumerate(scenario.obstacles):
        if ob.box is not None:
            x0, y0, x1, y1 = ob.box
            a, b = cv.px(np.array([[x0, y1], [x1, y0]])) >> _SHIFT
            cv.cv2.rectangle(cv.img, tuple(int(v) for v in a), tuple(int(v) for v in b), _OBST_BGR, -1)
            cv.text(x1, y1, f"O{k}", (60, 60, 60))
        elif not ob.moving:
            cv.circle(ob.circle[0], ob.circle[1], max(ob.circle[2] * cv.px_per_m, 2), _OBST_BGR, -1)
            cv.text(ob.circle[0], ob.circle[1], f"O{k}", (60, 60, 60))


def _draw_moving_obstacles(cv: _Canvas, scenario: Scenario, obstacles_track: Optional[np.ndarray]) -> None:
    """Moving obstacles: the recorded track with the first (ring) and last (disc) position, or
    the scenario's path when nothing was recorded."""
    ppm = cv.px_per_m
    if obstacles_track is not None and len(obstacles_track):
        for oid in np.unique(obstacles_track[:, 1]):
            rows = obstacles_track[obstacles_track[:, 1] == oid]
            cv.polyline(_decimate(rows[:, 2:4], 0.05), _TRACK_BGR, 1)
            r = max(rows[0, 4] * ppm, 2)
            cv.circle(rows[0, 2], rows[0, 3], r, _TRACK_BGR, 1)
            cv.circle(rows[-1, 2], rows[-1, 3], r, _TRACK_BGR, -1)
            cv.text(rows[-1, 2], rows[-1, 3], f"M{int(oid)}", (60, 60, 200))
    else:
        for k, ob in enumerate(scenario.obstacles):
            if ob.moving:
                cv.polyline(np.array([ob.circle[:2], *ob.path]), _TRACK_BGR, 1)
                cv.circle(ob.circle[0], ob.circle[1], max(ob.circle[2] * ppm, 2), _TRACK_BGR, 1)


def _draw_gates_and_cones(cv: _Canvas, scenario: Scenario) -> None:
    """Each gate (mission.judge.pair_gates) joined with an arrow in its direction, then the cones
    by colour."""
    from mission.judge import pair_gates

    cv2 = cv.cv2
    for _, _, g in pair_gates(scenario.cones):
        cv.polyline(np.array([[g.left.x, g.left.y], [g.right.x, g.right.y]]), (150, 150, 150), 1)
        m = g.midpoint
        tip = (m.x + 0.35 * math.cos(g.direction), m.y + 0.35 * math.sin(g.direction))
        a, b = cv.ipx(m.x, m.y), cv.ipx(*tip)
        cv2.arrowedLine(cv.img, a, b, (150, 150, 150), 1, cv2.LINE_AA, tipLength=0.35)
    cone_r = max(0.075 * cv.px_per_m, 4.0)
    for c in scenario.cones:
        cv.circle(c.x, c.y, cone_r, _CONE_BGR.get(c.colour, (0, 0, 0)), -1)
        cv.circle(c.x, c.y, cone_r, (0, 0, 0), 1)


def _draw_waypoints(cv: _Canvas, waypoints: Sequence[tuple[float, float, float, str]]) -> None:
    """Navigation targets as rings, other waypoints as crosses."""
    for _, x, y, kind in waypoints:
        if kind == "target":
            cv.circle(x, y, 4, _TARGET_BGR, 1)
        else:
            cv.cross(x, y, 4, _WAYPOINT_BGR, 1)


def _draw_clouds(cv: _Canvas, clouds: Sequence[tuple[float, str, np.ndarray]]) -> None:
    """Particle clouds: one small dot per (thinned) particle, coloured by label."""
    for _, label, pts in clouds:
        colour = _CLOUD_BGR.get(label, (120, 120, 120))
        for u, v in cv.px(pts) >> _SHIFT:
            cv.cv2.circle(cv.img, (int(u), int(v)), 1, colour, -1)


def _draw_gate_tracks(cv: _Canvas, tracks: Sequence[dict]) -> None:
    """Confirmed gate tracks: a square (filled once passed) with the gate direction, labelled."""
    cv2 = cv.cv2
    for tr in tracks:
        if not tr.get("confirmed"):
            continue
        u, v = cv.ipx(tr["x"], tr["y"])
        cv2.rectangle(cv.img, (u - 5, v - 5), (u + 5, v + 5), _GATE_TRACK_BGR, -1 if tr.get("passed") else 1)
        d = float(tr.get("direction", 0.0))
        cv2.arrowedLine(cv.img, (u, v), cv.ipx(tr["x"] + 0.5 * math.cos(d), tr["y"] + 0.5 * math.sin(d)),
                        _GATE_TRACK_BGR, 1, cv2.LINE_AA, tipLength=0.3)
        cv.text(tr["x"], tr["y"], f"T{tr['id']}{' passed' if tr.get('passed') else ''}", _GATE_TRACK_BGR, 0.35)


def _draw_trajectories(cv: _Canvas, traj: np.ndarray, est_xy: np.ndarray) -> None:
    """The estimate drawn thin over the true trajectory, so that both show (split at kidnaps)."""
    true_xy = _decimate(traj[:, 1:3], 0.02) if len(traj) else np.zeros((0, 2))
    for seg in _split_jumps(true_xy):
        cv.polyline(seg, _TRUE_BGR, 2)
    for seg in _split_jumps(np.asarray(est_xy, dtype=float).reshape(-1, 2)):
        cv.polyline(seg, _EST_BGR, 1)


def _draw_kidnaps(cv: _Canvas, traj: np.ndarray) -> None:
    """Kidnaps (jumps of the true trajectory): lift point X, dashed line to the landing point."""
    if len(traj) <= 1:
        return
    xy = traj[:, 1:3]
    for j in np.nonzero(np.hypot(*np.diff(xy, axis=0).T) > JUMP_M)[0]:
        (x0, y0), (x1, y1) = xy[j], xy[j + 1]
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.3))
        for i in range(0, n, 2):
            a = np.array([[x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n],
                          [x0 + (x1 - x0) * (i + 1) / n, y0 + (y1 - y0) * (i + 1) / n]])
            cv.polyline(a, _KIDNAP_BGR, 1)
        cv.cross(x0, y0, 7, _KIDNAP_BGR, 2)
        cv.circle(x1, y1, 7, _KIDNAP_BGR, 2)
        cv.text(x1, y1, f"K t={traj[j, 0]:.0f}s", _KIDNAP_BGR)


def _draw_judge_marks(cv: _Canvas, marks: Sequence[dict]) -> None:
    """The judge's findings: contacts and violations (with a "!") where they happened."""
    for e in marks:
        if "x" in e and "y" in e:
            if e["type"] == "contact":
                cv.circle(e["x"], e["y"], 10, _CONTACT_BGR, 2)
            elif e["type"] == "violation":
                cv.circle(e["x"], e["y"], 9, (0, 120, 255), 2)
                cv.text(e["x"], e["y"], "!", (0, 0, 255), 0.6)


def _draw_start_goal(cv: _Canvas, scenario: Scenario) -> None:
    """Start (S, green) and goal (G, red) with their headings."""
    cv2 = cv.cv2
    for pose, label, colour in ((scenario.start, "S", (0, 160, 0)), (scenario.goal, "G", (0, 0, 200))):
        cv.circle(pose.x, pose.y, 8, colour, 2)
        tip = (pose.x + 0.5 * math.cos(pose.yaw), pose.y + 0.5 * math.sin(pose.yaw))
        cv2.arrowedLine(cv.img, cv.ipx(pose.x, pose.y), cv.ipx(*tip), colour, 2, cv2.LINE_AA, tipLength=0.3)
        cv.text(pose.x, pose.y, label, colour, 0.6)


#: mission.png's legend: (label, symbol, BGR colour, thickness) in drawing order
_LEGEND = ([("true trajectory", "line", _TRUE_BGR, 2), ("estimated", "line", _EST_BGR, 1),
            ("plans (last darker)", "line", _LAST_PLAN_BGR, 1), ("moving obstacle", "line", _TRACK_BGR, 1),
            ("static obstacle", "box", _OBST_BGR, -1), ("waypoint", "x", _WAYPOINT_BGR, 1),
            ("nav target", "o", _TARGET_BGR, 1), ("kidnap", "x", _KIDNAP_BGR, 2),
            ("contact", "o", _CONTACT_BGR, 2), ("violation", "o", (0, 120, 255), 2),
            ("track (filled=passed)", "box", _GATE_TRACK_BGR, 1),
            ("particles: kidnap", "dot", _CLOUD_BGR["kidnap"], -1),
            ("particles: reinit", "dot", _CLOUD_BGR["reinit"], -1),
            ("particles: recovered", "dot", _CLOUD_BGR["recovered"], -1)]
           + [(f"{name} cone", "dot", bgr, -1) for name, bgr in _CONE_BGR.items()])


def _title(scenario: Scenario, summary: Optional[dict]) -> str:
    """The title line: the scenario's file name and, with a summary, the outcome and counts."""
    title = scenario.source.name if scenario.source else "scenario"
    if summary:
        title += (f"  |  {'SUCCESS' if summary.get('success') else 'FAILED'} ({summary.get('reason')})"
                  f"  sim {float(summary.get('sim_time_s', 0.0)):.1f} s  path {float(summary.get('path_length_m', 0.0)):.1f} m"
                  f"  violations {summary.get('cone_violations')}  collisions {summary.get('collisions')}"
                  f"  gates {summary.get('gates_passed')}  kidnaps {summary.get('kidnaps')}  seed {summary.get('seed')}")
    return title


def _legend_symbol(out: np.ndarray, x: int, y: int, kind: str, bgr, th: int) -> None:
    """One legend symbol (line, box, x, o or dot) at pixel (x, y) of the band."""
    import cv2

    if kind == "line":
        cv2.line(out, (x, y), (x + 22, y), bgr, th, cv2.LINE_AA)
    elif kind == "box":
        cv2.rectangle(out, (x + 4, y - 6), (x + 18, y + 6), bgr, th)
    elif kind == "x":
        cv2.line(out, (x + 6, y - 5), (x + 16, y + 5), bgr, th, cv2.LINE_AA)
        cv2.line(out, (x + 6, y + 5), (x + 16, y - 5), bgr, th, cv2.LINE_AA)
    elif kind == "o":
        cv2.circle(out, (x + 11, y), 6, bgr, th, cv2.LINE_AA)
    else:
        cv2.circle(out, (x + 11, y), 5, bgr, -1, cv2.LINE_AA)
        cv2.circle(out, (x + 11, y), 5, (0, 0, 0), 1, cv2.LINE_AA)


def _with_legend(img: np.ndarray, title: str) -> np.ndarray:
    """The map image below a white band with the title line and the legend."""
    import cv2

    width = max(img.shape[1], 900)
    per_row = max(1, width // 175)
    rows = (len(_LEGEND) + per_row - 1) // per_row
    title_lines = title.split("\n")
    top = 10 + 20 * len(title_lines)
    band_h = top + rows * 20 + 6
    out = np.full((band_h + img.shape[0], width, 3), 255, np.uint8)
    out[band_h:, :img.shape[1]] = img
    for k, line in enumerate(title_lines):
        cv2.putText(out, line, (8, 20 + 20 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for i, (label, kind, bgr, th) in enumerate(_LEGEND):
        x = 8 + (i % per_row) * 175
        y = top + (i // per_row) * 20 + 10
        _legend_symbol(out, x, y, kind, bgr, th)
        cv2.putText(out, label, (x + 28, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def draw_mission(path: Union[str, Path], scenario: Scenario, grid: Any, traj: np.ndarray,
                 est_xy: np.ndarray, obstacles_track: Optional[np.ndarray],
                 plans: Sequence[tuple[float, np.ndarray]] = (),
                 waypoints: Sequence[tuple[float, float, float, str]] = (),
                 marks: Sequence[dict] = (), summary: Optional[dict] = None,
                 clouds: Sequence[tuple[float, str, np.ndarray]] = (),
                 tracks: Sequence[dict] = ()) -> None:
    """Draw mission.png: map, cones by colour (gates joined), obstacles (static filled, moving
    tracks), plans, waypoints/targets, particle clouds ((t, label, (N, 2) xy): small dots),
    gate tracks (dicts with id, x, y, direction, confirmed, passed: confirmed ones as squares
    with their direction, passed ones filled), estimated and true trajectory, kidnaps, contacts
    and violations, start/goal, a legend and a title line. Layers in that order, later on top."""
    import cv2

    traj = np.asarray(traj, dtype=float).reshape(-1, 4)
    pts = [traj[:, 1:3], np.asarray(est_xy, dtype=float).reshape(-1, 2),
           np.array([[scenario.start.x, scenario.start.y], [scenario.goal.x, scenario.goal.y]]),
           np.array([[c.x, c.y] for c in scenario.cones]).reshape(-1, 2)]
    cv = _Canvas(grid, np.vstack(pts))
    _draw_plans(cv, plans)
    _draw_static_obstacles(cv, scenario)
    _draw_moving_obstacles(cv, scenario, obstacles_track)
    _draw_gates_and_cones(cv, scenario)
    _draw_waypoints(cv, waypoints)
    _draw_clouds(cv, clouds)
    _draw_gate_tracks(cv, tracks)
    _draw_trajectories(cv, traj, est_xy)
    _draw_kidnaps(cv, traj)
    _draw_judge_marks(cv, marks)
    _draw_start_goal(cv, scenario)
    title = _title(scenario, summary)
    if cv.cropped is not None:
        x0, x1, y0, y1 = cv.cropped
        title += (f"\nmap cropped to the part around the run: x {x0:.1f} .. {x1:.1f} m, "
                  f"y {y0:.1f} .. {y1:.1f} m")
    cv2.imwrite(str(path), _with_legend(cv.img, title))

"""TEMPORARY stand-in for perception.waypoint (compute_gates, gate_to_map) with the API of
/work/API.md, used only while the perception branch has not landed. Remove once it has.

Geometry as the seed: box filters, depth_m - OFFSET_DIST, foot point back-projected,
opposite-side cones 0.6-2.5 m apart paired nearest first, virtual partner at 6 box widths,
midpoint kept when below the camera and put on the floor. Camera frame x fwd, y left, z up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence

from perception.observation import ConeSighting, GateObservation
from planning.geometry import Point2D, Pose2D, wrap_angle
from planning.rules import DEFAULT_SIDES, Side


@dataclass
class WaypointParams:
    min_area_px: float = 150.0
    max_area_px: float = 15000.0
    offset_dist_m: float = 0.1
    min_depth_m: float = 0.75
    max_depth_m: float = 8.0
    virtual_offset_widths: float = 6.0
    gate_min_width_m: float = 0.6
    gate_max_width_m: float = 2.5
    floor_z_m: float = -0.24


@dataclass(frozen=True)
class CameraGate:
    target: tuple
    direction: float
    left: tuple
    right: tuple
    distance: float
    reversed: bool = False
    pixels: list = field(default_factory=list)


def compute_gates(detections, camera, depth_image=None, params: Optional[WaypointParams] = None,
                  sides: Mapping[str, Side] = DEFAULT_SIDES) -> list:
    p = params or WaypointParams()
    cones = []
    for d in detections:
        x1, y1, x2, y2 = d.bbox
        w, h = x2 - x1, y2 - y1
        if not (p.min_area_px <= w * h <= p.max_area_px) or w >= h or y2 >= camera.height - 1:
            continue
        side = sides.get(d.colour, Side.NONE)
        if side is Side.NONE or d.depth_m is None:
            continue
        if not (p.min_depth_m <= d.depth_m <= p.max_depth_m):
            continue
        dep = d.depth_m - p.offset_dist_m
        X, Y, Z = camera.backproject((x1 + x2) / 2.0, y2, dep)
        cones.append((X, Y, Z, d.colour, side, w * dep / camera.fx))
    lefts = [c for c in cones if c[4] is Side.LEFT]
    rights = [c for c in cones if c[4] is Side.RIGHT]
    pairs = []
    for a in lefts:
        for b in rights:
            wd = math.hypot(a[0] - b[0], a[1] - b[1])
            if p.gate_min_width_m <= wd <= p.gate_max_width_m:
                pairs.append((math.hypot((a[0] + b[0]) / 2, (a[1] + b[1]) / 2), id(a), id(b), a, b))
    pairs.sort(key=lambda q: q[0])
    used, gates = set(), []
    for _, ia, ib, a, b in pairs:
        if ia in used or ib in used:
            continue
        used.update((ia, ib))
        gates.append(_gate(a, b, False, False, p))
    for c in cones:
        if id(c) in used:
            continue
        off = p.virtual_offset_widths * c[5]
        if c[4] is Side.LEFT:
            gates.append(_gate(c, (c[0], c[1] - off, c[2], "unknown"), False, True, p))
        else:
            gates.append(_gate((c[0], c[1] + off, c[2], "unknown"), c, True, False, p))
    gates = [g for g in gates if g is not None]
    gates.sort(key=lambda g: g.distance)
    return gates


def _gate(left, right, lv, rv, p):
    mx, my, mz = (left[0] + right[0]) / 2, (left[1] + right[1]) / 2, (left[2] + right[2]) / 2
    if mz >= 0.0:
        return None
    dx, dy = left[0] - right[0], left[1] - right[1]
    direction = math.atan2(-dx, dy)
    rev = math.cos(direction) * (0.0 - mx) + math.sin(direction) * (0.0 - my) > 0.0
    return CameraGate((mx, my, p.floor_z_m), direction, (left[0], left[1], left[2], left[3], lv),
                      (right[0], right[1], right[2], right[3], rv), math.hypot(mx, my), rev)


def gate_to_map(gate, base_pose: Pose2D, camera, stamp: float) -> GateObservation:
    def tf(x, y):
        return base_pose.transform_point(x + camera.mount_x, y + camera.mount_y)
    t = tf(gate.target[0], gate.target[1])
    lp, rp = tf(gate.left[0], gate.left[1]), tf(gate.right[0], gate.right[1])
    return GateObservation(stamp=float(stamp), target=Point2D(t.x, t.y),
                           direction=wrap_angle(gate.direction + base_pose.yaw),
                           left=ConeSighting(lp.x, lp.y, gate.left[3], gate.left[4]),
                           right=ConeSighting(rp.x, rp.y, gate.right[3], gate.right[4]),
                           distance=float(gate.distance), reversed=bool(gate.reversed))

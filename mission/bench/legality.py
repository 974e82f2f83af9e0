"""Legality on the generator's coarse grid: the passable mask of a legal route (gate flanks and
reversed gates closed), polyline/segment crossing, legal reachability between two points (free
regions cut by the gates, each gate a one-way edge), point-segment distance. Map frame, metres."""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from planning.freespace import ROBOT_CLEARANCE_M, FreeSpace, block_box, block_disc, block_line
from mission.scenario import Obstacle


def legal_mask(fs: FreeSpace, gate_sections: Sequence, n_reversed: int) -> np.ndarray:
    """Coarse passable cells of a legal route: cones kept clear of (disc 0.25 m), every gate's
    outer flanks closed (cone to wall), the first ``n_reversed`` sections (reversed gates) closed."""
    mask = fs.passable.copy()
    for g, (left, right, wa, wb, _) in enumerate(gate_sections):
        if g < n_reversed:
            block_line(fs, mask, wa, wb)
            continue
        for wall in (wa, wb):
            cone = left if np.hypot(*(wall - left)) < np.hypot(*(wall - right)) else right
            block_line(fs, mask, wall, cone, extend_b=False)
        for cone in (left, right):
            block_disc(fs, mask, cone[0], cone[1], 0.25)
    return mask


def crosses(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Does the polyline cross the segment a-b?"""
    d = b - a
    side = (path[:, 0] - a[0]) * d[1] - (path[:, 1] - a[1]) * d[0]
    for j in np.nonzero(np.sign(side[:-1]) * np.sign(side[1:]) < 0)[0]:
        p, q = path[j], path[j + 1]
        f = side[j] / (side[j] - side[j + 1])
        x = p + f * (q - p)
        t = float(np.dot(x - a, d) / np.dot(d, d))
        if 0.0 <= t <= 1.0:
            return True
    return False


def legal_reachability(fs: FreeSpace, gates: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]],
                       obstacles: Sequence[Obstacle]) -> Callable[[np.ndarray, np.ndarray], bool]:
    """A test ``reach(a_xy, b_xy)``: can the robot get from a to b legally?

    Free space is cut along every gate's cross-section (``(left, right, wall_a, wall_b,
    direction)``) and around static obstacles; each gate joins the region before it to the
    region after it in its legal direction only.
    """
    import cv2
    mask = fs.passable.copy()
    for ob in obstacles:
        if ob.box is not None:
            block_box(fs, mask, ob.box, ROBOT_CLEARANCE_M)
        elif not ob.moving:
            block_disc(fs, mask, ob.circle[0], ob.circle[1], ob.circle[2] + ROBOT_CLEARANCE_M)
    for _, _, wa, wb, _ in gates:
        block_line(fs, mask, wa, wb)
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)

    def label(xy: np.ndarray) -> int:
        ix, iy = fs.to_coarse(float(xy[0]), float(xy[1]))
        if 0 <= ix < fs.cw and 0 <= iy < fs.ch:
            return int(labels[iy, ix])
        return 0

    def label_near(xy: np.ndarray, d: np.ndarray) -> int:
        for k in np.arange(0.2, 1.6, 0.1):
            lab = label(xy + d * k)
            if lab:
                return lab
        return 0

    edges: dict[int, set[int]] = {}
    for left, right, _, _, direction in gates:
        mid = (left + right) / 2.0
        d = np.array([math.cos(direction), math.sin(direction)])
        a, b = label_near(mid, -d), label_near(mid, d)
        if a and b and a != b:
            edges.setdefault(a, set()).add(b)

    def reach(a_xy: np.ndarray, b_xy: np.ndarray) -> bool:
        la = label(np.asarray(a_xy, float))
        lb = label(np.asarray(b_xy, float))
        if not la or not lb:
            return False
        seen, todo = {la}, [la]
        while todo:
            u = todo.pop()
            if u == lb:
                return True
            for v in edges.get(u, ()):
                if v not in seen:
                    seen.add(v)
                    todo.append(v)
        return False

    return reach


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) from point p to the segment a-b."""
    ab = b - a
    f = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.hypot(*(p - (a + f * ab))))


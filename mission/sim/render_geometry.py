"""Scene geometry of the rendered camera: the obstacles it accepts, exact grid rays to the walls,
analytic rays to boxes and cylinders, and the ray/cone intersection of the traffic cones.

Frames: the ``map`` frame (metres); ray directions are per metre of X-depth (distance along
the camera's optical axis). See :mod:`mission.sim.render` for the method.
"""
from __future__ import annotations

import math
import weakref
from typing import Any, Iterable, List, Optional, Tuple

import numpy as np

from mission.sim.render_params import BOX, CYLINDER
from planning.errors import InputError

# ------------------------------------------------------------------------------------------
# input checks

def parse_obstacles(obstacles: Iterable) -> Tuple[np.ndarray, np.ndarray]:
    """(boxes (Nb, 4), circles (Nc, 3)) float64 from ``[(kind, params), ...]``."""
    boxes: List[Tuple[float, ...]] = []
    circles: List[Tuple[float, ...]] = []
    for i, item in enumerate(obstacles or ()):
        try:
            kind, values = item
            vals = tuple(float(v) for v in values)
        except (TypeError, ValueError):
            raise InputError(f"expected (kind, params), got {item!r}", field=f"obstacles[{i}]") from None
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"non-finite value in {vals!r}", field=f"obstacles[{i}]")
        if kind == "box" and len(vals) == 4:
            x0, y0, x1, y1 = vals
            boxes.append((min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)))
        elif kind == "circle" and len(vals) == 3 and vals[2] > 0:
            circles.append(vals)
        else:
            raise InputError(f"expected ('box', (xmin, ymin, xmax, ymax)) or ('circle', (x, y, r>0)), "
                             f"got {item!r}", field=f"obstacles[{i}]")
    return (np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
            np.asarray(circles, dtype=np.float64).reshape(-1, 3))


def obstacle_shapes(obstacles: Iterable, t: float) -> List[Tuple[str, Tuple[float, ...]]]:
    """Scenario obstacles (mission.scenario.Obstacle: ``box``, or ``circle`` with
    ``position_at(t)``) as ``render_rgbd``'s ``[(kind, params), ...]`` at sim time ``t`` (s)."""
    out: List[Tuple[str, Tuple[float, ...]]] = []
    for ob in obstacles:
        if getattr(ob, "box", None) is not None:
            out.append(("box", tuple(float(v) for v in ob.box)))
        elif getattr(ob, "circle", None) is not None:
            x, y = ob.position_at(t) if hasattr(ob, "position_at") else ob.circle[:2]
            out.append(("circle", (float(x), float(y), float(ob.circle[2]))))
    return out


# ------------------------------------------------------------------------------------------
# walls: one exact grid ray per column

_MARGIN = 1e-6   # cells
_CHUNK = 4       # grid lines per ray and axis looked at first from the first rectangle on
_MAX_RECTS = 200  # rectangles in view beyond which rays cross cells from their start

_OCCUPANCY: "weakref.WeakKeyDictionary[Any, Tuple[np.ndarray, np.ndarray]]" = weakref.WeakKeyDictionary()


def _rectangles(occ: np.ndarray) -> np.ndarray:
    """The occupied cells as rectangles ``(x0, x1, y0, y1)`` (cell units; runs of a row, merged
    with the same run of the rows after it), float64 (R, 4), a hair (_MARGIN) larger all round:
    the cell-by-cell rays round a position on a grid line to either side."""
    rects: List[Tuple[int, int, int, int]] = []
    open_runs: dict = {}                                  # (x0, x1) -> first row
    edges = np.diff(np.pad(occ.astype(np.int8), ((0, 1), (1, 1))), axis=1)
    for y in range(occ.shape[0] + 1):                     # the last row is a free one
        runs = set(zip(np.flatnonzero(edges[y] == 1).tolist(), np.flatnonzero(edges[y] == -1).tolist()))
        for run in [r for r in open_runs if r not in runs]:
            rects.append((run[0], run[1], open_runs.pop(run), y))
        for run in runs:
            open_runs.setdefault(run, y)
    out = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    out += np.array([-_MARGIN, _MARGIN, -_MARGIN, _MARGIN])
    return out


def _occupancy(grid) -> Tuple[np.ndarray, np.ndarray]:
    """(the grid's occupied cells with a one-cell free border, flattened; its occupied cells
    as :func:`_rectangles`), cached per grid."""
    try:
        cached = _OCCUPANCY.get(grid)
    except TypeError:           # an unhashable grid-like object
        cached = None
    occ = np.asarray(grid.occupied, dtype=bool)
    if cached is not None and cached[0].size == (occ.shape[0] + 2) * (occ.shape[1] + 2):
        return cached
    pad = np.zeros((occ.shape[0] + 2, occ.shape[1] + 2), dtype=bool)
    pad[1:-1, 1:-1] = occ
    rects = _rectangles(occ)
    out = (pad.ravel(), rects)
    try:
        _OCCUPANCY[grid] = out
    except TypeError:
        pass
    return out


_CORNER_X, _CORNER_Y = [0, 1, 1, 0], [2, 2, 3, 3]     # a rectangle's corners in its (x0, x1, y0, y1)


def _in_fan(rects: np.ndarray, gx: float, gy: float, dgx: np.ndarray, dgy: np.ndarray) -> np.ndarray:
    """The rectangles that rays from ``(gx, gy)`` along ``(dgx, dgy)`` may meet: all of them
    unless the directions lie within 80 degrees of their mean, else those not wholly behind
    the start or beyond the fan's edge rays (each a half-plane test on the four corners)."""
    mx, my = float(dgx.mean()), float(dgy.mean())
    norm = math.hypot(mx, my)
    if not norm > 0:
        return rects
    mx, my = mx / norm, my / norm
    ang = np.arctan2(mx * dgy - my * dgx, mx * dgx + my * dgy)
    lo, hi = float(ang.min()), float(ang.max())
    if not (-1.4 < lo and hi < 1.4):
        return rects
    cx = rects[:, _CORNER_X] - gx                                  # (R, 4) corners
    cy = rects[:, _CORNER_Y] - gy
    tol = np.abs(cx) + np.abs(cy)
    tol += 1.0
    tol *= -1e-6
    out = np.zeros(rects.shape[0], dtype=bool)
    for a, sign in ((lo - 1e-6, 1.0), (hi + 1e-6, -1.0)):           # left of the lowest, right of the highest
        ex, ey = mx * math.cos(a) - my * math.sin(a), my * math.cos(a) + mx * math.sin(a)
        out |= (sign * (ex * cy - ey * cx) < tol).all(axis=1)
    out |= (mx * cx + my * cy < tol).all(axis=1)                   # behind
    return rects[~out]


def _first_entry(rects: np.ndarray, gx: float, gy: float, dgx: np.ndarray, dgy: np.ndarray
                 ) -> Optional[np.ndarray]:
    """Per ray ``(gx, gy) + t (dgx, dgy)`` (cell units): the smallest ``t >= 0`` at which it is in
    one of ``rects`` (inf = none; 0 where a direction component is 0: not worked out); None
    when more than _MAX_RECTS may be met (then crossing cells from the start costs less)."""
    n = dgx.shape[0]
    if rects.shape[0] == 0:
        return np.full(n, np.inf)
    rects = _in_fan(rects, gx, gy, dgx, dgy)
    if rects.shape[0] == 0:
        return np.full(n, np.inf)
    if rects.shape[0] > _MAX_RECTS:
        return None
    axis_aligned = (dgx == 0) | (dgy == 0)
    with np.errstate(divide="ignore"):
        ix = (1.0 / np.where(dgx == 0, 1.0, dgx))[:, None]
        iy = (1.0 / np.where(dgy == 0, 1.0, dgy))[:, None]
    tx1 = (rects[None, :, 0] - gx) * ix
    tx2 = (rects[None, :, 1] - gx) * ix
    ty1 = (rects[None, :, 2] - gy) * iy
    ty2 = (rects[None, :, 3] - gy) * iy
    t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    t_out = np.minimum(np.maximum(tx1, tx2, out=tx1), np.maximum(ty1, ty2, out=ty1), out=tx2)
    hit = t_out >= t_in
    hit &= t_out >= 0
    np.maximum(t_in, 0.0, out=t_in)
    np.copyto(t_in, np.inf, where=~hit)
    entry = t_in.min(axis=1)
    entry[axis_aligned] = 0.0
    return entry


def _first_crossings(occ: np.ndarray, gw: int, gh: int, gx: float, gy: float, dgx: np.ndarray,
                     dgy: np.ndarray, limit: np.ndarray, t0: np.ndarray, chunk: int
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """Per ray ``(gx, gy) + t (dgx, dgy)`` (grid units of a gw x gh grid, ``occ`` padded and
    flat): ``t`` of the first grid-line crossing into an occupied cell with ``t0 <= t <= limit``
    (inf = none) and the axis of that line (0 = x, 1 = y; 0 on a tie). Crossings before ``t0``
    are not tested (the caller knows their cells are free); neither is the start cell. Every
    grid line is visited, in chunks that grow: one row per ray and axis (x lines, then y
    lines), all at once."""
    n = dgx.shape[0]
    dims = (gh + 2, gw + 2)
    g0 = np.repeat([gx, gy], n)[:, None]                 # along the row's axis ...
    g1 = np.repeat([gy, gx], n)[:, None]                 # ... and across it
    d = np.concatenate([dgx, dgy])
    d1 = np.concatenate([dgy, dgx])[:, None]
    step = np.sign(d).astype(np.int64)
    # first line ahead: the next one up when going up, the one at or below when going down
    k0 = np.floor(g0[:, 0]).astype(np.int64) + (step > 0)
    a_off = (1 - (step < 0))[:, None]                    # 1 + the cell entered - the line
    lim = np.concatenate([limit, limit])
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(step != 0, 1.0 / np.where(d == 0, 1.0, d), 0.0)
        # lines crossed before t0 are skipped (one more kept for rounding)
        skip = np.floor(np.concatenate([t0, t0]) * np.abs(d) - np.abs(k0 - g0[:, 0])) - 1.0
    j0 = np.where(np.isfinite(skip) & (skip > 0), skip, 0.0).astype(np.int64)
    # (a start a rounding error beyond the limit may still have its wall right at it)
    active = (step != 0) & (lim > 0) & (lim * (1.0 + 1e-9) + 1e-9 >= np.concatenate([t0, t0]))
    best = np.full(2 * n, np.inf)                        # per row
    while True:
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        s = int(np.searchsorted(idx, n))                 # rows [0, s) cross x lines
        j = j0[idx, None] + np.arange(chunk, dtype=np.int64)[None, :]
        k = k0[idx, None] + step[idx, None] * j          # grid line index
        t = (k - g0[idx]) * inv[idx, None]               # X-depth at the crossing
        ca = k + a_off[idx]                              # the cell entered (+ 1: padding) ...
        cb = t * d1[idx]
        cb += g1[idx]
        np.floor(cb, out=cb)
        cb += 1.0
        cb = cb.astype(np.int64)                         # ... and across the line
        hit = np.empty(t.shape, dtype=bool)
        np.take(occ, np.ravel_multi_index((cb[:s], ca[:s]), dims, mode="clip"), out=hit[:s])
        np.take(occ, np.ravel_multi_index((ca[s:], cb[s:]), dims, mode="clip"), out=hit[s:])
        hit &= t <= lim[idx, None]
        any_hit = hit.any(axis=1)
        if any_hit.any():
            rows = np.flatnonzero(any_hit)
            best[idx[rows]] = t[rows, np.argmax(hit[rows], axis=1)]
        done = np.minimum(best[:n], best[n:])
        active[idx] = t[:, -1] < np.minimum(np.concatenate([done, done])[idx], lim[idx])
        j0[idx] += chunk
        chunk = min(chunk * 2, 256)
    return np.minimum(best[:n], best[n:]), (best[n:] < best[:n]).astype(np.int8)


def cast_walls(grid, ox: float, oy: float, dx: np.ndarray, dy: np.ndarray,
               max_range: float) -> Tuple[np.ndarray, np.ndarray]:
    """First occupied cell along rays ``(ox, oy) + t (dx, dy)`` (map frame, m; t >= 0).

    Returns ``t`` of the entry point (inf when no wall within ``max_range`` or the map) and
    the face hit: 0 = a face normal to x, 1 = normal to y. Exact: every grid line crossed is
    visited; the camera's own cell is not tested. Each ray starts at the first of the
    grid's occupied rectangles it meets (cells before it are free), so the result is the
    cell-by-cell one.
    """
    res = float(grid.resolution)
    gh, gw = np.asarray(grid.occupied).shape
    occ, rects = _occupancy(grid)
    gx = (ox - float(grid.origin[0])) / res
    gy = (oy - float(grid.origin[1])) / res
    n = dx.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        dgx, dgy = np.asarray(dx, np.float64) / res, np.asarray(dy, np.float64) / res
        # where the ray leaves the map's box (grid units); beyond it every cell is free
        limit = np.full(n, float(max_range))
        for g0, d, size in ((gx, dgx, gw), (gy, dgy, gh)):
            far = np.where(d > 0, (size - g0) / d, np.where(d < 0, -g0 / d, np.inf))
            limit = np.minimum(limit, far)
    # the first occupied rectangle on each ray: the cells before it are free
    t0 = _first_entry(rects, gx, gy, dgx, dgy)
    if t0 is None:                  # a cluttered map: every ray from its start
        return _first_crossings(occ, gw, gh, gx, gy, dgx, dgy, limit, np.zeros(n), 16)
    return _first_crossings(occ, gw, gh, gx, gy, dgx, dgy, limit, t0, _CHUNK)


# ------------------------------------------------------------------------------------------
# obstacles: analytic per column

def cast_obstacles(boxes: np.ndarray, circles: np.ndarray, ox: float, oy: float,
                    dx: np.ndarray, dy: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest obstacle along each column ray: X-depth (inf = none), material, shade."""
    n = dx.shape[0]
    best = np.full(n, np.inf)
    mat = np.full(n, BOX, dtype=np.uint8)
    shade = np.ones(n)
    norm = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        if boxes.shape[0]:
            ix = 1.0 / dx[:, None]
            iy = 1.0 / dy[:, None]
            tx1 = (boxes[None, :, 0] - ox) * ix
            tx2 = (boxes[None, :, 2] - ox) * ix
            ty1 = (boxes[None, :, 1] - oy) * iy
            ty2 = (boxes[None, :, 3] - oy) * iy
            txl, txh = np.minimum(tx1, tx2), np.maximum(tx1, tx2)
            tyl, tyh = np.minimum(ty1, ty2), np.maximum(ty1, ty2)
            tmin = np.maximum(txl, tyl)
            tmax = np.minimum(txh, tyh)
            ok = (tmax >= tmin) & (tmin > 0)
            t = np.where(ok, tmin, np.inf)
            k = np.argmin(t, axis=1)
            tb = t[np.arange(n), k]
            xface = txl[np.arange(n), k] >= tyl[np.arange(n), k]
            cos_inc = np.where(xface, np.abs(dx), np.abs(dy)) / norm
            sel = tb < best
            best = np.where(sel, tb, best)
            shade = np.where(sel, np.where(xface, 0.9, 0.72) * (0.85 + 0.15 * cos_inc), shade)
        if circles.shape[0]:
            qx = ox - circles[None, :, 0]
            qy = oy - circles[None, :, 1]
            a = (dx * dx + dy * dy)[:, None]
            b = 2.0 * (qx * dx[:, None] + qy * dy[:, None])
            c = qx * qx + qy * qy - circles[None, :, 2] ** 2
            disc = b * b - 4.0 * a * c
            t = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
            ok = (disc >= 0) & (c > 0) & (t > 0)
            t = np.where(ok, t, np.inf)
            k = np.argmin(t, axis=1)
            tc = t[np.arange(n), k]
            r = circles[k, 2]
            nx = (qx[0, k] + tc * dx) / r
            ny = (qy[0, k] + tc * dy) / r
            cos_inc = np.abs(nx * dx + ny * dy) / norm
            sel = tc < best
            best = np.where(sel, tc, best)
            mat = np.where(sel, CYLINDER, mat).astype(np.uint8)
            shade = np.where(sel, 0.55 + 0.45 * np.nan_to_num(cos_inc), shade)
    return best, mat, shade


# ------------------------------------------------------------------------------------------
# cones: truncated circular cones on the floor, per pixel

def cone_pixel_box(Xc: float, Yc: float, camera, h: float, hc: float, r0: float, near: float,
                   W: int, H: int) -> Tuple[int, int, int, int]:
    """Pixel box ``(u0, u1, v0, v1)`` (half-open, clipped to the W x H image) that holds a cone
    of height ``hc`` and base radius ``r0`` at camera-frame ``(Xc, Yc)`` (m); camera at
    height ``h``, nothing nearer than ``near`` (m)."""
    xs = (max(Xc - r0, near), max(Xc + r0, near))
    us = [camera.cx - camera.fx * y / x for y in (Yc - r0, Yc + r0) for x in xs]
    vs = [camera.cy - camera.fy * z / x for z in (-h, hc - h) for x in xs]
    u0 = max(int(math.floor(min(us))) - 1, 0)
    u1 = min(int(math.ceil(max(us))) + 1, W)
    v0 = max(int(math.floor(min(vs))) - 1, 0)
    v1 = min(int(math.ceil(max(vs))) + 1, H)
    return u0, u1, v0, v1


def cone_surface(Xc: float, Yc: float, Yu: np.ndarray, Zv: np.ndarray, h: float, hc: float,
                 r0: float, rt: float, near: float) -> Tuple[np.ndarray, np.ndarray]:
    """X-depth (m, inf = miss) where the pixel rays of slopes ``Yu`` (1, w) and ``Zv`` (h, 1) hit
    a truncated cone (base radius ``r0``, top radius ``rt``, height ``hc``) standing at
    camera-frame ``(Xc, Yc)``, and the mask of hits on its top cap. Camera at height ``h``."""
    za = hc * r0 / (r0 - rt) if r0 > rt else 1e9       # apex height of the full cone
    kk = (r0 / za) ** 2                                # (radius per metre of height)^2
    w = za - h
    # (s - Xc)^2 + (s Yu - Yc)^2 = kk (za - h - s Zv)^2 with 0 <= h + s Zv <= hc
    A = 1.0 + Yu * Yu - kk * Zv * Zv
    B = -2.0 * (Xc + Yc * Yu) + 2.0 * kk * w * Zv
    C = Xc * Xc + Yc * Yc - kk * w * w
    disc = B * B - 4.0 * A * C
    real = disc >= 0
    sq = np.sqrt(np.maximum(disc, 0.0))
    B = np.negative(B, out=B)
    A *= 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = (B - sq) / A
        s2 = (B + sq) / A
    s = np.full(A.shape, np.inf)
    for root in (s1, s2):
        z = h + root * Zv
        ok = real & (root > near)
        ok &= z >= 0.0
        ok &= z <= hc
        ok &= root < s
        np.copyto(s, root, where=ok)
    # the top cap (seen from above): one depth per row
    with np.errstate(divide="ignore", invalid="ignore"):
        sc = np.where(Zv < 0, (hc - h) / Zv, np.inf)
    cap = (sc - Xc) ** 2 + (sc * Yu - Yc) ** 2 <= rt * rt
    cap &= sc > near
    cap &= sc < s
    np.copyto(s, sc, where=cap)
    return s, cap

"""Global scan matching: where on the whole map could this scan have been taken?

The global phase of localization (AMCL's ``reinitialize_global_localization``, relocalization
after a kidnap). Spreading 2000 particles uniformly over a building leaves a handful per
square metre and heading bin, and AMCL's flat likelihood needs many metres of driving to
concentrate them. Instead, like Cartographer's global localizer (Hess et al. 2016, after
Olson's correlative matcher, 2009), a search over (x, y, yaw) on the whole map scores the
scan against a smoothed likelihood grid, and its best distinct poses seed the filter; the
particle filter then picks the right one as the robot moves.

Search (coarse-to-fine correlative, branch-and-bound style):
  * score of a pose = mean over the scan's beams of ``exp(-d^2 / 2 sigma^2)``, d the distance
    from the beam endpoint to the nearest occupied cell (the :class:`DistanceField`);
  * precomputation grids ``P_h`` (h = 0..top_level): ``P_h[c]`` is the max of the score grid
    over the ``2^h x 2^h`` cells starting at c, so the score of a block node read from
    ``P_h`` bounds every position inside the block (exactly, for a given heading);
  * all headings (``angle_step``) times all blocks of ``2^top_level`` cells that contain a
    candidate position (free, ``min_clearance`` from walls) are scored at the top level;
    each level keeps the ``keep_per_level`` best nodes and splits them into four children
    (a beam-limited branch and bound: exhaustive B&B in numpy would evaluate far more
    nodes for an ambiguous corridor scan, and we want several hypotheses, not one);
  * leaves (single cells) are refined over +-half an angle step and one cell, then
    non-maximum suppression keeps at most ``max_hypotheses`` poses at least ``nms_xy`` /
    ``nms_yaw`` apart scoring at least ``min_rel_score`` times the best.

Poses are base_link in the map frame (m, rad); the scan's lidar pose in base_link is used.
Deterministic: no randomness at all.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from localization.errors import LocalizationError
from localization.field import DistanceField
from localization.scan import beam_endpoints_base
from planning.geometry import Pose2D, wrap_angle


@dataclass
class MatcherParams:
    """Global scan matcher settings (metres, radians)."""

    sigma: float = 0.15             # score kernel width (m)
    angle_step: float = math.radians(2.0)
    top_level: int = 3              # top blocks of 2^3 = 8 cells (0.4 m at 5 cm)
    n_beams: int = 72               # beams used (subsampled like AMCL)
    max_range: float = 8.0          # longer returns are ignored (angular error grows with range)
    min_clearance: float = 0.12     # candidate base positions at least this far from walls (m)
    keep_per_level: int = 3000
    max_hypotheses: int = 40
    nms_xy: float = 0.6
    nms_yaw: float = math.radians(25.0)
    min_rel_score: float = 0.6
    min_beams: int = 8              # fewer usable beams: no match

    def validate(self) -> None:
        for name in ("sigma", "angle_step", "max_range", "nms_xy", "nms_yaw"):
            if not getattr(self, name) > 0.0:
                raise LocalizationError(f"must be positive, got {getattr(self, name)!r}", file="matcher", field=name)
        if not 0 <= self.top_level <= 6:
            raise LocalizationError(f"must be in 0..6, got {self.top_level}", file="matcher", field="top_level")
        if self.keep_per_level < 1 or self.max_hypotheses < 1 or self.n_beams < 2:
            raise LocalizationError("keep_per_level, max_hypotheses >= 1 and n_beams >= 2 needed",
                                    file="matcher", field="keep_per_level")


@dataclass(frozen=True)
class Hypothesis:
    """A candidate pose of base_link in the map frame and its match score in [0, 1]."""

    pose: Pose2D
    score: float


class GlobalMatcher:
    """Precomputes the pooled score grids of one map once; :meth:`match` searches a scan."""

    def __init__(self, field: DistanceField, params: MatcherParams | None = None):
        self.params = params or MatcherParams()
        self.params.validate()
        p = self.params
        self.field = field
        res = field.resolution
        score = np.exp(-(field.dist.astype(np.float32) ** 2) / np.float32(2.0 * p.sigma ** 2))
        # endpoints beyond the capped distance field score ~0 anyway; out of the map = 0
        self._pad = int(math.ceil(p.max_range / res)) + 2 ** p.top_level + 2
        self._wp = field.width + 2 * self._pad
        levels = [field.padded_table(score.astype(np.float32), self._pad, 0.0)]
        for h in range(1, p.top_level + 1):
            levels.append(_pool_max(levels[-1], 2 ** (h - 1)))
        self._levels = [lv.ravel() for lv in levels]
        valid = field.free & (field.dist >= p.min_clearance)
        vlev = [valid]
        for h in range(1, p.top_level + 1):
            vlev.append(_pool_max(vlev[-1], 2 ** (h - 1)))
        self._valid = vlev
        self.n_candidates = int(valid.sum())

    # ------------------------------------------------------------------------------
    def match(self, scan) -> list[Hypothesis]:
        """Best distinct poses for ``scan`` (best first); empty when the scan has too few beams
        or the map has no candidate position."""
        p = self.params
        pts, _ = beam_endpoints_base(scan, max_beams=p.n_beams, max_range=p.max_range)
        if len(pts) < p.min_beams or self.n_candidates == 0:
            return []
        res = self.field.resolution
        n_ang = int(round(2.0 * math.pi / p.angle_step))
        angles = np.arange(n_ang) * (2.0 * math.pi / n_ang)
        off = self._offsets(pts, angles)

        top = p.top_level
        s = 2 ** top
        vy, vx = np.nonzero(self._valid[top][::s, ::s])
        cx, cy = vx * s, vy * s
        corner = (cy + self._pad) * self._wp + (cx + self._pad)
        # top level: every block x every heading
        P = self._levels[top]
        bounds = np.empty((n_ang, corner.size), dtype=np.float32)
        for a in range(n_ang):
            bounds[a] = P[corner[:, None] + off[a][None, :]].mean(axis=1)
        flat = bounds.ravel()
        k = min(p.keep_per_level, flat.size)
        best = np.argpartition(-flat, k - 1)[:k]
        node_a, node_i = np.divmod(best, corner.size)
        node_x, node_y = cx[node_i], cy[node_i]
        for h in range(top - 1, -1, -1):
            step = 2 ** h
            node_x = np.concatenate([node_x, node_x + step, node_x, node_x + step])
            node_y = np.concatenate([node_y, node_y, node_y + step, node_y + step])
            node_a = np.tile(node_a, 4)
            inside = (node_x < self.field.width) & (node_y < self.field.height)
            node_x, node_y, node_a = node_x[inside], node_y[inside], node_a[inside]
            ok = self._valid[h][node_y, node_x]
            node_x, node_y, node_a = node_x[ok], node_y[ok], node_a[ok]
            sc = self._score(self._levels[h], node_x, node_y, off, node_a)
            k = min(p.keep_per_level, sc.size)
            if k == 0:
                return []
            keep = np.argpartition(-sc, k - 1)[:k]
            node_x, node_y, node_a, sc = node_x[keep], node_y[keep], node_a[keep], sc[keep]
        order = np.argsort(-sc, kind="stable")
        node_x, node_y, node_a, sc = node_x[order], node_y[order], node_a[order], sc[order]
        theta = angles[node_a]
        # refine the most promising leaves over finer headings and one cell
        n_ref = min(sc.size, 4 * p.max_hypotheses)
        rx, ry, rt, rs = self._refine(pts, node_x[:n_ref], node_y[:n_ref], theta[:n_ref], sc[:n_ref])
        xs, ys = self.field.cell_centre(rx, ry)
        return _nms(xs, ys, rt, rs, p)

    def score_at(self, scan, pose: Pose2D) -> float | None:
        """The match score of ``scan`` at ``pose`` (base_link, map frame), on the same grid and
        beams as :meth:`match` (the pose snapped to its cell); None when the scan has too few
        beams or ``pose`` is outside the map."""
        p = self.params
        pts, _ = beam_endpoints_base(scan, max_beams=p.n_beams, max_range=p.max_range)
        if len(pts) < p.min_beams:
            return None
        ix, iy = self.field.to_cell(pose.x, pose.y)
        if not self.field.inside(ix, iy):
            return None
        off = self._offsets(pts, np.array([pose.yaw]))[0]
        corner = (int(iy) + self._pad) * self._wp + (int(ix) + self._pad)
        return float(self._levels[0][corner + off].mean())

    # ------------------------------------------------------------------------------
    def _offsets(self, pts: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """Flat padded-grid offsets (A, B) of the beam endpoints for each heading."""
        res = self.field.resolution
        c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
        ox = np.rint((c * pts[None, :, 0] - s * pts[None, :, 1]) / res).astype(np.int64)
        oy = np.rint((s * pts[None, :, 0] + c * pts[None, :, 1]) / res).astype(np.int64)
        return oy * self._wp + ox

    def _score(self, P: np.ndarray, x: np.ndarray, y: np.ndarray, off: np.ndarray, a: np.ndarray) -> np.ndarray:
        corner = (y + self._pad) * self._wp + (x + self._pad)
        out = np.empty(x.size, dtype=np.float32)
        chunk = 20000
        for i in range(0, x.size, chunk):
            out[i:i + chunk] = P[corner[i:i + chunk, None] + off[a[i:i + chunk]]].mean(axis=1)
        return out

    def _refine(self, pts, x, y, theta, score):
        p = self.params
        d_t = np.array([-0.5, -0.25, 0.0, 0.25, 0.5]) * p.angle_step
        best_x, best_y, best_t, best_s = x.copy(), y.copy(), theta.copy(), score.copy()
        L0 = self._levels[0]
        for dt in d_t:
            t = theta + dt
            off = self._offsets(pts, t)  # one heading per leaf
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    xx, yy = x + dx, y + dy
                    ok = (xx >= 0) & (xx < self.field.width) & (yy >= 0) & (yy < self.field.height)
                    xx, yy = np.clip(xx, 0, self.field.width - 1), np.clip(yy, 0, self.field.height - 1)
                    ok &= self._valid[0][yy, xx]
                    corner = (yy + self._pad) * self._wp + (xx + self._pad)
                    sc = L0[corner[:, None] + off].mean(axis=1)
                    better = ok & (sc > best_s)
                    best_x[better], best_y[better], best_t[better], best_s[better] = xx[better], yy[better], t[better], sc[better]
        order = np.argsort(-best_s, kind="stable")
        return best_x[order], best_y[order], best_t[order], best_s[order]


def _pool_max(a: np.ndarray, s: int) -> np.ndarray:
    """``out[i, j] = max(a[i, j], a[i, j+s], a[i+s, j], a[i+s, j+s])`` (zero/False beyond the edge)."""
    b = a.copy()
    b[:, :-s] = np.maximum(b[:, :-s], a[:, s:])
    c = b.copy()
    c[:-s, :] = np.maximum(c[:-s, :], b[s:, :])
    return c


def _nms(xs, ys, ts, ss, p: MatcherParams) -> list[Hypothesis]:
    if ss.size == 0:
        return []
    floor = p.min_rel_score * float(ss[0])
    chosen: list[int] = []
    for i in range(ss.size):
        if ss[i] < floor or len(chosen) >= p.max_hypotheses:
            break
        if chosen:
            c = np.array(chosen)
            near = (np.hypot(xs[c] - xs[i], ys[c] - ys[i]) < p.nms_xy) & \
                   (np.abs((ts[c] - ts[i] + np.pi) % (2 * np.pi) - np.pi) < p.nms_yaw)
            if near.any():
                continue
        chosen.append(i)
    return [Hypothesis(Pose2D(float(xs[i]), float(ys[i]), wrap_angle(float(ts[i]))), float(ss[i]))
            for i in chosen]

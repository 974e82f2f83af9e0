"""The rendered OAK-D camera of the simulator: RGB preview and aligned depth from the sim world.

Owns :func:`render_rgbd` (the camera image pair the perception pipeline sees) and
:class:`RenderParams` (scene look and sensor realism), plus :func:`render_layers`, the clean
geometric render underneath (true depth, material and object id per pixel), for tests and
ground truth, and :func:`obstacle_shapes` (scenario obstacles at a sim time -> the renderer's
``(kind, params)`` list). Pure numpy/OpenCV on the CPU, no OpenGL.

Frames and units: the world is the ``map`` frame (metres, z up from the floor). The camera
sits at ``camera.mount_*`` in ``base_link`` (its pose given as the TRUE ``Pose2D`` of
``base_link``), looks along base_link's +x; pixels follow :class:`perception.camera.CameraModel`
(``u = cx - fx Y/X``, ``v = cy - fy Z/X``), pixel ``i`` spans ``[i, i+1)`` so its centre is
``i + 0.5``. Depth is the distance along the optical axis (the OAK-D's Z, our camera X) in
millimetres, 0 = no data.

Method. Per image column one 2D ray is cast through the occupancy grid (exact grid-line
crossings, vectorised over all columns, in growing chunks) to the first occupied cell; walls
are the occupied cells extruded to ``wall_height_m`` with a ceiling at that height, so each
pixel of a column is floor, wall or ceiling by comparing its ray slope with the wall's foot
and top (analytic, per pixel). Obstacles (boxes and cylinders, ``obstacle_height_m`` tall,
taller than the camera) are intersected analytically per column. Cones are truncated
circular cones intersected per pixel inside their projected box (a quadratic per pixel) and
z-buffered against the rest. Depth is rendered at the RGB resolution and resized (nearest,
pixel centres) to the depth size, which reproduces the OAK-D's squashed alignment
(x * depth_width/width, y * depth_height/height).

Sensor realism (all in :class:`RenderParams`, all driven by the caller's ``rng``): RGB
luminance noise, exposure and wash-out (bright light lowers saturation: yellow and green fade
first); depth noise ``sigma = k d^2``, small random hole blobs, holes at depth
discontinuities, no data outside ``[min_depth_m, max_depth_m]``, glare on the bright uniform
walls (blobs of zero or wrong depth, more when the wall is close and seen frontally) and the
seed's weak spot of cones in front of a white wall beyond ~2.5 m (part of the cone takes the
wall's depth).
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Iterable, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from planning.errors import InputError
from planning.geometry import Pose2D
from planning.rules import CONE_BASE_RADIUS_M, CONE_HEIGHT_M

# material ids of the label image
FLOOR, WALL, CEILING, BOX, CYLINDER, BAND = 0, 1, 2, 3, 4, 5
CONE_MATERIAL0 = 6          # + index in CONE_COLOURS; unknown colour names: + len(CONE_COLOURS)
CONE_COLOURS = ("red", "orange", "yellow", "blue", "green")

_TEX_RNG_SEED = 20261213    # the floor's fixed texture (part of the scene, not sensor noise)
_TEX_CACHE: dict = {}


def _floor_texture(tile_m: float, amplitude: float) -> Tuple[np.ndarray, float]:
    """A periodic floor texture (relative brightness offsets, float32, 10 x 10 tiles of 32
    texels) and its texel size (m): tile-to-tile variation, fine grain, darker joints."""
    key = (float(tile_m), float(amplitude))
    hit = _TEX_CACHE.get(key)
    if hit is not None:
        return hit
    n_tiles, px = 10, 32
    rng = np.random.default_rng(_TEX_RNG_SEED)
    tiles = np.kron(rng.standard_normal((n_tiles, n_tiles)), np.ones((px, px)))
    grain = cv2.GaussianBlur(rng.standard_normal((n_tiles * px, n_tiles * px)), (0, 0), 0.8)
    grain /= max(float(grain.std()), 1e-9)
    joint = np.zeros((n_tiles * px, n_tiles * px))
    joint[::px, :] = 1.0
    joint[:, ::px] = 1.0
    tex = (amplitude * (0.8 * tiles + 0.6 * grain) - 0.15 * joint).astype(np.float32)
    out = (tex, float(tile_m) / px)
    _TEX_CACHE[key] = out
    return out


@dataclass(frozen=True)
class RenderParams:
    """Scene look (metres, BGR colours) and sensor realism of the rendered camera.

    Set the noise fields to 0 (see :meth:`clean`) for an ideal sensor.
    """

    # --- scene (m) ---
    wall_height_m: float = 2.0            # walls = occupied cells extruded to this; ceiling there
    obstacle_height_m: float = 0.5        # boxes and cylinders (assumed above the camera)
    cone_height_m: float = CONE_HEIGHT_M  # 0.18
    cone_base_radius_m: float = CONE_BASE_RADIUS_M  # 0.075
    cone_top_radius_m: float = 0.014
    band_low: float = 0.42                # white band, fractions of the cone's height
    band_high: float = 0.62
    max_range_m: float = 60.0             # ray casting limit (RGB); depth stops at max_depth_m
    # --- colours (BGR) and shading ---
    wall_bgr: Tuple[int, int, int] = (226, 228, 224)
    floor_bgr: Tuple[int, int, int] = (112, 115, 119)
    ceiling_bgr: Tuple[int, int, int] = (170, 172, 172)
    box_bgr: Tuple[int, int, int] = (60, 76, 98)          # dark brown-grey: low saturation
    cylinder_bgr: Tuple[int, int, int] = (86, 78, 70)     # dark blue-grey
    band_bgr: Tuple[int, int, int] = (240, 240, 240)
    cone_red_bgr: Tuple[int, int, int] = (30, 30, 200)
    cone_orange_bgr: Tuple[int, int, int] = (0, 120, 255)
    cone_yellow_bgr: Tuple[int, int, int] = (0, 220, 240)
    cone_blue_bgr: Tuple[int, int, int] = (200, 80, 20)
    cone_green_bgr: Tuple[int, int, int] = (40, 170, 40)
    unknown_cone_bgr: Tuple[int, int, int] = (128, 128, 128)
    floor_tile_m: float = 0.6             # floor tiles (texture), with darker joints
    floor_texture: float = 0.05           # relative brightness variation of tiles and grain
    distance_falloff: float = 0.015       # brightness loss per metre
    # --- RGB sensor ---
    rgb_noise: float = 2.0                # luminance noise sigma, grey levels
    exposure: float = 1.0                 # gain on all colours (>1 brighter)
    wash: float = 0.0                     # 0..1 mix towards white (bright light: saturation drops)
    # --- depth sensor ---
    depth_noise_k: float = 0.002          # sigma = k * d^2 (m)
    min_depth_m: float = 0.2
    max_depth_m: float = 12.0
    hole_fraction: float = 0.01           # share of small random hole blobs
    hole_blob_px: int = 4                 # their size (RGB pixels)
    edge_jump: float = 0.08               # relative depth jump counted as a discontinuity
    edge_hole_px: int = 1                 # holes this far around a discontinuity
    glare: float = 0.35                   # peak share of glare pixels on a frontal wall at 0 m
    glare_range_m: float = 4.0            # no glare beyond this wall distance
    glare_power: float = 4.0              # frontality exponent (cos of incidence ** power)
    glare_wrong: float = 0.4              # share of glare pixels with a wrong depth (rest: 0)
    glare_blob_px: int = 10               # glare blob scale (RGB pixels)
    bleed_start_m: float = 2.5            # cones farther than this in front of a wall ...
    bleed_max: float = 0.25               # ... lose up to this share of pixels to the wall's depth
    bleed_full_m: float = 8.0             # distance of the maximum

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, what: str) -> None:
            if not ok:
                raise InputError(f"{what}, got {getattr(self, name)!r}", field=f"render.{name}")

        for name in ("wall_height_m", "obstacle_height_m", "cone_height_m", "cone_base_radius_m",
                     "max_range_m", "max_depth_m", "floor_tile_m", "exposure"):
            v = getattr(self, name)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, "expected a number > 0")
        for name in ("rgb_noise", "depth_noise_k", "min_depth_m", "hole_fraction", "glare", "glare_range_m",
                     "glare_power", "bleed_max", "edge_jump", "distance_falloff", "floor_texture"):
            v = getattr(self, name)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0, name, "expected a number >= 0")
        for name in ("wash", "glare_wrong", "band_low", "band_high"):
            v = getattr(self, name)
            need(isinstance(v, (int, float)) and 0.0 <= v <= 1.0, name, "expected a number in [0, 1]")
        need(self.band_low < self.band_high, "band_high", "expected band_low < band_high")
        need(0.0 <= self.cone_top_radius_m < self.cone_base_radius_m, "cone_top_radius_m",
             "expected 0 <= cone_top_radius_m < cone_base_radius_m")
        need(self.min_depth_m < self.max_depth_m, "max_depth_m", "expected min_depth_m < max_depth_m")
        for name in ("hole_blob_px", "glare_blob_px", "edge_hole_px"):
            v = getattr(self, name)
            need(isinstance(v, int) and v >= 0, name, "expected an integer >= 0")

    @classmethod
    def clean(cls, **changes: Any) -> "RenderParams":
        """An ideal sensor: no RGB or depth noise, holes, glare or bleed (scene unchanged)."""
        values = dict(rgb_noise=0.0, depth_noise_k=0.0, hole_fraction=0.0, edge_hole_px=0,
                      glare=0.0, bleed_max=0.0)
        values.update(changes)
        return cls(**values)

    @classmethod
    def bright(cls, **changes: Any) -> "RenderParams":
        """Bright light: colours washed out (the seed's yellow/green failures); at this level
        the default colour detector starts to lose cones."""
        values = dict(exposure=1.3, wash=0.4)
        values.update(changes)
        return cls(**values)

    def cone_bgr(self, colour: str) -> Tuple[int, int, int]:
        """Base BGR colour of a cone colour name (grey for unknown names)."""
        return getattr(self, f"cone_{colour}_bgr", self.unknown_cone_bgr)

    def material_lut(self) -> np.ndarray:
        """(n_materials, 3) float32 BGR of every material id."""
        rows = [self.floor_bgr, self.wall_bgr, self.ceiling_bgr, self.box_bgr, self.cylinder_bgr,
                self.band_bgr] + [self.cone_bgr(c) for c in CONE_COLOURS] + [self.unknown_cone_bgr]
        return np.asarray(rows, dtype=np.float32)


DEFAULT_RENDER_PARAMS = RenderParams()


@dataclass
class RenderLayers:
    """The clean geometric render at the RGB resolution (H, W).

    ``depth_m`` float32 distance along the optical axis (inf where nothing: the horizon of an
    open map); ``material`` uint8 ids (FLOOR, WALL, ...; cones CONE_MATERIAL0 + colour index,
    their band BAND); ``shade`` float32 brightness factor; ``object_id`` int16: the cone's
    index in the given list, -1 elsewhere; per column (W,): ``wall_depth_m`` and
    ``glare_prob`` (share of that column's wall pixels with glare); ``backdrop_depth_m``
    float32 (H, W): the depth of the wall behind a pixel before the cones were drawn (inf
    where that was not a wall).
    """

    depth_m: np.ndarray
    material: np.ndarray
    shade: np.ndarray
    object_id: np.ndarray
    wall_depth_m: np.ndarray
    glare_prob: np.ndarray
    backdrop_depth_m: np.ndarray


# ------------------------------------------------------------------------------------------
# input checks

def _parse_obstacles(obstacles: Iterable) -> Tuple[np.ndarray, np.ndarray]:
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

_PADDED: "weakref.WeakKeyDictionary[Any, np.ndarray]" = weakref.WeakKeyDictionary()


def _padded_occupancy(grid) -> np.ndarray:
    """The grid's occupied cells with a one-cell free border, flattened (cached per grid)."""
    try:
        cached = _PADDED.get(grid)
    except TypeError:           # an unhashable grid-like object
        cached = None
    occ = np.asarray(grid.occupied, dtype=bool)
    if cached is not None and cached.size == (occ.shape[0] + 2) * (occ.shape[1] + 2):
        return cached
    pad = np.zeros((occ.shape[0] + 2, occ.shape[1] + 2), dtype=bool)
    pad[1:-1, 1:-1] = occ
    flat = pad.ravel()
    try:
        _PADDED[grid] = flat
    except TypeError:
        pass
    return flat


def cast_walls(grid, ox: float, oy: float, dx: np.ndarray, dy: np.ndarray,
               max_range: float) -> Tuple[np.ndarray, np.ndarray]:
    """First occupied cell along rays ``(ox, oy) + t (dx, dy)`` (map frame, m; t >= 0).

    Returns ``t`` of the entry point (inf when no wall within ``max_range`` or the map) and
    the face hit: 0 = a face normal to x, 1 = normal to y. Exact: every grid line crossed is
    visited (in chunks that grow, all rays at once); the camera's own cell is not tested.
    """
    res = float(grid.resolution)
    gh, gw = np.asarray(grid.occupied).shape
    occ = _padded_occupancy(grid)
    stride = gw + 2
    gx = (ox - float(grid.origin[0])) / res
    gy = (oy - float(grid.origin[1])) / res
    n = dx.shape[0]
    best = np.full(n, np.inf)
    face = np.zeros(n, dtype=np.int8)
    with np.errstate(divide="ignore", invalid="ignore"):
        dg = (np.asarray(dx, np.float64) / res, np.asarray(dy, np.float64) / res)
        # where the ray leaves the map's box (grid units); beyond it every cell is free
        limit = np.full(n, float(max_range))
        for g0, d, size in ((gx, dg[0], gw), (gy, dg[1], gh)):
            far = np.where(d > 0, (size - g0) / d, np.where(d < 0, -g0 / d, np.inf))
            limit = np.minimum(limit, far)
    axes = []
    for a, (g0, g1, d, d1) in enumerate(((gx, gy, dg[0], dg[1]), (gy, gx, dg[1], dg[0]))):
        step = np.sign(d).astype(np.int64)
        # first line ahead: the next one up when going up, the one at or below when going down
        k0 = np.where(step > 0, math.floor(g0) + 1, math.floor(g0)).astype(np.int64)
        with np.errstate(divide="ignore"):
            inv = np.where(step != 0, 1.0 / np.where(d == 0, 1.0, d), 0.0)
        active = (step != 0) & (limit > 0)
        axes.append([a, g0, g1, d1, step, k0, inv, active, 0])
    chunk = 16
    while any(ax[7].any() for ax in axes):
        for ax in axes:
            a, g0, g1, d1, step, k0, inv, active, j0 = ax
            idx = np.flatnonzero(active)
            if idx.size == 0:
                continue
            j = np.arange(j0, j0 + chunk, dtype=np.int64)
            k = k0[idx, None] + step[idx, None] * j[None, :]        # grid line index
            t = (k - g0) * inv[idx, None]                           # X-depth at the crossing
            cell_a = k - (step[idx, None] < 0)                      # the cell entered
            cell_b = np.floor(g1 + t * d1[idx, None]).astype(np.int64)
            if a == 0:
                cx_, cy_ = cell_a, cell_b
            else:
                cx_, cy_ = cell_b, cell_a
            np.clip(cx_, -1, gw, out=cx_)
            np.clip(cy_, -1, gh, out=cy_)
            hit = occ[(cy_ + 1) * stride + (cx_ + 1)]
            hit &= t <= limit[idx, None]
            any_hit = hit.any(axis=1)
            if any_hit.any():
                rows = np.flatnonzero(any_hit)
                first = np.argmax(hit[rows], axis=1)
                th = t[rows, first]
                r = idx[rows]
                better = th < best[r]
                best[r[better]] = th[better]
                face[r[better]] = a
            ax[7][idx] = t[:, -1] < np.minimum(best[idx], limit[idx])
            ax[8] = j0 + chunk
        chunk = min(chunk * 2, 256)
    return best, face


# ------------------------------------------------------------------------------------------
# obstacles: analytic per column

def _cast_obstacles(boxes: np.ndarray, circles: np.ndarray, ox: float, oy: float,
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
# the clean render

def _pixel_rays(camera) -> Tuple[np.ndarray, np.ndarray]:
    """Camera-frame ray slopes per column (Y/X, (W,)) and per row (Z/X, (H,)) at pixel centres."""
    u = np.arange(camera.width, dtype=np.float64) + 0.5
    v = np.arange(camera.height, dtype=np.float64) + 0.5
    return -(u - camera.cx) / camera.fx, -(v - camera.cy) / camera.fy


def render_layers(grid, cones: Sequence, obstacles: Sequence, camera_pose: Pose2D, camera,
                  params: RenderParams = DEFAULT_RENDER_PARAMS) -> RenderLayers:
    """The noise-free render: depth, material, shade and cone ids per RGB pixel (see RenderLayers).

    Arguments as :func:`render_rgbd`. Deterministic; uses no random numbers.
    """
    p = params
    H, W = int(camera.height), int(camera.width)
    h = float(camera.mount_z)
    cyaw, syaw = math.cos(camera_pose.yaw), math.sin(camera_pose.yaw)
    ox = camera_pose.x + cyaw * camera.mount_x - syaw * camera.mount_y
    oy = camera_pose.y + syaw * camera.mount_x + cyaw * camera.mount_y
    ycol, zrow = _pixel_rays(camera)
    dx = cyaw - syaw * ycol            # world direction of each column per metre of X-depth
    dy = syaw + cyaw * ycol
    boxes, circles = _parse_obstacles(obstacles)

    sw, face = cast_walls(grid, ox, oy, dx, dy, p.max_range_m)
    norm = np.hypot(dx, dy)
    cos_inc = np.where(face == 0, np.abs(dx), np.abs(dy)) / norm
    falloff = 1.0 / (1.0 + p.distance_falloff * np.where(np.isfinite(sw), sw, 0.0))
    wall_shade = np.where(face == 0, 1.0, 0.9) * (0.9 + 0.1 * cos_inc) * falloff
    with np.errstate(invalid="ignore"):
        closeness = np.clip(1.0 - sw / p.glare_range_m, 0.0, 1.0) if p.glare_range_m > 0 else 0.0 * sw
    glare_prob = p.glare * cos_inc ** p.glare_power * closeness
    if p.glare > 0:
        wall_shade = wall_shade * (1.0 + 0.25 * glare_prob / p.glare)   # the glare's bright spot

    # per pixel: floor below the wall's foot, ceiling above its top, wall between; the masks
    # are contiguous runs per column, so masked copies are cheap
    Z = zrow[:, None].astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        foot = (-h / sw).astype(np.float32)[None, :]
        top = ((p.wall_height_m - h) / sw).astype(np.float32)[None, :]
        s_floor = np.where(zrow < 0, -h / zrow, np.inf).astype(np.float32)[:, None]
        s_ceil = np.where(zrow > 0, (p.wall_height_m - h) / zrow, np.inf).astype(np.float32)[:, None]
    is_floor = Z < foot
    is_ceil = Z > top
    depth = np.empty((H, W), dtype=np.float32)
    depth[:] = sw.astype(np.float32)[None, :]
    np.copyto(depth, s_floor, where=is_floor)
    np.copyto(depth, s_ceil, where=is_ceil)
    material = np.full((H, W), WALL, dtype=np.uint8)
    material[is_floor] = FLOOR
    material[is_ceil] = CEILING
    shade = np.empty((H, W), dtype=np.float32)
    shade[:] = wall_shade.astype(np.float32)[None, :]
    shade[is_ceil] = 0.95

    # floor texture (tiles with joints, grain; faded with distance) on the rows looking down
    r0 = int(np.searchsorted(-zrow, 0.0, side="right"))
    if r0 < H:
        tex, texel = _floor_texture(p.floor_tile_m, p.floor_texture)
        size = float(tex.shape[0])
        sf = s_floor[r0:]
        # texel coordinates, the camera's offset wrapped first (float32 keeps its precision)
        tox, toy = (ox / texel) % size, (oy / texel) % size
        mx = np.float32(tox) + sf * (dx / texel).astype(np.float32)[None, :]
        my = np.float32(toy) + sf * (dy / texel).astype(np.float32)[None, :]
        mx -= np.floor(mx * np.float32(1.0 / size)) * np.float32(size)
        my -= np.floor(my * np.float32(1.0 / size)) * np.float32(size)
        t = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        fade = np.clip(1.0 - sf / np.float32(6.0), 0.0, 1.0)
        floor_shade = (1.0 + t * fade) / (1.0 + np.float32(p.distance_falloff) * sf)
        np.copyto(shade[r0:], floor_shade, where=is_floor[r0:])

    # obstacles: nearest per column, in front of the wall
    if boxes.shape[0] or circles.shape[0]:
        so, omat, oshade = _cast_obstacles(boxes, circles, ox, oy, dx, dy)
        so = np.where(so < sw, so, np.inf)
        if np.isfinite(so).any():
            with np.errstate(divide="ignore", invalid="ignore"):
                ofoot = (-h / so).astype(np.float32)[None, :]
                otop = ((p.obstacle_height_m - h) / so).astype(np.float32)[None, :]
            on = (Z >= ofoot) & (Z <= otop)
            np.copyto(depth, so.astype(np.float32)[None, :], where=on)
            np.copyto(material, omat[None, :], where=on)
            oshade = oshade / (1.0 + p.distance_falloff * np.nan_to_num(so, posinf=0.0))
            np.copyto(shade, oshade.astype(np.float32)[None, :], where=on)

    backdrop = depth.copy()
    backdrop[material != WALL] = np.inf
    object_id = np.full((H, W), -1, dtype=np.int16)
    _draw_cones(cones, camera, ox, oy, cyaw, syaw, ycol, zrow, depth, material, shade, object_id, sw, p)
    return RenderLayers(depth_m=depth, material=material, shade=shade, object_id=object_id,
                        wall_depth_m=sw, glare_prob=glare_prob, backdrop_depth_m=backdrop)


def _draw_cones(cones, camera, ox, oy, cyaw, syaw, ycol, zrow, depth, material, shade, object_id,
                wall_depth, p: RenderParams) -> None:
    """Truncated cones, z-buffered into the layers (in place); ``wall_depth`` (W,) culls cones
    wholly behind the walls."""
    if not cones:
        return
    H, W = depth.shape
    h = float(camera.mount_z)
    hc, r0, rt = p.cone_height_m, p.cone_base_radius_m, p.cone_top_radius_m
    za = hc * r0 / (r0 - rt) if r0 > rt else 1e9       # apex height of the full cone
    kk = (r0 / za) ** 2                                # (radius per metre of height)^2
    w = za - h
    band_lo, band_hi = p.band_low * hc, p.band_high * hc
    # light from the camera's side and above (camera frame: x forward, y left, z up)
    L = np.array([-0.55, 0.3, 0.78])
    L /= np.linalg.norm(L)
    colour_index = {c: i for i, c in enumerate(CONE_COLOURS)}
    half = math.atan2(r0 - rt, hc)
    cos_a, sin_a = math.cos(half), math.sin(half)
    near = 0.03
    for ci, cone in enumerate(cones):
        rx, ry = cone.x - ox, cone.y - oy
        Xc = cyaw * rx + syaw * ry
        Yc = -syaw * rx + cyaw * ry
        if Xc + r0 <= near or Xc - r0 > p.max_range_m:
            continue
        xs = np.array([max(Xc - r0, near), max(Xc + r0, near)])
        us = camera.cx - camera.fx * np.array([Yc - r0, Yc + r0])[:, None] / xs[None, :]
        vs = camera.cy - camera.fy * np.array([-h, hc - h])[:, None] / xs[None, :]
        u0 = max(int(math.floor(us.min())) - 1, 0)
        u1 = min(int(math.ceil(us.max())) + 1, W)
        v0 = max(int(math.floor(vs.min())) - 1, 0)
        v1 = min(int(math.ceil(vs.max())) + 1, H)
        if u0 >= u1 or v0 >= v1 or Xc - r0 > wall_depth[u0:u1].max():
            continue
        Yu = ycol[None, u0:u1]
        Zv = zrow[v0:v1, None]
        # (s - Xc)^2 + (s Yu - Yc)^2 = kk (za - h - s Zv)^2 with 0 <= h + s Zv <= hc
        A = 1.0 + Yu * Yu - kk * Zv * Zv
        B = -2.0 * (Xc + Yc * Yu) + 2.0 * kk * w * Zv
        C = Xc * Xc + Yc * Yc - kk * w * w
        disc = B * B - 4.0 * A * C
        sq = np.sqrt(np.maximum(disc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            s1 = (-B - sq) / (2.0 * A)
            s2 = (-B + sq) / (2.0 * A)
        s = np.full(A.shape, np.inf)
        for root in (s1, s2):
            z = h + root * Zv
            ok = (disc >= 0) & (root > near) & (z >= 0.0) & (z <= hc)
            s = np.where(ok & (root < s), root, s)
        # the top cap (seen from above)
        with np.errstate(divide="ignore", invalid="ignore"):
            sc = np.where(Zv < 0, (hc - h) / Zv, np.inf) * np.ones_like(Yu)
        cap = ((sc - Xc) ** 2 + (sc * Yu - Yc) ** 2 <= rt * rt) & (sc > near) & (sc < s)
        s = np.where(cap, sc, s)
        dslice = depth[v0:v1, u0:u1]
        vis = s < dslice
        if not vis.any():
            continue
        s = np.where(vis, s, Xc)                 # finite everywhere from here on
        z = h + s * Zv
        nx, ny = s - Xc, s * Yu - Yc
        rad = np.sqrt(nx * nx + ny * ny) + 1e-12
        # outward unit normal of the side: cos(a) * radial + sin(a) * up, a = the half angle
        lam = (nx * L[0] + ny * L[1]) * (cos_a / rad) + sin_a * L[2]
        lam = np.where(cap, L[2], lam)
        cshade = 0.5 + 0.55 * np.clip(lam, 0.0, 1.0)
        mat_id = CONE_MATERIAL0 + colour_index.get(cone.colour, len(CONE_COLOURS))
        cmat = np.where((z >= band_lo) & (z <= band_hi) & ~cap, BAND, mat_id).astype(np.uint8)
        depth[v0:v1, u0:u1] = np.where(vis, s, dslice)
        material[v0:v1, u0:u1] = np.where(vis, cmat, material[v0:v1, u0:u1])
        shade[v0:v1, u0:u1] = np.where(vis, cshade, shade[v0:v1, u0:u1])
        object_id[v0:v1, u0:u1][vis] = ci


# ------------------------------------------------------------------------------------------
# the sensor

def _blob_field(rng: np.random.Generator, shape: Tuple[int, int], blob_px: int, smooth: bool) -> np.ndarray:
    """Uniform [0, 1) random values on a coarse grid of ``blob_px`` cells, upsampled to ``shape``
    (nearest: square blobs; smooth: bilinear, blobs of irregular shape)."""
    H, W = shape
    b = max(int(blob_px), 1)
    gh, gw = H // b + 2, W // b + 2
    small = rng.random((gh, gw), dtype=np.float32)
    big = cv2.resize(small, (gw * b, gh * b), interpolation=cv2.INTER_LINEAR if smooth else cv2.INTER_NEAREST)
    return big[:H, :W]


def sensor_rgb(layers: RenderLayers, rng: np.random.Generator,
               params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """BGR uint8 image from the layers: material colour x shade x exposure, wash, noise.

    ``rgb_noise`` is the sigma (grey levels at a mid-grey surface) of a uniform luminance
    noise, the same on the three channels.
    """
    p = params
    lut = np.zeros((256, 1, 3), dtype=np.uint8)
    colours = p.material_lut()
    lut[:colours.shape[0], 0, :] = np.clip(np.round(colours), 0, 255).astype(np.uint8)
    m = layers.material
    base = cv2.LUT(cv2.merge([m, m, m]), lut)                    # (H, W, 3) uint8
    gain = np.float32(p.exposure * (1.0 - p.wash))
    lum = layers.shade * gain
    if p.rgb_noise > 0:
        # uniform noise of the given sigma at a surface of grey level 160
        amp = np.float32(p.rgb_noise / 160.0 * math.sqrt(12.0))
        lum = lum + (rng.random(lum.shape, dtype=np.float32) - np.float32(0.5)) * amp
    out = cv2.multiply(base, cv2.merge([lum, lum, lum]), dtype=cv2.CV_8U)   # saturating
    if p.wash > 0:
        w = float(round(255.0 * p.wash))
        out = cv2.add(out, (w, w, w, 0.0))
    return out


def sensor_depth(layers: RenderLayers, camera, rng: np.random.Generator,
                 params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """Aligned depth (depth_height, depth_width) uint16 mm, 0 = no data, from the layers.

    Gaussian noise of sigma ``k d^2`` (drawn on 2 x 2 RGB-pixel cells: stereo noise is
    spatially correlated), wall glare, far-cone bleed, hole blobs, holes at discontinuities,
    no data outside [min_depth_m, max_depth_m]; then resized (nearest pixel centre) to the
    depth image size.
    """
    p = params
    d = layers.depth_m
    H, W = d.shape
    # the seed's weak spot: far cones in front of a white wall take the wall's depth in places
    if p.bleed_max > 0 and p.bleed_full_m > p.bleed_start_m:
        cone_px = layers.object_id >= 0
        rows = np.flatnonzero(cone_px.any(axis=1))
        if rows.size:
            cols = np.flatnonzero(cone_px.any(axis=0))
            r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            dd = d[r0:r1, c0:c1]
            back = layers.backdrop_depth_m[r0:r1, c0:c1]
            with np.errstate(invalid="ignore"):
                prob = np.float32(p.bleed_max) * np.clip(
                    (dd - np.float32(p.bleed_start_m)) / np.float32(p.bleed_full_m - p.bleed_start_m), 0.0, 1.0)
            field = _blob_field(rng, dd.shape, 3, smooth=False)
            bleed = cone_px[r0:r1, c0:c1] & (back <= p.max_depth_m) & (field < prob)
            if bleed.any():
                d = d.copy()
                np.copyto(d[r0:r1, c0:c1], back, where=bleed)
    out = d
    if p.depth_noise_k > 0:
        small = rng.standard_normal(((H + 1) // 2, (W + 1) // 2), dtype=np.float32)
        noise = cv2.resize(small, (small.shape[1] * 2, small.shape[0] * 2),
                           interpolation=cv2.INTER_NEAREST)[:H, :W]
        with np.errstate(invalid="ignore"):
            out = d + np.float32(p.depth_noise_k) * d * d * noise
    with np.errstate(invalid="ignore"):
        valid = (d >= np.float32(p.min_depth_m)) & (d <= np.float32(p.max_depth_m))
    # glare on the bright uniform walls: blobs of zero or wrong depth
    if p.glare > 0 and layers.glare_prob.max() > 0:
        field = _blob_field(rng, (H, W), p.glare_blob_px, smooth=True)
        # a bilinear field is not uniform (it gathers around 0.5): the thresholds are moved
        # so that about glare_prob of a column's wall pixels fall below them
        gp = layers.glare_prob.astype(np.float32)
        thr = (np.float32(0.5) + (gp - np.float32(0.5)) / np.float32(1.6))[None, :]
        glare = (field < thr) & (layers.material == WALL)
        if glare.any():
            thr_wrong = (np.float32(0.5) + (gp * np.float32(p.glare_wrong) - np.float32(0.5))
                         / np.float32(1.6))[None, :]
            wrong = glare & (field < thr_wrong)
            if wrong.any():
                scale = _blob_field(rng, (H, W), p.glare_blob_px, smooth=False) + np.float32(0.5)
                out = out.copy() if out is d else out
                np.copyto(out, d * scale, where=wrong)            # 0.5 .. 1.5 x the true depth
            valid &= ~(glare & ~wrong)
    if p.hole_fraction > 0:
        valid &= _blob_field(rng, (H, W), p.hole_blob_px, smooth=False) >= np.float32(p.hole_fraction)
    if p.edge_hole_px > 0 and p.edge_jump > 0:
        # a depth jump (max / min of a neighbourhood above 1 + edge_jump) leaves a hole
        k = np.ones((2 * int(p.edge_hole_px) + 1,) * 2, np.uint8)
        hi = cv2.dilate(d, k, borderType=cv2.BORDER_REPLICATE)
        lo = cv2.erode(d, k, borderType=cv2.BORDER_REPLICATE)
        valid &= ~(hi > lo * np.float32(1.0 + p.edge_jump))
    with np.errstate(invalid="ignore", over="ignore"):
        mm = out * np.float32(1000.0) + np.float32(0.5)
        valid &= (mm >= 0.0) & (mm < 65535.0)
    mm16 = mm.astype(np.uint16)
    mm16[~valid] = 0
    return cv2.resize(mm16, (int(camera.depth_width), int(camera.depth_height)),
                      interpolation=cv2.INTER_NEAREST_EXACT)


def render_rgbd(grid, cones: Sequence, obstacles: Sequence, camera_pose: Pose2D, camera,
                rng: np.random.Generator, params: Optional[RenderParams] = None
                ) -> Tuple[np.ndarray, np.ndarray]:
    """One OAK-D frame of the simulated world: (bgr uint8 (H, W, 3), depth uint16 mm (DH, DW)).

    ``grid``: planning.maps.OccupancyGrid (walls = occupied cells); ``cones``: objects with
    ``x``, ``y`` (map frame, m) and ``colour`` (planning.rules.Cone); ``obstacles``: the
    obstacles at this instant as ``("box", (xmin, ymin, xmax, ymax))`` or
    ``("circle", (x, y, r))`` (m); ``camera_pose``: the TRUE pose of base_link in the map;
    ``camera``: perception.camera.CameraModel (sizes, intrinsics, mount); ``rng``: the only
    source of noise (same state => same images). Bad obstacles raise planning.errors.InputError.
    """
    p = params or DEFAULT_RENDER_PARAMS
    layers = render_layers(grid, cones, obstacles, camera_pose, camera, p)
    bgr = sensor_rgb(layers, rng, p)
    depth = sensor_depth(layers, camera, rng, p)
    return bgr, depth


__all__ = ["RenderParams", "RenderLayers", "render_rgbd", "render_layers", "sensor_rgb", "sensor_depth",
           "obstacle_shapes",
           "cast_walls", "DEFAULT_RENDER_PARAMS", "FLOOR", "WALL", "CEILING", "BOX", "CYLINDER", "BAND",
           "CONE_MATERIAL0", "CONE_COLOURS"]

"""The rendered OAK-D camera of the simulator: RGB preview and aligned depth from the sim world.

Owns :func:`render_rgbd` (the camera image pair the perception pipeline sees) and
:class:`RenderParams` (scene look and sensor realism), plus :func:`render_layers`, the clean
geometric render underneath (true depth, material and object id per pixel), for tests and
ground truth, and :func:`obstacle_shapes` (scenario obstacles at a sim time -> the renderer's
``(kind, params)`` list). Pure numpy/OpenCV on the CPU, no OpenGL. The public names live
here; the pieces beside it: :mod:`mission.sim.render_params` (RenderParams, material ids,
RenderLayers), :mod:`mission.sim.render_geometry` (walls, obstacles and cones as rays) and
:mod:`mission.sim.render_sensor` (the RGB and depth sensor models).

Frames and units: the world is the ``map`` frame (metres, z up from the floor). The camera
sits at ``camera.mount_*`` in ``base_link`` (its pose given as the TRUE ``Pose2D`` of
``base_link``), looks along base_link's +x; pixels follow :class:`perception.camera.CameraModel`
(``u = cx - fx Y/X``, ``v = cy - fy Z/X``), pixel ``i`` spans ``[i, i+1)`` so its centre is
``i + 0.5``. Depth is the distance along the optical axis (the OAK-D's Z, our camera X) in
millimetres, 0 = no data.

Method. Per image column one 2D ray is cast through the occupancy grid (exact grid-line
crossings, vectorised over all columns, in growing chunks, each ray starting at the first of
the map's occupied rectangles it meets) to the first occupied cell; walls
are the occupied cells extruded to ``wall_height_m`` with a ceiling at that height, so each
pixel of a column is floor, wall or ceiling by comparing its ray slope with the wall's foot
and top (analytic, per pixel). Obstacles (boxes and cylinders, ``obstacle_height_m`` tall,
taller than the camera) are intersected analytically per column. Cones are truncated
circular cones intersected per pixel inside their projected box (a quadratic per pixel) and
z-buffered against the rest. Depth is rendered at the RGB resolution and resized (nearest,
pixel centres) to the depth size, which reproduces the OAK-D's squashed alignment
(x * depth_width/width, y * depth_height/height).
Work arrays come from a per-thread :class:`mission.sim.render_params.Scratch`
(``render_rgbd``'s layers too); the images returned and ``render_layers``' layers are new arrays.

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
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple, Optional, Sequence, Tuple

import cv2
import numpy as np

from mission.sim.render_geometry import (cast_obstacles, parse_obstacles, cast_walls, cone_pixel_box,
                                         cone_surface, obstacle_shapes)
from mission.sim.render_params import (BAND, BOX, CEILING, CONE_COLOURS, CONE_MATERIAL0, CYLINDER,
                                       DEFAULT_RENDER_PARAMS, FLOOR, WALL, Alloc, RenderLayers, RenderParams,
                                       fresh, thread_scratch)
from mission.sim.render_sensor import rgb_noise_bytes, sensor_depth, sensor_rgb, sensor_rgb_from_noise
from planning.geometry import Pose2D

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


# ------------------------------------------------------------------------------------------
# the clean render

def _pixel_rays(camera) -> Tuple[np.ndarray, np.ndarray]:
    """Camera-frame ray slopes per column (Y/X, (W,)) and per row (Z/X, (H,)) at pixel centres."""
    u = np.arange(camera.width, dtype=np.float64) + 0.5
    v = np.arange(camera.height, dtype=np.float64) + 0.5
    return -(u - camera.cx) / camera.fx, -(v - camera.cy) / camera.fy


class _Rays(NamedTuple):
    """The camera's rays in the map frame: optical centre ``(ox, oy)`` at height ``h`` (m),
    heading ``(cyaw, syaw)``, per-column slope ``ycol`` (W,) and world direction ``dx``, ``dy``
    per metre of X-depth, per-row slope ``zrow`` (H,) and ``Z`` (H, 1) float32."""

    ox: float
    oy: float
    h: float
    cyaw: float
    syaw: float
    ycol: np.ndarray
    zrow: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    Z: np.ndarray


def _camera_rays(camera_pose: Pose2D, camera) -> _Rays:
    """The rays of ``camera`` mounted on base_link at ``camera_pose`` (map frame)."""
    cyaw, syaw = math.cos(camera_pose.yaw), math.sin(camera_pose.yaw)
    ox = camera_pose.x + cyaw * camera.mount_x - syaw * camera.mount_y
    oy = camera_pose.y + syaw * camera.mount_x + cyaw * camera.mount_y
    ycol, zrow = _pixel_rays(camera)
    dx = cyaw - syaw * ycol            # world direction of each column per metre of X-depth
    dy = syaw + cyaw * ycol
    return _Rays(ox, oy, float(camera.mount_z), cyaw, syaw, ycol, zrow, dx, dy,
                 zrow[:, None].astype(np.float32))


def _wall_shading(face: np.ndarray, sw: np.ndarray, rays: _Rays, p: RenderParams):
    """Per column (W,): the wall's brightness factor and its glare probability."""
    dx, dy = rays.dx, rays.dy
    norm = np.hypot(dx, dy)
    cos_inc = np.where(face == 0, np.abs(dx), np.abs(dy)) / norm
    falloff = 1.0 / (1.0 + p.distance_falloff * np.where(np.isfinite(sw), sw, 0.0))
    wall_shade = np.where(face == 0, 1.0, 0.9) * (0.9 + 0.1 * cos_inc) * falloff
    with np.errstate(invalid="ignore"):
        closeness = np.clip(1.0 - sw / p.glare_range_m, 0.0, 1.0) if p.glare_range_m > 0 else 0.0 * sw
    glare_prob = p.glare * cos_inc ** p.glare_power * closeness
    if p.glare > 0:
        wall_shade = wall_shade * (1.0 + 0.25 * glare_prob / p.glare)   # the glare's bright spot
    return wall_shade, glare_prob


def _room(sw: np.ndarray, wall_shade: np.ndarray, rays: _Rays, p: RenderParams, H: int, W: int,
          out: Alloc, new: Alloc):
    """Floor below the wall's foot, ceiling above its top, wall between, per pixel:
    (depth, material, shade, floor rows from ``f0`` on: ``(f0, is_floor (H - f0, W))``,
    s_floor (H, 1) floor depth per row). Layers from ``out``, work arrays from ``new``."""
    # per column the ceiling is the rows above the horizon with Z > top, the floor those below
    # with Z < foot; Z falls with the row, so only the bands that hold any are compared
    h, zrow, Z = rays.h, rays.zrow, rays.Z
    with np.errstate(divide="ignore", invalid="ignore"):
        foot = (-h / sw).astype(np.float32)[None, :]
        top = ((p.wall_height_m - h) / sw).astype(np.float32)[None, :]
        s_floor = np.where(zrow < 0, -h / zrow, np.inf).astype(np.float32)[:, None]
        s_ceil = np.where(zrow > 0, (p.wall_height_m - h) / zrow, np.inf).astype(np.float32)[:, None]
    depth = out("depth", (H, W), np.float32)
    depth[:] = sw.astype(np.float32)[None, :]
    material = out("material", (H, W), np.uint8)
    material.fill(WALL)
    shade = out("shade", (H, W), np.float32)
    shade[:] = wall_shade.astype(np.float32)[None, :]
    neg_z = -Z[:, 0]                                    # ascending
    top_ok = ~np.isnan(top[0])
    c1 = int(np.searchsorted(neg_z, -top[0][top_ok], side="left").max(initial=0))
    f0 = int(np.searchsorted(neg_z, -foot[0], side="right").min(initial=H))
    if c1 > 0:
        is_ceil = np.greater(Z[:c1], top, out=new("room.ceil", (c1, W), bool))
        np.copyto(depth[:c1], s_ceil[:c1], where=is_ceil)
        np.copyto(material[:c1], CEILING, where=is_ceil)
        np.copyto(shade[:c1], np.float32(0.95), where=is_ceil)
    is_floor = np.less(Z[f0:], foot, out=new("room.floor", (H - f0, W), bool))
    np.copyto(depth[f0:], s_floor[f0:], where=is_floor)
    np.copyto(material[f0:], FLOOR, where=is_floor)
    return depth, material, shade, (f0, is_floor), s_floor


def _texture_floor(shade: np.ndarray, floor: Tuple[int, np.ndarray], s_floor: np.ndarray, rays: _Rays,
                   p: RenderParams, new: Alloc) -> None:
    """Floor texture (tiles with joints, grain; faded with distance) on the floor pixels
    (``floor``: rows from ``f0`` on and their mask), into ``shade`` in place."""
    f0, is_floor = floor
    if f0 >= shade.shape[0]:
        return
    tex, texel = _floor_texture(p.floor_tile_m, p.floor_texture)
    size = float(tex.shape[0])
    sf = s_floor[f0:]
    shape = is_floor.shape
    # texel coordinates, the camera's offset wrapped first (float32 keeps its precision)
    tox, toy = (rays.ox / texel) % size, (rays.oy / texel) % size
    tmp = new("floor.tmp", shape, np.float32)
    maps = []
    for name, d, to in (("floor.mx", rays.dx, tox), ("floor.my", rays.dy, toy)):
        m = np.multiply(sf, (d / texel).astype(np.float32)[None, :], out=new(name, shape, np.float32))
        m += np.float32(to)
        np.multiply(m, np.float32(1.0 / size), out=tmp)
        np.floor(tmp, out=tmp)
        tmp *= np.float32(size)
        m -= tmp
        maps.append(m)
    t = cv2.remap(tex, maps[0], maps[1], cv2.INTER_LINEAR, dst=tmp, borderMode=cv2.BORDER_WRAP)
    t *= np.clip(1.0 - sf / np.float32(6.0), 0.0, 1.0)      # fade
    t += 1.0
    t /= 1.0 + np.float32(p.distance_falloff) * sf
    np.copyto(shade[f0:], t, where=is_floor)


_FAN_MARGIN = 1e-3   # rad: obstacles this far outside the columns' fan are still cast


def _obstacles_in_fan(boxes: np.ndarray, circles: np.ndarray, rays: _Rays) -> Tuple[np.ndarray, np.ndarray]:
    """The boxes and circles whose bounding circle reaches into the fan of the column rays
    (in front of the camera, within the outer columns' bearings plus ``_FAN_MARGIN``), or
    holds the camera: the others meet no column ray, so leaving them out of the cast changes
    no pixel (view-frustum culling)."""
    if not (boxes.shape[0] or circles.shape[0]):
        return boxes, circles
    lo, hi = math.atan(float(rays.ycol.min())), math.atan(float(rays.ycol.max()))

    def keep(cx: float, cy: float, radius: float) -> bool:
        rx, ry = cx - rays.ox, cy - rays.oy
        X = rays.cyaw * rx + rays.syaw * ry
        Y = -rays.syaw * rx + rays.cyaw * ry
        dist = math.hypot(X, Y)
        if dist <= radius * (1.0 + 1e-9) + 1e-9:
            return True
        half = math.asin(min(radius / dist, 1.0)) + _FAN_MARGIN
        bearing = math.atan2(Y, X)
        return bearing + half >= lo and bearing - half <= hi

    # a few obstacles: plain floats cost less than numpy's per-call overhead
    if boxes.shape[0]:
        boxes = boxes[[keep(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * math.hypot(x1 - x0, y1 - y0))
                       for x0, y0, x1, y1 in boxes.tolist()]]
    if circles.shape[0]:
        circles = circles[[keep(x, y, r) for x, y, r in circles.tolist()]]
    return boxes, circles


def _draw_obstacles(boxes: np.ndarray, circles: np.ndarray, sw: np.ndarray, rays: _Rays, depth: np.ndarray,
                    material: np.ndarray, shade: np.ndarray, p: RenderParams, new: Alloc) -> None:
    """Boxes and cylinders, the nearest per column in front of the wall, into the layers in place."""
    boxes, circles = _obstacles_in_fan(boxes, circles, rays)
    if not (boxes.shape[0] or circles.shape[0]):
        return
    h, Z = rays.h, rays.Z
    so, omat, oshade = cast_obstacles(boxes, circles, rays.ox, rays.oy, rays.dx, rays.dy)
    so = np.where(so < sw, so, np.inf)
    if not np.isfinite(so).any():
        return
    # only the columns that see one (from the first to the last)
    cols = np.flatnonzero(np.isfinite(so))
    c0, c1 = int(cols[0]), int(cols[-1]) + 1
    so = so[c0:c1]
    hit = np.isfinite(so)
    with np.errstate(divide="ignore", invalid="ignore"):
        ofoot = np.where(hit, -h / so, np.inf).astype(np.float32)[None, :]     # columns without one: none
        otop = ((p.obstacle_height_m - h) / so).astype(np.float32)[None, :]
    # the rows between the highest top and the lowest foot (Z falls with the row)
    neg_z = -Z[:, 0]
    r0 = int(np.searchsorted(neg_z, -float(otop[0][hit].max()), side="left"))
    r1 = int(np.searchsorted(neg_z, -float(ofoot[0][hit].min()), side="right"))
    if r1 <= r0:
        return
    win = (slice(r0, r1), slice(c0, c1))
    on = np.greater_equal(Z[r0:r1], ofoot, out=new("obstacles.on", (r1 - r0, c1 - c0), bool))
    on &= np.less_equal(Z[r0:r1], otop, out=new("obstacles.tmp", on.shape, bool))
    np.copyto(depth[win], so.astype(np.float32)[None, :], where=on)
    np.copyto(material[win], omat[None, c0:c1], where=on)
    oshade = oshade[c0:c1] / (1.0 + p.distance_falloff * np.nan_to_num(so, posinf=0.0))
    np.copyto(shade[win], oshade.astype(np.float32)[None, :], where=on)


def _render(grid, cones: Sequence, obstacles: Sequence, camera_pose: Pose2D, camera, p: RenderParams,
            out: Alloc) -> RenderLayers:
    """:func:`render_layers` with the layers' arrays from ``out``."""
    new = thread_scratch()
    H, W = int(camera.height), int(camera.width)
    rays = _camera_rays(camera_pose, camera)
    boxes, circles = parse_obstacles(obstacles)
    sw, face = cast_walls(grid, rays.ox, rays.oy, rays.dx, rays.dy, p.max_range_m)
    wall_shade, glare_prob = _wall_shading(face, sw, rays, p)
    depth, material, shade, floor, s_floor = _room(sw, wall_shade, rays, p, H, W, out, new)
    _texture_floor(shade, floor, s_floor, rays, p, new)
    _draw_obstacles(boxes, circles, sw, rays, depth, material, shade, p, new)
    backdrop = out("backdrop", (H, W), np.float32)
    np.copyto(backdrop, depth)
    not_wall = np.not_equal(material, WALL, out=new("layers.mask", (H, W), bool))
    np.copyto(backdrop, np.float32(np.inf), where=not_wall)
    object_id = out("object_id", (H, W), np.int16)
    object_id.fill(-1)
    window = _draw_cones(cones, camera, rays, depth, material, shade, object_id, sw, p)
    return RenderLayers(depth_m=depth, material=material, shade=shade, object_id=object_id,
                        wall_depth_m=sw, glare_prob=glare_prob, backdrop_depth_m=backdrop,
                        cone_window=window or (0, 0, 0, 0))


def render_layers(grid, cones: Sequence, obstacles: Sequence, camera_pose: Pose2D, camera,
                  params: RenderParams = DEFAULT_RENDER_PARAMS) -> RenderLayers:
    """The noise-free render: depth, material, shade and cone ids per RGB pixel (see RenderLayers).

    Arguments as :func:`render_rgbd`. Deterministic; uses no random numbers. New arrays.
    """
    return _render(grid, cones, obstacles, camera_pose, camera, params, fresh)


# light on the cones: from the camera's side and above (camera frame: x forward, y left, z up)
_CONE_LIGHT = np.array([-0.55, 0.3, 0.78])
_CONE_LIGHT /= np.linalg.norm(_CONE_LIGHT)


def _draw_cones(cones, camera, rays: _Rays, depth, material, shade, object_id, wall_depth,
                p: RenderParams) -> Optional[Tuple[int, int, int, int]]:
    """Truncated cones, z-buffered into the layers (in place); ``wall_depth`` (W,) culls cones
    wholly behind the walls. Returns the window ``(v0, v1, u0, u1)`` (rows, columns; half-open)
    that holds every cone pixel, None when none is seen."""
    window = None
    if not cones:
        return window
    H, W = depth.shape
    h = rays.h
    hc, r0, rt = p.cone_height_m, p.cone_base_radius_m, p.cone_top_radius_m
    band_lo, band_hi = p.band_low * hc, p.band_high * hc
    L = _CONE_LIGHT
    colour_index = {c: i for i, c in enumerate(CONE_COLOURS)}
    half = math.atan2(r0 - rt, hc)
    cos_a, sin_a = math.cos(half), math.sin(half)
    near = 0.03
    for ci, cone in enumerate(cones):
        rx, ry = cone.x - rays.ox, cone.y - rays.oy
        Xc = rays.cyaw * rx + rays.syaw * ry
        Yc = -rays.syaw * rx + rays.cyaw * ry
        if Xc + r0 <= near or Xc - r0 > p.max_range_m:
            continue
        u0, u1, v0, v1 = cone_pixel_box(Xc, Yc, camera, h, hc, r0, near, W, H)
        if u0 >= u1 or v0 >= v1 or Xc - r0 > wall_depth[u0:u1].max():
            continue
        Yu = rays.ycol[None, u0:u1]
        Zv = rays.zrow[v0:v1, None]
        s, cap = cone_surface(Xc, Yc, Yu, Zv, h, hc, r0, rt, near)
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
        cshade = 0.5 + 0.55 * np.minimum(np.maximum(lam, 0.0), 1.0)
        mat_id = CONE_MATERIAL0 + colour_index.get(cone.colour, len(CONE_COLOURS))
        cmat = np.where((z >= band_lo) & (z <= band_hi) & ~cap, BAND, mat_id).astype(np.uint8)
        np.copyto(dslice, s, where=vis)
        np.copyto(material[v0:v1, u0:u1], cmat, where=vis)
        np.copyto(shade[v0:v1, u0:u1], cshade, where=vis)
        np.copyto(object_id[v0:v1, u0:u1], ci, where=vis)
        window = ((v0, v1, u0, u1) if window is None else
                  (min(window[0], v0), max(window[1], v1), min(window[2], u0), max(window[3], u1)))
    return window


def _LAYERS(name: str, shape: Tuple[int, ...], dtype) -> np.ndarray:
    """render_rgbd's layers: work arrays of the thread's Scratch (its images are new)."""
    return thread_scratch()("layers." + name, shape, dtype)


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
    layers = _render(grid, cones, obstacles, camera_pose, camera, p, _LAYERS)   # reused from frame to frame
    noise = rgb_noise_bytes(layers.shade.shape, rng, p)     # drawn first, as sensor_rgb would
    worker = _rgb_worker()
    if worker is None:
        return sensor_rgb_from_noise(layers, noise, p), sensor_depth(layers, camera, rng, p)
    rgb_job = worker.submit(sensor_rgb_from_noise, layers, noise, p)   # beside the depth sensor
    depth = sensor_depth(layers, camera, rng, p)
    return rgb_job.result(), depth


# The RGB sensor runs on a thread of its own beside the depth sensor (numpy and OpenCV release
# the GIL in their loops): the same images (it draws its random bytes before the depth sensor
# draws, in the same order as one thread would), less wall time per frame on two or more cores.
# One worker per process (made anew in a forked child); none on a single core.
_WORKER: dict = {}
_WORKER_LOCK = threading.Lock()


def _rgb_worker() -> Optional[ThreadPoolExecutor]:
    with _WORKER_LOCK:
        if "pool" not in _WORKER:
            _WORKER["pool"] = (ThreadPoolExecutor(1, thread_name_prefix="render-rgb")
                               if (os.cpu_count() or 1) > 1 else None)
        return _WORKER["pool"]


def _forget_worker() -> None:
    _WORKER.clear()       # the child of a fork has no worker thread: make one when needed
    global _WORKER_LOCK
    _WORKER_LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_worker)


__all__ = ["RenderParams", "RenderLayers", "render_rgbd", "render_layers", "sensor_rgb", "sensor_depth",
           "obstacle_shapes",
           "cast_walls", "DEFAULT_RENDER_PARAMS", "FLOOR", "WALL", "CEILING", "BOX", "CYLINDER", "BAND",
           "CONE_MATERIAL0", "CONE_COLOURS"]

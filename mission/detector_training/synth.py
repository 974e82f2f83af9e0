"""Labelled synthetic cone frames from the project's renderer, with domain randomisation.

:func:`make_frame(seed)` builds a random scene (a room, a corridor or open ground; 0-12 cones
of the five colours; box and cylinder obstacles), renders its geometry with
:func:`mission.sim.render.render_layers` (depth, material, shade and cone id per pixel) and
paints it with random looks: floor, wall and sky colours and textures, floor lines, clutter,
light gain and tint, cone hue/saturation/value within each colour's band, white, black or no
band, then sensor effects (noise, Gaussian or motion blur, JPEG). The labels are exact: each
cone's box is the bounding box of its visible pixels (RGB pixels, x2/y2 exclusive edges).

Cameras: ``oakd`` (the OAK-D preview, 400 x 400, fx 322.03, fy 429.4, 0.18-0.35 m up: the
robot's view), ``wide`` (a wide car-camera strip, 640 x 150-200, 0.6-1.3 m up) and
``portrait`` (a phone held near the floor, 360 x 640). Distances 0.5-8 m for the robot's view
(further for the wide camera). Same seed => same frame (numpy Generator seeded with it).

Class ids follow the data sets' classes.txt: 0 red, 1 orange, 2 yellow, 3 blue, 4 green.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from mission.sim.render import (BAND, CEILING, CONE_MATERIAL0, DEFAULT_RENDER_PARAMS, FLOOR, WALL, RenderParams,
                                render_layers, sensor_rgb)
from perception.camera import CameraModel
from planning.geometry import Pose2D
from planning.maps import OccupancyGrid
from planning.rules import Cone

CLASS_NAMES = ("red", "orange", "yellow", "blue", "green")
#: hue bands (OpenCV 0-179) each colour class is painted in; red wraps around 0
CLASS_HUES = {0: (-7.0, 4.0), 1: (7.0, 17.0), 2: (22.0, 33.0), 3: (100.0, 122.0), 4: (45.0, 75.0)}
CAMERA_KINDS = ("oakd", "wide", "portrait")
CAMERA_WEIGHTS = (0.6, 0.2, 0.2)
MIN_VISIBLE_PX = 15          # fewer visible cone pixels (or a box under 4 px tall): an ignore region


@dataclass
class SynthFrame:
    """One frame: ``bgr`` uint8 (H, W, 3); ``boxes`` (N, 4) float32 x1, y1, x2, y2 (px);
    ``classes`` (N,) int64 colour ids; ``ignore`` (M, 4) boxes of barely visible cones."""

    bgr: np.ndarray
    boxes: np.ndarray
    classes: np.ndarray
    ignore: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    camera: str = "oakd"


def _camera(rng: np.random.Generator, kind: str) -> CameraModel:
    if kind == "oakd":
        return CameraModel(mount_z=float(rng.uniform(0.18, 0.35)))
    if kind == "wide":
        h = int(rng.integers(150, 201))
        f = float(rng.uniform(280, 380))
        return CameraModel(fx=f, fy=f, cx=320.0, cy=float(rng.uniform(0.25, 0.45) * h), width=640, height=h,
                           mount_z=float(rng.uniform(0.6, 1.3)))
    f = float(rng.uniform(380, 520))
    return CameraModel(fx=f, fy=f, cx=180.0, cy=float(rng.uniform(0.35, 0.6) * 640), width=360, height=640,
                       mount_z=float(rng.uniform(0.1, 0.6)))


def _grid(rng: np.random.Generator, scene: str) -> OccupancyGrid:
    """Walls around the camera at the origin: a room, a corridor or nothing (open ground)."""
    res, half = 0.1, 30.0
    n = int(2 * half / res)
    occ = np.zeros((n, n), bool)
    if scene != "open":
        if scene == "corridor":
            w = rng.uniform(1.4, 4.0)
            y0 = -rng.uniform(0.3, w - 0.3)
            box = (-rng.uniform(1, 5), y0, rng.uniform(8, 28), y0 + w)
        else:
            box = (-rng.uniform(1, 8), -rng.uniform(1.5, 10), rng.uniform(3, 25), rng.uniform(1.5, 10))
        ix0, iy0 = (int((box[0] + half) / res), int((box[1] + half) / res))
        ix1, iy1 = (int((box[2] + half) / res), int((box[3] + half) / res))
        occ[:, :] = True
        occ[iy0:iy1, ix0:ix1] = False
        for _ in range(int(rng.integers(0, 4))):          # pillars and wall stubs
            px, py = rng.integers(ix0, ix1), rng.integers(iy0, iy1)
            if abs(px - half / res) < 8 and abs(py - half / res) < 8:
                continue
            occ[py:py + int(rng.integers(2, 12)), px:px + int(rng.integers(2, 12))] = True
        occ[int(half / res) - 3:int(half / res) + 3, int(half / res) - 3:int(half / res) + 3] = False
    return OccupancyGrid.from_occupied(occ, res, origin=(-half, -half))


def _hsv_to_bgr(h: float, s: float, v: float) -> np.ndarray:
    px = np.uint8([[[int(round(h)) % 180, int(np.clip(s, 0, 255)), int(np.clip(v, 0, 255))]]])
    return cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0].astype(np.float32)


def cone_colour(rng: np.random.Generator, cls: int) -> np.ndarray:
    """A BGR cone colour of class ``cls`` within its hue band (saturated, bright)."""
    lo, hi = CLASS_HUES[cls]
    v_lo = 170 if cls == 2 else 130          # a dark yellow turns olive: not a yellow cone
    return _hsv_to_bgr(rng.uniform(lo, hi), rng.uniform(150, 255), rng.uniform(v_lo, 255))


def _surface(rng: np.random.Generator, dull: bool = True) -> np.ndarray:
    """A random surface colour: mostly dull greys, beiges and tints."""
    if dull or rng.random() < 0.8:
        return _hsv_to_bgr(rng.uniform(0, 180), rng.uniform(0, 70), rng.uniform(50, 230))
    return _hsv_to_bgr(rng.uniform(0, 180), rng.uniform(0, 255), rng.uniform(40, 255))


def _noise_field(rng: np.random.Generator, shape: Tuple[int, int], cell: float) -> np.ndarray:
    """Smooth zero-mean noise of unit-ish amplitude with blobs of about ``cell`` pixels."""
    H, W = shape
    gh, gw = max(2, int(H / cell) + 2), max(2, int(W / cell) + 2)
    small = rng.standard_normal((gh, gw)).astype(np.float32)
    return cv2.resize(small, (W, H), interpolation=cv2.INTER_CUBIC)


def _place_cones(rng, cam: CameraModel, kind: str, grid: OccupancyGrid, pose: Pose2D, r0: float
                 ) -> Tuple[List[Cone], List[int]]:
    n = int(rng.choice([0, 1, 2, 3, 4, 5, 6, 8, 10, 12], p=[.05, .12, .15, .15, .13, .12, .1, .08, .06, .04]))
    d_lo, d_hi = {"oakd": (0.5, 8.0), "wide": (2.0, 25.0), "portrait": (0.4, 8.0)}[kind]
    cones: List[Cone] = []
    classes: List[int] = []
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    occ = np.asarray(grid.occupied)
    for _ in range(n * 4):
        if len(cones) >= n:
            break
        X = math.exp(rng.uniform(math.log(d_lo), math.log(d_hi)))
        Y = rng.uniform(-1.05, 1.05) * X * (cam.width / 2.0) / cam.fx
        wx, wy = pose.x + c * X - s * Y, pose.y + s * X + c * Y
        ix = int((wx - grid.origin[0]) / grid.resolution)
        iy = int((wy - grid.origin[1]) / grid.resolution)
        if not (0 <= ix < occ.shape[1] and 0 <= iy < occ.shape[0]) or occ[max(iy - 1, 0):iy + 2, max(ix - 1, 0):ix + 2].any():
            continue
        if any(math.hypot(wx - k.x, wy - k.y) < 2.2 * r0 for k in cones):
            continue
        cls = int(rng.integers(0, 5))
        cones.append(Cone(wx, wy, CLASS_NAMES[cls]))
        classes.append(cls)
    return cones, classes


def _obstacles(rng, pose: Pose2D) -> list:
    out = []
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    for _ in range(int(rng.integers(0, 4))):
        X, Y = rng.uniform(1.0, 10.0), rng.uniform(-4, 4)
        wx, wy = pose.x + c * X - s * Y, pose.y + s * X + c * Y
        if rng.random() < 0.5:
            r = rng.uniform(0.05, 0.4)
            out.append(("circle", (wx, wy, r)))
        else:
            a, b = rng.uniform(0.1, 0.8), rng.uniform(0.1, 0.8)
            out.append(("box", (wx - a, wy - b, wx + a, wy + b)))
    return out


def _paint(rng, layers, cones_cls: Sequence[int], open_scene: bool) -> np.ndarray:
    """BGR float32 image of the layers with random looks (before sensor effects)."""
    mat, shade, oid = layers.material, layers.shade, layers.object_id
    H, W = mat.shape
    img = np.empty((H, W, 3), np.float32)
    tex = 1.0 + rng.uniform(0.0, 0.25) * _noise_field(rng, (H, W), rng.uniform(4, 60))
    # floor, walls, ceiling
    floor = _surface(rng)
    wall = _surface(rng)
    img[:] = wall
    img[mat == FLOOR] = floor
    img[mat == CEILING] = _surface(rng)
    if open_scene:
        sky = (mat == WALL) & ~np.isfinite(layers.depth_m)
        top, bottom = _surface(rng), _surface(rng)
        if rng.random() < 0.6:
            top = _hsv_to_bgr(rng.uniform(95, 115), rng.uniform(40, 160), rng.uniform(150, 255))
        ramp = np.linspace(0.0, 1.0, H, dtype=np.float32)[:, None, None]
        grad = top[None, None, :] * (1 - ramp) + bottom[None, None, :] * ramp
        img = np.where(sky[:, :, None], grad, img)
        # far clutter along the horizon: buildings, trees, vehicles (random rectangles)
        rows = np.flatnonzero(sky.any(axis=1))
        if rows.size:
            horizon = int(rows.max()) + 1
            for _ in range(int(rng.integers(0, 25))):
                w, h = int(rng.integers(4, max(5, W // 6))), int(rng.integers(2, max(3, H // 5)))
                x = int(rng.integers(0, W))
                col = _surface(rng, dull=rng.random() < 0.85)
                region = np.zeros((H, W), bool)
                region[max(horizon - h, 0):horizon, x:x + w] = True
                img[region & sky] = col
    # boxes/cylinders: any colour, sometimes saturated (distractors)
    for m in (3, 4):
        sel = mat == m
        if sel.any():
            img[sel] = _surface(rng, dull=rng.random() < 0.6)
    # floor lines (lane markings, tile joints)
    fl = (mat == FLOOR)
    if fl.any() and rng.random() < 0.5:
        lines = np.zeros((H, W), np.uint8)
        for _ in range(int(rng.integers(1, 4))):
            p1 = (int(rng.integers(-W, 2 * W)), H)
            p2 = (int(rng.integers(0, W)), int(rng.integers(0, H)))
            cv2.line(lines, p1, p2, 255, int(rng.integers(1, 8)))
        col = _hsv_to_bgr(rng.uniform(0, 180), rng.uniform(0, 40), rng.uniform(180, 255)) if rng.random() < 0.7 \
            else _surface(rng, dull=False)
        img[(lines > 0) & fl] = col
    # wall clutter: doors, posters, radiators
    wl = (mat == WALL) & np.isfinite(layers.depth_m)
    if wl.any():
        for _ in range(int(rng.integers(0, 6))):
            x, y = int(rng.integers(0, W)), int(rng.integers(0, H))
            w, h = int(rng.integers(5, W // 3 + 6)), int(rng.integers(5, H // 3 + 6))
            region = np.zeros((H, W), bool)
            region[y:y + h, x:x + w] = True
            img[region & wl] = _surface(rng, dull=rng.random() < 0.8)
    img *= tex[:, :, None]
    # cones and their bands
    for i, cls in enumerate(cones_cls):
        sel = oid == i
        if not sel.any():
            continue
        body = cone_colour(rng, cls)
        r = rng.random()
        band = np.array([235, 235, 235], np.float32) * rng.uniform(0.85, 1.05) if r < 0.6 else (
            np.array([30, 30, 30], np.float32) * rng.uniform(0.5, 1.5) if r < 0.8 else body)
        img[sel & (mat >= CONE_MATERIAL0)] = body
        img[sel & (mat == BAND)] = band
    gain = rng.uniform(0.55, 1.35)
    tint = rng.uniform(0.92, 1.08, size=3).astype(np.float32)
    img *= (shade * gain)[:, :, None] * tint[None, None, :]
    return img


def _sensor(rng, img: np.ndarray) -> np.ndarray:
    """Noise, blur, JPEG: float BGR -> uint8 BGR."""
    H, W = img.shape[:2]
    sigma = rng.uniform(0.0, 8.0)
    if sigma > 0.5:
        img = img + rng.normal(0.0, sigma, size=(H, W, 1)).astype(np.float32)
    out = np.clip(img, 0, 255).astype(np.uint8)
    r = rng.random()
    if r < 0.3:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.5, 1.6))
    elif r < 0.5:
        k = int(rng.integers(3, 10))
        kernel = np.zeros((k, k), np.float32)
        ang = rng.uniform(0, math.pi)
        c, s = math.cos(ang) * (k - 1) / 2, math.sin(ang) * (k - 1) / 2
        cv2.line(kernel, (int(round((k - 1) / 2 - c)), int(round((k - 1) / 2 - s))),
                 (int(round((k - 1) / 2 + c)), int(round((k - 1) / 2 + s))), 1.0, 1)
        kernel /= max(kernel.sum(), 1e-6)
        out = cv2.filter2D(out, -1, kernel)
    if rng.random() < 0.7:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(40, 96))])
        if ok:
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return out


def _labels(object_id: np.ndarray, classes: Sequence[int]):
    boxes, cls, ignore = [], [], []
    for i, c in enumerate(classes):
        ys, xs = np.nonzero(object_id == i)
        if ys.size == 0:
            continue
        box = (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))
        if ys.size < MIN_VISIBLE_PX or box[3] - box[1] < 4:
            ignore.append(box)
        else:
            boxes.append(box)
            cls.append(c)
    return (np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(cls, np.int64),
            np.asarray(ignore, np.float32).reshape(-1, 4))


def make_frame(seed: int, kind: Optional[str] = None) -> SynthFrame:
    """The synthetic frame of ``seed`` (deterministic); ``kind`` forces the camera kind."""
    rng = np.random.default_rng([int(seed), 0x636f6e65])
    kind = kind or str(rng.choice(CAMERA_KINDS, p=CAMERA_WEIGHTS))
    cam = _camera(rng, kind)
    scene = str(rng.choice(["room", "corridor", "open"], p=[0.45, 0.25, 0.3] if kind != "wide" else [0.2, 0.1, 0.7]))
    grid = _grid(rng, scene)
    pose = Pose2D(0.0, 0.0, float(rng.uniform(-0.3, 0.3)))
    if kind == "oakd":
        hc = 0.18 if rng.random() < 0.5 else float(rng.uniform(0.12, 0.35))
    elif kind == "wide":
        hc = float(rng.uniform(0.25, 0.5))
    else:
        hc = float(rng.uniform(0.08, 0.3))
    r0 = hc * float(rng.uniform(0.28, 0.75))      # traffic cones (narrow) to marker cones (squat)
    band_low = float(rng.uniform(0.3, 0.5))
    params = RenderParams(cone_height_m=hc, cone_base_radius_m=r0, cone_top_radius_m=r0 * float(rng.uniform(0.05, 0.3)),
                          band_low=band_low, band_high=band_low + float(rng.uniform(0.1, 0.25)),
                          floor_texture=float(rng.uniform(0.0, 0.12)), floor_tile_m=float(rng.uniform(0.3, 1.2)),
                          distance_falloff=float(rng.uniform(0.0, 0.03)))
    cones, classes = _place_cones(rng, cam, kind, grid, pose, r0)
    layers = render_layers(grid, cones, _obstacles(rng, pose), pose, cam, params)
    img = _paint(rng, layers, classes, scene == "open")
    bgr = _sensor(rng, img)
    boxes, cls, ignore = _labels(layers.object_id, classes)
    return SynthFrame(bgr, boxes, cls, ignore, kind)


def make_sim_frame(seed: int) -> SynthFrame:
    """A frame in the simulator's own look (``render_rgbd``'s default RenderParams and sensor
    noise, the mission's 0.18 m cones) of a random room or corridor with 1-12 cones of the
    five colours at 0.5-8 m, from the OAK-D: what ``--camera rendered`` shows the detector."""
    rng = np.random.default_rng([int(seed), 0x73696d])
    cam = CameraModel()
    grid = _grid(rng, str(rng.choice(["room", "corridor"])))
    pose = Pose2D(0.0, 0.0, float(rng.uniform(-0.3, 0.3)))
    p = DEFAULT_RENDER_PARAMS
    cones, classes = [], []
    while not cones:
        cones, classes = _place_cones(rng, cam, "oakd", grid, pose, p.cone_base_radius_m)
    layers = render_layers(grid, cones, _obstacles(rng, pose), pose, cam, p)
    bgr = sensor_rgb(layers, rng, p)
    boxes, cls, ignore = _labels(layers.object_id, classes)
    return SynthFrame(bgr, boxes, cls, ignore, "oakd")


__all__ = ["SynthFrame", "make_frame", "make_sim_frame", "CLASS_NAMES", "CLASS_HUES", "cone_colour", "CAMERA_KINDS"]

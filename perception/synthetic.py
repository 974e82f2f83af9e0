"""Synthetic RGB-D frames of traffic cones, for tests and benchmarks (not a renderer of the
simulator's world: that is the rendered-camera work).

``render_scene`` draws cones standing on a flat floor in front of a wall, seen by a
``CameraModel`` (camera frame x forward, y left, z up; metres): the RGB image (BGR uint8,
cones as trapezoids with a white band) and the aligned depth image (uint16 mm, 0 = no
data), with optional Gaussian depth noise and holes from a seeded ``numpy`` Generator.
It also returns the true box of each cone (RGB pixels), nearest last.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from perception.camera import CameraModel
from planning.rules import CONE_HEIGHT_M

CONE_BASE_WIDTH_M = 0.15

CONE_BGR = {
    "red": (40, 30, 210),
    "orange": (0, 110, 250),
    "yellow": (0, 215, 240),
    "green": (40, 170, 40),
    "blue": (200, 80, 20),
}


@dataclass(frozen=True)
class SceneCone:
    """A cone on the floor at camera-frame (x, y) (m) of a colour name."""

    x: float
    y: float
    colour: str
    height_m: float = CONE_HEIGHT_M
    base_m: float = CONE_BASE_WIDTH_M
    band: bool = True


def cone_polygon(camera: CameraModel, cone: SceneCone) -> Tuple[np.ndarray, Tuple[float, float, float, float]]:
    """The cone's outline (float pixel vertices, RGB image) and its box (x1, y1, x2, y2)."""
    X, Y = cone.x, cone.y
    floor_z = -camera.mount_z
    u, v_foot = camera.project(X, Y, floor_z)
    _, v_top = camera.project(X, Y, floor_z + cone.height_m)
    half = cone.base_m * camera.fx / X / 2.0
    tip = 0.12 * half
    pts = np.array([[u - half, v_foot], [u + half, v_foot], [u + tip, v_top], [u - tip, v_top]], dtype=np.float64)
    return pts, (float(u - half), float(v_top), float(u + half), float(v_foot))


def _fill(img: np.ndarray, pts: np.ndarray, value, shift: int = 4) -> None:
    cv2.fillPoly(img, [np.round(pts * (1 << shift)).astype(np.int32)], value, lineType=cv2.LINE_8, shift=shift)


def render_scene(cones: Sequence[SceneCone], camera: Optional[CameraModel] = None,
                 wall_m: float = 6.0, rng: Optional[np.random.Generator] = None,
                 depth_noise_m: float = 0.0, hole_fraction: float = 0.0,
                 floor_bgr=(105, 110, 115), wall_bgr=(200, 200, 195)):
    """RGB (H, W, 3) uint8, depth (depth_height, depth_width) uint16 mm, and the cones'
    true boxes in the order given. Cones are drawn far to near (nearer ones occlude)."""
    cam = camera or CameraModel()
    H, W = cam.height, cam.width
    DH, DW = cam.depth_height, cam.depth_width
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = wall_bgr
    # floor below the horizon line where the floor is nearer than the wall
    v_wall = cam.cy + cam.fy * cam.mount_z / wall_m
    rgb[int(np.ceil(v_wall)):] = floor_bgr
    # depth: floor X = fy * h / (v - cy) for rows below the wall line, else the wall
    vd = (np.arange(DH) + 0.5) * H / DH
    with np.errstate(divide="ignore"):
        floor_x = np.where(vd > v_wall, cam.fy * cam.mount_z / np.maximum(vd - cam.cy, 1e-9), wall_m)
    depth_m = np.repeat(np.minimum(floor_x, wall_m)[:, None], DW, axis=1)
    boxes: List[Tuple[float, float, float, float]] = [None] * len(cones)  # type: ignore[list-item]
    order = sorted(range(len(cones)), key=lambda i: -cones[i].x)
    sx, sy = DW / W, DH / H
    for i in order:
        c = cones[i]
        pts, box = cone_polygon(cam, c)
        boxes[i] = box
        _fill(rgb, pts, CONE_BGR.get(c.colour, (128, 128, 128)))
        if c.band:
            (ul, vb), (ur, _), (urt, vt), (ult, _) = pts
            def at(f):  # left/right edge at fraction f of the height from the bottom
                return ul + (ult - ul) * f, ur + (urt - ur) * f, vb + (vt - vb) * f
            l1, r1, y1 = at(0.45)
            l2, r2, y2 = at(0.65)
            _fill(rgb, np.array([[l1, y1], [r1, y1], [r2, y2], [l2, y2]]), (245, 245, 245))
        dmask = np.zeros((DH, DW), np.uint8)
        _fill(dmask, pts * np.array([sx, sy]), 255)
        depth_m[dmask > 0] = c.x
    if rng is not None and depth_noise_m > 0:
        depth_m = depth_m + rng.normal(0.0, depth_noise_m, size=depth_m.shape)
    depth = np.clip(np.round(depth_m * 1000.0), 0, 65534).astype(np.uint16)
    if rng is not None and hole_fraction > 0:
        depth[rng.random(depth.shape) < hole_fraction] = 0
    return rgb, depth, boxes

"""The RGB-D camera model: pinhole intrinsics, RGB -> depth pixel mapping, mount on the base.

Owns the seed's projection equations (seed report 3.4, SPEC.md section 4). Camera frame is
REP-103 like the robot's: x forward along the optical axis, y left, z up (metres). Pixels
(u, v) have u to the right and v down, origin at the top-left corner of the RGB image.

    X = d,  Y = -(u - cx) d / fx,  Z = -(v - cy) d / fy        (backproject)
    u = cx - fx Y / X,  v = cy - fy Z / X                       (project)

The OAK-D preview is squashed into 400 x 400 (``keep_preview_aspect_ratio: false``), hence
fx != fy by default (322.03 and 429.4 as the seed's code derives them). The depth image is
aligned to the RGB image but has its own size (1280 x 720): a pixel maps by scaling x and y
separately. The camera sits at (mount_x, mount_y, mount_z) in base_link, looking along +x.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence, Tuple


@dataclass
class CameraModel:
    """Intrinsics (pixels), image sizes (pixels) and the camera's position in base_link (m)."""

    fx: float = 322.03
    fy: float = 429.4
    cx: float = 200.0
    cy: float = 200.0
    width: int = 400
    height: int = 400
    depth_width: int = 1280
    depth_height: int = 720
    mount_x: float = 0.0
    mount_y: float = 0.0
    mount_z: float = 0.244

    def project(self, X, Y, Z) -> Tuple:
        """Camera-frame point(s) (m, x forward, X > 0) -> pixel(s) (u, v). Floats or numpy arrays."""
        u = self.cx - self.fx * Y / X
        v = self.cy - self.fy * Z / X
        return u, v

    def backproject(self, u, v, d) -> Tuple:
        """Pixel(s) (u, v) at depth d (m along the optical axis) -> camera-frame (X, Y, Z) in m."""
        X = d
        Y = -(u - self.cx) * d / self.fx
        Z = -(v - self.cy) * d / self.fy
        return X, Y, Z

    def rgb_to_depth_px(self, u, v) -> Tuple:
        """RGB pixel coordinate(s) -> the aligned depth image's pixel coordinate(s) (floats)."""
        return u * self.depth_width / self.width, v * self.depth_height / self.height

    def metres_per_px(self, depth_m: float) -> float:
        """Horizontal size (m) of one RGB pixel at ``depth_m`` along the optical axis."""
        return depth_m / self.fx

    def scaled_to(self, width: int, height: int) -> "CameraModel":
        """The same optics for an RGB image resized to ``width`` x ``height`` (the depth image
        keeps its size): fx, cx scale with width, fy, cy with height."""
        sx, sy = width / self.width, height / self.height
        return replace(self, fx=self.fx * sx, fy=self.fy * sy, cx=self.cx * sx, cy=self.cy * sy,
                       width=int(width), height=int(height))

    @classmethod
    def from_camera_info(cls, k: Sequence[float], width: int, height: int, **kwargs) -> "CameraModel":
        """From a ROS ``camera_info`` row-major 3x3 K (9 numbers) and the image size (pixels)."""
        k = [float(x) for x in k]
        if len(k) != 9:
            raise ValueError(f"camera_info K must have 9 numbers, got {len(k)}")
        return cls(fx=k[0], fy=k[4], cx=k[2], cy=k[5], width=int(width), height=int(height), **kwargs)

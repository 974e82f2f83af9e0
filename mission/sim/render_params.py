"""Scene look and sensor realism of the rendered camera (:class:`RenderParams`), the material
ids of its label image and the clean geometric render's layers (:class:`RenderLayers`).

Units: metres, BGR colours 0..255; see :mod:`mission.sim.render` for the frames.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Optional, Tuple

import numpy as np

from planning.errors import InputError
from planning.rules import CONE_BASE_RADIUS_M, CONE_HEIGHT_M

# material ids of the label image
FLOOR, WALL, CEILING, BOX, CYLINDER, BAND = 0, 1, 2, 3, 4, 5
CONE_MATERIAL0 = 6          # + index in CONE_COLOURS; unknown colour names: + len(CONE_COLOURS)
CONE_COLOURS = ("red", "orange", "yellow", "blue", "green")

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
    where that was not a wall); ``cone_window`` ``(v0, v1, u0, u1)``: rows and columns
    (half-open) that hold every cone pixel, None = not known (look at all).
    """

    depth_m: np.ndarray
    material: np.ndarray
    shade: np.ndarray
    object_id: np.ndarray
    wall_depth_m: np.ndarray
    glare_prob: np.ndarray
    backdrop_depth_m: np.ndarray
    cone_window: Optional[Tuple[int, int, int, int]] = None


Alloc = Callable[[str, Tuple[int, ...], Any], np.ndarray]


def fresh(name: str, shape: Tuple[int, ...], dtype: Any) -> np.ndarray:
    """A new uninitialised array (the :data:`Alloc` of results the caller keeps)."""
    return np.empty(shape, dtype)


class Scratch:
    """Work arrays that one thread reuses from frame to frame, by name (an :data:`Alloc`).

    A frame allocated afresh costs page faults as the allocator hands its megabytes back to
    the system and takes them again; the renderer's intermediates come from here instead.
    Each name (and dtype) keeps one flat buffer that only grows; an array handed out is a
    C-contiguous view of its start, contents undefined, and the same memory the next time
    its name is asked for: nothing from here may reach a caller.
    """

    def __init__(self) -> None:
        self._buffers: dict = {}

    def __call__(self, name: str, shape: Tuple[int, ...], dtype: Any) -> np.ndarray:
        n = math.prod(shape)
        key = (name, dtype)
        buf = self._buffers.get(key)
        if buf is None or buf.size < n:
            buf = self._buffers[key] = np.empty(n, dtype)
        return buf[:n].reshape(shape)


_LOCAL = threading.local()


def thread_scratch() -> Scratch:
    """This thread's :class:`Scratch`."""
    s = getattr(_LOCAL, "scratch", None)
    if s is None:
        s = _LOCAL.scratch = Scratch()
    return s


__all__ = ["RenderParams", "RenderLayers", "Scratch", "thread_scratch", "fresh", "DEFAULT_RENDER_PARAMS",
           "FLOOR", "WALL", "CEILING", "BOX", "CYLINDER", "BAND", "CONE_MATERIAL0", "CONE_COLOURS"]

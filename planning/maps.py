"""Occupancy grids and the Nav2 map_server map format (YAML + PGM/PNG).

Owns :class:`OccupancyGrid` (cells, world<->cell transforms), :func:`load_map` (the
Nav2 ``map_server`` YAML format: ``image``, ``resolution``, ``origin``, ``negate``,
``occupied_thresh``, ``free_thresh``, ``mode`` trinary|scale|raw) and the bundled default
map (:func:`default_map_path`).

Frames and units: the grid lives in the ``map`` frame (REP-105), metres. ``origin`` is the
map-frame position of the LOWER-LEFT corner of cell (0, 0). Arrays are indexed
``[iy, ix]`` with ``iy = 0`` the BOTTOM row (y up): the image's first row is its top, so
it is flipped on load. Grids are immutable (their arrays are read-only), which lets the
costmap cache work per grid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from planning.errors import InputError

MODES = ("trinary", "scale", "raw")
REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


class MapError(InputError):
    """A map file that cannot be used: ``file`` is the map YAML, ``field`` its key.

    Its own house style (kept byte-for-byte): ``path: key: message``, ``<map>`` without a
    file, on one line.
    """

    def describe(self) -> str:
        where = self.file or "<map>"
        if self.field:
            where = f"{where}: {self.field}"
        return f"{where}: {self.message}".replace("\n", " ")


def _readonly_bool(a: Any, name: str, shape: Optional[tuple] = None) -> np.ndarray:
    arr = np.array(a, dtype=bool, copy=True)
    if arr.ndim != 2:
        raise ValueError(f"OccupancyGrid.{name} must be 2-D, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"OccupancyGrid.{name} has shape {arr.shape}, expected {shape}")
    arr.flags.writeable = False
    return arr


@dataclass(eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid in the map frame.

    ``occupied``, ``free`` and ``unknown`` are boolean arrays of shape (height, width),
    indexed ``[iy, ix]``, ``iy = 0`` the bottom row. ``unknown`` defaults to "neither free
    nor occupied". ``resolution`` is metres per cell; ``origin`` the map-frame (x, y) of the
    lower-left corner of cell (0, 0). ``occupancy`` (int8, 0..100, -1 unknown) keeps the
    map_server values (the scale mode's intermediate values included).
    """

    resolution: float
    origin: tuple
    occupied: np.ndarray
    free: np.ndarray
    unknown: Optional[np.ndarray] = None
    source: Optional[str] = None
    occupancy: Optional[np.ndarray] = None
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0.0):
            raise ValueError(f"OccupancyGrid.resolution must be a positive number, got {self.resolution!r}")
        self.resolution = res
        ox, oy = (float(v) for v in tuple(self.origin)[:2])
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"OccupancyGrid.origin must be finite, got {self.origin!r}")
        self.origin = (ox, oy)
        self.occupied = _readonly_bool(self.occupied, "occupied")
        shape = self.occupied.shape
        self.free = _readonly_bool(self.free, "free", shape)
        if np.any(self.free & self.occupied):
            raise ValueError("OccupancyGrid: a cell cannot be both free and occupied")
        if self.unknown is None:
            self.unknown = ~(self.free | self.occupied)
        self.unknown = _readonly_bool(self.unknown, "unknown", shape)
        if self.occupancy is None:
            occ = np.full(shape, -1, dtype=np.int8)
            occ[self.free] = 0
            occ[self.occupied] = 100
            self.occupancy = occ
        else:
            self.occupancy = np.array(self.occupancy, dtype=np.int8, copy=True)
            if self.occupancy.shape != shape:
                raise ValueError("OccupancyGrid.occupancy has the wrong shape")
        self.occupancy.flags.writeable = False

    @classmethod
    def from_occupied(cls, occupied: np.ndarray, resolution: float, origin=(0.0, 0.0),
                      source: Optional[str] = None) -> "OccupancyGrid":
        """A fully known grid: every cell not ``occupied`` is free (arrays indexed [iy, ix])."""
        occ = np.asarray(occupied, dtype=bool)
        return cls(resolution, origin, occ, ~occ, source=source)

    @property
    def width(self) -> int:
        """Number of cells along x."""
        return int(self.occupied.shape[1])

    @property
    def height(self) -> int:
        """Number of cells along y."""
        return int(self.occupied.shape[0])

    @property
    def extent(self) -> tuple:
        """(xmin, ymin, xmax, ymax) of the grid in the map frame, metres."""
        ox, oy = self.origin
        return (ox, oy, ox + self.width * self.resolution, oy + self.height * self.resolution)

    def world_to_cell(self, x, y):
        """Map-frame metres -> (ix, iy) by floor(); ints for scalars, int arrays for arrays.

        The result may be out of bounds; check with :meth:`in_bounds`.
        """
        fx = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.resolution)
        fy = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.resolution)
        if fx.ndim == 0 and fy.ndim == 0:
            return int(fx), int(fy)
        return fx.astype(np.int64), fy.astype(np.int64)

    def cell_to_world(self, ix, iy):
        """(ix, iy) -> map-frame (x, y) of the cell centre, metres; floats or arrays."""
        x = self.origin[0] + (np.asarray(ix, dtype=float) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(iy, dtype=float) + 0.5) * self.resolution
        if x.ndim == 0 and y.ndim == 0:
            return float(x), float(y)
        return x, y

    def in_bounds(self, ix, iy):
        """Whether (ix, iy) is a cell of the grid; bool or bool array."""
        ix = np.asarray(ix)
        iy = np.asarray(iy)
        inside = (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)
        if inside.ndim == 0:
            return bool(inside)
        return inside

    def is_free_world(self, x, y):
        """Whether the map-frame point (metres) lies inside the grid on a free cell.

        Works on scalars (bool) and on arrays (bool array).
        """
        ix, iy = self.world_to_cell(x, y)
        inside = self.in_bounds(ix, iy)
        if np.ndim(inside) == 0:
            return bool(inside and self.free[iy, ix])
        out = np.zeros(np.shape(inside), dtype=bool)
        out[inside] = self.free[iy[inside], ix[inside]]
        return out


# --------------------------------------------------------------------------- loading


def _number(doc: dict, key: str, path: Path) -> float:
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"expected a number, got {value!r}", file=path, field=key)
    value = float(value)
    if not math.isfinite(value):
        raise MapError(f"must be finite, got {value!r}", file=path, field=key)
    return value


def _read_yaml(path: Path) -> dict:
    import yaml

    if not path.is_file():
        raise MapError("map YAML file not found", file=path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"cannot read: {exc}", file=path) from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        mark = getattr(exc, "problem_mark", None)
        if mark is not None:
            detail = f"{getattr(exc, 'problem', detail)} at line {mark.line + 1}"
        raise MapError(f"invalid YAML: {detail}", file=path) from None
    if not isinstance(doc, dict):
        raise MapError("expected a YAML mapping with the map_server keys", file=path)
    return doc


def _read_image(image_path: Path, yaml_path: Path) -> np.ndarray:
    """Read a PGM/PNG/... as float channels: returns (shade [0,1] HxW, alpha [0,1] HxW)."""
    import cv2

    if not image_path.is_file():
        raise MapError(f"image file not found: {image_path}", file=yaml_path, field="image")
    data = np.fromfile(str(image_path), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None or img.size == 0:
        raise MapError(f"cannot decode image {image_path}", file=yaml_path, field="image")
    if img.dtype == np.uint8:
        scale = 255.0
    elif img.dtype == np.uint16:
        scale = 65535.0
    else:
        raise MapError(f"unsupported pixel type {img.dtype} in {image_path}", file=yaml_path, field="image")
    img = img.astype(np.float64) / scale
    if img.ndim == 2:
        return img, np.ones_like(img)
    channels = img.shape[2]
    if channels == 1:
        return img[:, :, 0], np.ones(img.shape[:2])
    if channels == 2:  # grey + alpha
        return img[:, :, 0], img[:, :, 1]
    if channels == 3:
        return img.mean(axis=2), np.ones(img.shape[:2])
    return img[:, :, :3].mean(axis=2), img[:, :, 3]


def load_map(yaml_path: Union[str, Path]) -> OccupancyGrid:
    """Load a Nav2 map_server map (YAML + image) into an :class:`OccupancyGrid`.

    Interpretation follows nav2_map_server: ``occ = shade`` when ``negate`` else
    ``1 - shade`` (shade in [0, 1], the mean of the colour channels);
    trinary/scale: occupied if ``occ > occupied_thresh``, free if ``occ < free_thresh``,
    else unknown (scale: pixels with alpha < 1 are unknown, intermediate values are kept
    in ``occupancy``); raw: the pixel value 0..100 is the occupancy in percent (above 100:
    unknown), thresholded the same way. ``image`` is relative to the YAML's folder. The
    origin's yaw must be 0 (rotated maps are not supported). Raises :class:`MapError`
    naming the file and the key.
    """
    path = Path(yaml_path)
    doc = _read_yaml(path)
    for key in REQUIRED_KEYS:
        if key not in doc or doc[key] is None:
            raise MapError("required key missing", file=path, field=key)

    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapError(f"expected a file name, got {image!r}", file=path, field="image")
    resolution = _number(doc, "resolution", path)
    if resolution <= 0.0:
        raise MapError(f"must be > 0, got {resolution}", file=path, field="resolution")
    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapError(f"expected [x, y, yaw], got {origin!r}", file=path, field="origin")
    ovals = []
    for v in origin:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise MapError(f"expected three finite numbers, got {origin!r}", file=path, field="origin")
        ovals.append(float(v))
    if abs(ovals[2]) > 1e-9:
        raise MapError(f"yaw {ovals[2]} rad is not supported (rotated maps); it must be 0", file=path, field="origin")
    negate = doc["negate"]
    if isinstance(negate, bool):
        negate = int(negate)
    if not isinstance(negate, int) or negate not in (0, 1):
        raise MapError(f"expected 0 or 1, got {doc['negate']!r}", file=path, field="negate")
    occ_t = _number(doc, "occupied_thresh", path)
    free_t = _number(doc, "free_thresh", path)
    if not 0.0 <= occ_t <= 1.0:
        raise MapError(f"must be in [0, 1], got {occ_t}", file=path, field="occupied_thresh")
    if not 0.0 <= free_t <= 1.0:
        raise MapError(f"must be in [0, 1], got {free_t}", file=path, field="free_thresh")
    if free_t > occ_t:
        raise MapError(f"{free_t} is above occupied_thresh {occ_t}", file=path, field="free_thresh")
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.strip().lower() not in MODES:
        raise MapError(f"expected one of {'|'.join(MODES)}, got {mode!r}", file=path, field="mode")
    mode = mode.strip().lower()

    image_path = Path(image).expanduser()
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    shade, alpha = _read_image(image_path, path)

    if mode == "raw":
        value = np.rint(shade * 255.0)
        known = value <= 100.0
        pct = value / 100.0
        occupied = known & (pct > occ_t)
        free = known & (pct < free_t)
        occupancy = np.where(known, value, -1).astype(np.int8)
    else:
        occ = shade if negate else 1.0 - shade
        occupied = occ > occ_t
        free = occ < free_t
        occupancy = np.full(occ.shape, -1, dtype=np.int8)
        if mode == "scale":
            opaque = alpha >= 1.0
            occupied &= opaque
            free &= opaque
            middle = opaque & ~occupied & ~free
            if occ_t > free_t:
                occupancy[middle] = np.rint((occ[middle] - free_t) / (occ_t - free_t) * 100.0)
        occupancy[free] = 0
        occupancy[occupied] = 100

    # The image's first row is its top; iy = 0 must be the bottom row.
    occupied = np.flipud(occupied)
    free = np.flipud(free)
    occupancy = np.flipud(occupancy)
    return OccupancyGrid(resolution, (ovals[0], ovals[1]), occupied, free,
                         source=str(path), occupancy=occupancy)


def default_map_path() -> Path:
    """The bundled default map YAML (planning/data/default_map.yaml), drawn by the project."""
    return Path(__file__).resolve().parent / "data" / "default_map.yaml"


def save_map(grid: OccupancyGrid, yaml_path: Union[str, Path], image_name: Optional[str] = None) -> Path:
    """Write ``grid`` as a trinary Nav2 map (PGM P5: free 254, occupied 0, unknown 205).

    The PGM is written byte by byte (no library header), so the output is deterministic.
    Returns the YAML path.
    """
    yaml_path = Path(yaml_path)
    image_name = image_name or yaml_path.with_suffix(".pgm").name
    pixels = np.full(grid.occupied.shape, 205, dtype=np.uint8)
    pixels[grid.free] = 254
    pixels[grid.occupied] = 0
    pixels = np.flipud(pixels)
    header = f"P5\n{grid.width} {grid.height}\n255\n".encode("ascii")
    (yaml_path.parent / image_name).write_bytes(header + np.ascontiguousarray(pixels).tobytes())
    ox, oy = grid.origin
    yaml_path.write_text(
        f"image: {image_name}\n"
        f"mode: trinary\n"
        f"resolution: {grid.resolution:.6f}\n"
        f"origin: [{ox:.6f}, {oy:.6f}, 0.000000]\n"
        f"negate: 0\n"
        f"occupied_thresh: 0.65\n"
        f"free_thresh: 0.196\n",
        encoding="utf-8",
    )
    return yaml_path

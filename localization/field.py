"""The distance field of a map: distance from every cell to the nearest occupied cell.

Built once per map with ``planning.distance.distance_transform`` (exact Euclidean, cell
centre to cell centre, like AMCL's ``map_update_cspace``) and capped at ``max_dist`` (AMCL's
``laser_likelihood_max_dist``, 2.0 m). Every consumer of "how close is this point to a
wall" uses it: the MCL likelihood-field model, the localization health, the scan matcher
and the ray caster.

The map is any OccupancyGrid-like object (planning.maps.OccupancyGrid): ``resolution``
(m/cell), ``origin`` (map-frame x, y of the lower-left corner of cell (0, 0)) and bool
arrays ``occupied``/``free`` indexed ``[iy, ix]`` with ``iy = 0`` the bottom row. Points
are map-frame metres. Points outside the map read ``max_dist``.
"""
from __future__ import annotations

import numpy as np

from localization.errors import LocalizationError
from planning.distance import distance_transform
from planning.tables import padded


class DistanceField:
    """Distance (m) to the nearest occupied cell, capped at ``max_dist``.

    Attributes: ``resolution``, ``origin`` (x0, y0), ``width``, ``height`` (cells),
    ``dist`` (float32 (height, width) metres), ``free`` (bool (height, width)),
    ``max_dist``, ``source`` (the map's source or None).
    """

    def __init__(self, grid, max_dist: float = 2.0):
        occ = np.asarray(grid.occupied, dtype=bool)
        free = np.asarray(grid.free, dtype=bool)
        source = getattr(grid, "source", None) or "map"
        if occ.ndim != 2 or occ.shape != free.shape:
            raise LocalizationError("occupied and free must be 2-D arrays of one shape", file=source, field="occupied")
        res = float(grid.resolution)
        if not np.isfinite(res) or res <= 0.0:
            raise LocalizationError(f"must be a positive number, got {grid.resolution!r}", file=source, field="resolution")
        if not max_dist > 0.0:
            raise LocalizationError(f"must be positive, got {max_dist!r}", file="mcl", field="laser_likelihood_max_dist")
        self.resolution = res
        self.origin = (float(grid.origin[0]), float(grid.origin[1]))
        self.height, self.width = occ.shape
        self.max_dist = float(max_dist)
        self.source = getattr(grid, "source", None)
        self.occupied = occ
        self.free = free
        if occ.any():
            not_occ = np.where(occ, 0, 255).astype(np.uint8)
            d = distance_transform(not_occ)
            dist = d.astype(np.float32) * np.float32(res)
        else:
            dist = np.full(occ.shape, self.max_dist, dtype=np.float32)
        self.dist = np.minimum(dist, np.float32(self.max_dist))
        # the lookups' tables: one ring of "outside" cells around the map (see _flat), so a
        # lookup is one gather; built once -- the field's arrays are not changed afterwards
        self._wp = self.width + 2
        self._dist_p = self.padded_table(self.dist, 1, np.float32(self.max_dist)).ravel()
        self._occ_p = self.padded_table(occ, 1, False).ravel()
        self._free_p = self.padded_table(free, 1, False).ravel()
        self._inside_p = self.padded_table(np.ones(occ.shape, dtype=bool), 1, False).ravel()

    # -- geometry -------------------------------------------------------------------
    def to_cell(self, x, y):
        """Map-frame metres -> integer cell indices (ix, iy), floor; may be out of bounds."""
        ix = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.int64)
        iy = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.int64)
        return ix, iy

    def cell_centre(self, ix, iy):
        """Cell indices -> map-frame metres of the cell centre."""
        return (self.origin[0] + (np.asarray(ix) + 0.5) * self.resolution,
                self.origin[1] + (np.asarray(iy) + 0.5) * self.resolution)

    def inside(self, ix, iy):
        return (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)

    # -- lookups --------------------------------------------------------------------
    def _flat(self, x, y) -> np.ndarray:
        """Map-frame metres -> flat indices into the padded lookup tables (the cell of
        :meth:`to_cell`; every cell outside the map -> the ring around it)."""
        ix, iy = self.to_cell(x, y)
        # np.minimum/np.maximum, not np.clip: the same values, at a fraction of the overhead
        ix = np.minimum(np.maximum(ix, -1), self.width)
        iy = np.minimum(np.maximum(iy, -1), self.height)
        iy *= self._wp
        iy += ix
        iy += self._wp + 1
        return iy

    def lookup(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance, occupied, inside) at map-frame points, in one pass: :meth:`distance`,
        occupied cell (False outside) and :meth:`inside` of :meth:`to_cell`."""
        k = self._flat(x, y)
        return self._dist_p[k], self._occ_p[k], self._inside_p[k]

    def distance(self, x, y) -> np.ndarray:
        """Distance (m) to the nearest occupied cell at map-frame points; ``max_dist`` outside."""
        return np.asarray(self._dist_p[self._flat(x, y)])

    def is_free(self, x, y) -> np.ndarray:
        """True where the point lies inside the map on a free cell."""
        return np.asarray(self._free_p[self._flat(x, y)])

    def occupied_at(self, x, y) -> np.ndarray:
        """True where the point lies inside the map on an occupied cell."""
        return np.asarray(self._occ_p[self._flat(x, y)])

    def free_cells(self, min_clearance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Indices (ix, iy) of free cells at least ``min_clearance`` m from any occupied cell."""
        mask = self.free
        if min_clearance > 0.0:
            mask = mask & (self.dist >= min_clearance)
        iy, ix = np.nonzero(mask)
        return ix, iy

    def padded_table(self, values: np.ndarray, pad: int, fill: float) -> np.ndarray:
        """``values`` (height, width) with ``pad`` cells of ``fill`` on every side, C-contiguous."""
        return padded(values.reshape(self.height, self.width), pad, fill)

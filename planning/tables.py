"""Padded lookup tables over grids: a cell index clipped to the ring around the grid reads
the ring's value (say, "occupied" or "far"), so a batch of rays or beams needs no bounds test."""
from __future__ import annotations

import numpy as np


def padded(values: np.ndarray, pad: int, fill) -> np.ndarray:
    """``values`` (height, width) with ``pad`` cells of ``fill`` on every side, C-contiguous,
    of ``values``' dtype."""
    h, w = values.shape
    out = np.full((h + 2 * pad, w + 2 * pad), fill, dtype=values.dtype)
    out[pad:pad + h, pad:pad + w] = values
    return out


__all__ = ["padded"]

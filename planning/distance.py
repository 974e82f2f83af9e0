"""The one exact Euclidean distance transform every map consumer uses.

``cv2.distanceTransform(src, DIST_L2, DIST_MASK_PRECISE)`` is meant to be exact, but (OpenCV
5.1) it is off by up to a few 1e-6 cells on its single-threaded path -- one OpenCV thread,
a one-core machine, or any small image -- and that error is not even repeatable: two calls on
the same image in one process can differ. That breaks the simulator's "same scenario and seed
=> identical trajectory". Between cell centres every squared distance is an integer, so
:func:`distance_transform` snaps the result to ``sqrt(round(d^2))`` (the error in ``d^2`` is
below 0.02 for any map up to 4000 cells across): exact, whatever OpenCV's threads and paths,
and equal to ``scipy.ndimage.distance_transform_edt`` cast to float32.
"""
from __future__ import annotations

import cv2
import numpy as np


def distance_transform(src: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance (cells, float32, same shape) from every non-zero pixel of the
    uint8 image ``src`` to the nearest zero pixel (cell centre to cell centre). The image must
    hold at least one zero pixel."""
    d = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.sqrt(np.rint(np.square(d, dtype=np.float64))).astype(np.float32)

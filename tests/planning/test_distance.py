"""planning.distance: the exact, repeatable Euclidean distance transform."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from planning.distance import distance_transform


def brute_force(src: np.ndarray) -> np.ndarray:
    """Exact distance (cells) from every pixel to the nearest zero pixel, float32."""
    zy, zx = np.nonzero(src == 0)
    yy, xx = np.mgrid[0:src.shape[0], 0:src.shape[1]]
    d2 = (yy[..., None] - zy) ** 2 + (xx[..., None] - zx) ** 2
    return np.sqrt(d2.min(axis=2)).astype(np.float32)


def make_image(shape):
    rng = np.random.default_rng(3)
    img = np.full(shape, 255, np.uint8)
    img[rng.random(img.shape) < 0.004] = 0
    img[shape[0] // 2, 5:shape[1] // 2] = 0
    return img


@pytest.mark.parametrize("shape", [(60, 60), (150, 260)])
@pytest.mark.parametrize("threads", [1, 2, 4])
def test_exact_and_repeatable_whatever_the_thread_setting(shape, threads):
    image = make_image(shape)
    before = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        first = distance_transform(image)
        again = [distance_transform(image) for _ in range(3)]
    finally:
        cv2.setNumThreads(before)
    assert first.dtype == np.float32 and first.shape == image.shape
    assert np.array_equal(first, brute_force(image))
    assert all(np.array_equal(first, a) for a in again)
    assert np.all(first[image == 0] == 0.0)

"""The rendered camera's sensor model: RGB (exposure, wash-out, luminance noise) and the OAK-D's
aligned depth (noise, glare, far-cone bleed, holes, range limits) from the clean layers.

All randomness comes from the caller's ``rng`` (same state => same images). Depth in mm, 0 = no data.
"""
from __future__ import annotations

import functools
import math
from typing import Tuple

import cv2
import numpy as np

from mission.sim.render_params import DEFAULT_RENDER_PARAMS, WALL, RenderLayers, RenderParams

# ------------------------------------------------------------------------------------------
# the sensor

def _blob_field(rng: np.random.Generator, shape: Tuple[int, int], blob_px: int, smooth: bool) -> np.ndarray:
    """Uniform [0, 1) random values on a coarse grid of ``blob_px`` cells, upsampled to ``shape``
    (nearest: square blobs; smooth: bilinear, blobs of irregular shape)."""
    return _upsample(_blob_cells(rng, shape, blob_px), shape, blob_px, smooth)


def _blob_cells(rng: np.random.Generator, shape: Tuple[int, int], blob_px: int) -> np.ndarray:
    """The coarse grid of :func:`_blob_field` (float32, one value per ``blob_px`` cell)."""
    H, W = shape
    b = max(int(blob_px), 1)
    return rng.random((H // b + 2, W // b + 2), dtype=np.float32)


def _upsample(small: np.ndarray, shape: Tuple[int, int], blob_px: int, smooth: bool) -> np.ndarray:
    """``small`` (a coarse grid of ``blob_px`` cells, any dtype OpenCV resizes) upsampled and
    cropped to ``shape``; nearest upsampling commutes with per-cell functions, so a threshold
    may be applied to the coarse grid first."""
    b = max(int(blob_px), 1)
    gh, gw = small.shape
    big = cv2.resize(small, (gw * b, gh * b), interpolation=cv2.INTER_LINEAR if smooth else cv2.INTER_NEAREST)
    return big[:shape[0], :shape[1]]


@functools.lru_cache(maxsize=32)
def _material_luts(params: RenderParams) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One uint8 lookup table (256,) per B, G, R channel: the base colour of each material id."""
    colours = np.clip(np.round(params.material_lut()), 0, 255).astype(np.uint8)
    luts = np.zeros((3, 256), dtype=np.uint8)
    luts[:, :colours.shape[0]] = colours.T
    return luts[0], luts[1], luts[2]


def sensor_rgb(layers: RenderLayers, rng: np.random.Generator,
               params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """BGR uint8 image from the layers: material colour x shade x exposure, wash, noise.

    ``rgb_noise`` is the sigma (grey levels at a mid-grey surface) of a uniform luminance
    noise, the same on the three channels. Per channel: ``round(colour x luminance)``
    saturated to 0..255 (OpenCV's multiply), then ``+ round(255 wash)``.
    """
    p = params
    gain = np.float32(p.exposure * (1.0 - p.wash))
    lum = layers.shade * gain
    if p.rgb_noise > 0:
        # uniform noise of the given sigma at a surface of grey level 160
        amp = np.float32(p.rgb_noise / 160.0 * math.sqrt(12.0))
        noise = rng.random(lum.shape, dtype=np.float32)
        noise -= np.float32(0.5)
        noise *= amp
        lum += noise
    m = layers.material
    out = cv2.merge([cv2.multiply(cv2.LUT(m, lut), lum, dtype=cv2.CV_8U)      # saturating
                     for lut in _material_luts(p)])
    if p.wash > 0:
        w = float(round(255.0 * p.wash))
        out = cv2.add(out, (w, w, w, 0.0))
    return out


def sensor_depth(layers: RenderLayers, camera, rng: np.random.Generator,
                 params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """Aligned depth (depth_height, depth_width) uint16 mm, 0 = no data, from the layers.

    Gaussian noise of sigma ``k d^2`` (drawn on 2 x 2 RGB-pixel cells: stereo noise is
    spatially correlated), wall glare, far-cone bleed, hole blobs, holes at discontinuities,
    no data outside [min_depth_m, max_depth_m]; then resized (nearest pixel centre) to the
    depth image size.
    """
    p = params
    d = layers.depth_m
    H, W = d.shape
    # the seed's weak spot: far cones in front of a white wall take the wall's depth in places
    if p.bleed_max > 0 and p.bleed_full_m > p.bleed_start_m:
        d = _bleed(layers, rng, p)
    out = d
    if p.depth_noise_k > 0:
        small = rng.standard_normal(((H + 1) // 2, (W + 1) // 2), dtype=np.float32)
        noise = cv2.resize(small, (small.shape[1] * 2, small.shape[0] * 2),
                           interpolation=cv2.INTER_NEAREST)[:H, :W]
        with np.errstate(invalid="ignore"):
            out = np.multiply(d, np.float32(p.depth_noise_k))     # d + k d d noise, in that order
            out *= d
            out *= noise
            out += d
    with np.errstate(invalid="ignore"):
        valid = d >= np.float32(p.min_depth_m)
        valid &= d <= np.float32(p.max_depth_m)
    # glare on the bright uniform walls: blobs of zero or wrong depth
    if p.glare > 0 and layers.glare_prob.max() > 0:
        field = _blob_field(rng, (H, W), p.glare_blob_px, smooth=True)
        # a bilinear field is not uniform (it gathers around 0.5): the thresholds are moved
        # so that about glare_prob of a column's wall pixels fall below them
        gp = layers.glare_prob.astype(np.float32)
        thr = (np.float32(0.5) + (gp - np.float32(0.5)) / np.float32(1.6))[None, :]
        glare = field < thr
        glare &= layers.material == WALL
        if glare.any():
            thr_wrong = (np.float32(0.5) + (gp * np.float32(p.glare_wrong) - np.float32(0.5))
                         / np.float32(1.6))[None, :]
            wrong = field < thr_wrong
            wrong &= glare
            if wrong.any():
                cells = _blob_cells(rng, (H, W), p.glare_blob_px)
                cells += np.float32(0.5)
                scale = _upsample(cells, (H, W), p.glare_blob_px, smooth=False)
                out = out.copy() if out is d else out
                np.copyto(out, d * scale, where=wrong)            # 0.5 .. 1.5 x the true depth
                glare &= ~wrong
            valid &= ~glare
    if p.hole_fraction > 0:
        keep = (_blob_cells(rng, (H, W), p.hole_blob_px) >= np.float32(p.hole_fraction)).view(np.uint8)
        valid &= _upsample(keep, (H, W), p.hole_blob_px, smooth=False).view(bool)
    if p.edge_hole_px > 0 and p.edge_jump > 0:
        # a depth jump (max / min of a neighbourhood above 1 + edge_jump) leaves a hole
        k = np.ones((2 * int(p.edge_hole_px) + 1,) * 2, np.uint8)
        hi = cv2.dilate(d, k, borderType=cv2.BORDER_REPLICATE)
        lo = cv2.erode(d, k, borderType=cv2.BORDER_REPLICATE)
        lo *= np.float32(1.0 + p.edge_jump)
        valid &= ~(hi > lo)
    with np.errstate(invalid="ignore", over="ignore"):
        mm = out * np.float32(1000.0)
        mm += np.float32(0.5)
        valid &= mm >= 0.0
        valid &= mm < 65535.0
        mm16 = mm.astype(np.uint16)
    mm16 *= valid
    return cv2.resize(mm16, (int(camera.depth_width), int(camera.depth_height)),
                      interpolation=cv2.INTER_NEAREST_EXACT)


def _bleed(layers: RenderLayers, rng: np.random.Generator, p: RenderParams) -> np.ndarray:
    """The depth with far cones in front of a wall partly at the wall's depth (a copy when
    any pixel changes, else ``layers.depth_m`` itself)."""
    d = layers.depth_m
    cone_px = layers.object_id >= 0
    rows = np.flatnonzero(cone_px.any(axis=1))
    if not rows.size:
        return d
    cols = np.flatnonzero(cone_px.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    dd = d[r0:r1, c0:c1]
    back = layers.backdrop_depth_m[r0:r1, c0:c1]
    with np.errstate(invalid="ignore"):
        prob = np.float32(p.bleed_max) * np.clip(
            (dd - np.float32(p.bleed_start_m)) / np.float32(p.bleed_full_m - p.bleed_start_m), 0.0, 1.0)
    field = _blob_field(rng, dd.shape, 3, smooth=False)
    bleed = cone_px[r0:r1, c0:c1] & (back <= p.max_depth_m) & (field < prob)
    if bleed.any():
        d = d.copy()
        np.copyto(d[r0:r1, c0:c1], back, where=bleed)
    return d

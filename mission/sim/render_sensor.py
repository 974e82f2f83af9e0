"""The rendered camera's sensor model: RGB (exposure, wash-out, luminance noise) and the OAK-D's
aligned depth (noise, glare, far-cone bleed, holes, range limits) from the clean layers.

All randomness comes from the caller's ``rng`` (same state => same images). Depth in mm, 0 = no
data. Intermediates live in the thread's :class:`mission.sim.render_params.Scratch` (a few
reused for more than one step, to keep a frame's memory small); the images returned are new
arrays.
"""
from __future__ import annotations

import functools
import math
from typing import Tuple

import cv2
import numpy as np

from mission.sim.render_params import (DEFAULT_RENDER_PARAMS, WALL, Alloc, RenderLayers, RenderParams,
                                       fresh, thread_scratch)

# ------------------------------------------------------------------------------------------
# random numbers: raw bits of the bit generator mapped through tables (a fraction of the time
# of numpy's float samplers, which were the sensor model's largest cost)

def _random_bytes(rng: np.random.Generator, shape: Tuple[int, ...], dtype=np.uint8) -> np.ndarray:
    """Uniform random integers of the unsigned ``dtype`` (all its values equally likely) in
    ``shape``, from the raw 64-bit output of ``rng``'s bit generator."""
    n = math.prod(shape) * np.dtype(dtype).itemsize
    raw = rng.bit_generator.random_raw((n + 7) // 8)
    return raw.view(np.uint8)[:n].view(dtype).reshape(shape)


@functools.lru_cache(maxsize=8)
def _uniform_noise_lut(sigma: float) -> np.ndarray:
    """(1, 256) float32: byte value -> a luminance offset, uniform on [-a/2, a/2) (the byte's
    centre) with standard deviation ``sigma`` grey levels at grey level 160."""
    width = sigma / 160.0 * math.sqrt(12.0)
    return (((np.arange(256, dtype=np.float64) + 0.5) / 256.0 - 0.5) * width).astype(np.float32).reshape(1, 256)


_NORMAL_BITS = 12     # 4096 quantiles: a 16 kB table stays in the L1 cache beside the frame


@functools.lru_cache(maxsize=1)
def _normal_quantiles() -> np.ndarray:
    """(4096,) float32: the standard normal's quantiles at (i + 0.5) / 4096 (|z| <= 3.67), so
    that a uniform 12-bit index draws a standard normal number (inverse-CDF sampling)."""
    from statistics import NormalDist
    inv, n = NormalDist().inv_cdf, 1 << _NORMAL_BITS
    return np.array([inv((i + 0.5) / n) for i in range(n)], dtype=np.float32)


def _standard_normal(rng: np.random.Generator, shape: Tuple[int, int], out: np.ndarray) -> np.ndarray:
    """Standard normal float32 numbers into ``out`` (``shape``), from ``rng``'s raw bits."""
    idx = _random_bytes(rng, shape, np.uint16)
    idx &= (1 << _NORMAL_BITS) - 1
    return np.take(_normal_quantiles(), idx, out=out)


# ------------------------------------------------------------------------------------------
# random blob fields

def _blob_grid(shape: Tuple[int, int], blob_px: int) -> Tuple[int, int]:
    """Shape of the coarse grid of ``blob_px`` cells covering ``shape`` (two cells to spare
    per axis)."""
    b = max(int(blob_px), 1)
    return shape[0] // b + 2, shape[1] // b + 2


def _blob_cells(rng: np.random.Generator, shape: Tuple[int, int], blob_px: int) -> np.ndarray:
    """Uniform [0, 1) float32 values on the coarse grid of :func:`_blob_grid`."""
    return rng.random(_blob_grid(shape, blob_px), dtype=np.float32)


def _upsample(small: np.ndarray, shape: Tuple[int, int], blob_px: int, smooth: bool,
              alloc: Alloc, name: str) -> np.ndarray:
    """``small`` (a coarse grid of ``blob_px`` cells) upsampled (nearest: square blobs;
    smooth: bilinear, blobs of irregular shape) and cropped to ``shape``. Nearest upsampling
    commutes with per-cell functions, so a threshold may go to the coarse grid first. (OpenCV's
    exact nearest picks the same pixels as its plain nearest at a whole-number factor, faster.)"""
    b = max(int(blob_px), 1)
    gh, gw = small.shape
    big = alloc(name, (gh * b, gw * b), small.dtype)
    cv2.resize(small, (gw * b, gh * b), dst=big,
               interpolation=cv2.INTER_LINEAR if smooth else cv2.INTER_NEAREST_EXACT)
    return big[:shape[0], :shape[1]]


# ------------------------------------------------------------------------------------------
# RGB

@functools.lru_cache(maxsize=32)
def _material_luts(params: RenderParams) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One uint8 lookup table (256,) per B, G, R channel: the base colour of each material id."""
    colours = np.clip(np.round(params.material_lut()), 0, 255).astype(np.uint8)
    luts = np.zeros((3, 256), dtype=np.uint8)
    luts[:, :colours.shape[0]] = colours.T
    return luts[0], luts[1], luts[2]


def rgb_noise_bytes(shape: Tuple[int, int], rng: np.random.Generator,
                    params: RenderParams = DEFAULT_RENDER_PARAMS):
    """The RGB sensor's random numbers for an image of ``shape``: one uniform byte per pixel
    (None without noise). :func:`sensor_rgb` draws them first and draws nothing else, so
    drawing them here and passing them to :func:`sensor_rgb_from_noise` leaves ``rng`` in
    the same state and gives the same image."""
    return _random_bytes(rng, shape) if params.rgb_noise > 0 else None


def sensor_rgb(layers: RenderLayers, rng: np.random.Generator,
               params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """BGR uint8 image from the layers: material colour x shade x exposure, wash, noise.

    ``rgb_noise`` is the sigma (grey levels at a mid-grey surface) of a uniform luminance
    noise (256 levels, one random byte per pixel), the same on the three channels. Per
    channel: ``round(colour x luminance)`` saturated to 0..255 (OpenCV's multiply), then
    ``+ round(255 wash)``.
    """
    return sensor_rgb_from_noise(layers, rgb_noise_bytes(layers.shade.shape, rng, params), params)


def sensor_rgb_from_noise(layers: RenderLayers, noise_bytes,
                          params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """:func:`sensor_rgb` with its random bytes given (:func:`rgb_noise_bytes`); uses no
    generator, so it may run beside the depth sensor in another thread."""
    p = params
    new = thread_scratch()
    shape = layers.shade.shape
    gain = np.float32(p.exposure * (1.0 - p.wash))
    lum = layers.shade
    if gain != 1.0:                                             # (x 1 is exact: skipped)
        lum = np.multiply(lum, gain, out=new("rgb.lum", shape, np.float32))
    if noise_bytes is not None:
        # uniform noise of the given sigma at a surface of grey level 160
        noise = cv2.LUT(noise_bytes, _uniform_noise_lut(float(p.rgb_noise)),
                        dst=new("rgb.noise", shape, np.float32))
        lum = np.add(lum, noise, out=noise)
    m = layers.material
    channels = []
    for c, lut in enumerate(_material_luts(p)):
        base = cv2.LUT(m, lut, dst=new(f"rgb.{c}", shape, np.uint8))
        channels.append(cv2.multiply(base, lum, dst=base, dtype=cv2.CV_8U))
    out = cv2.merge(channels)                                   # saturating, above
    if p.wash > 0:
        w = float(round(255.0 * p.wash))
        out = cv2.add(out, (w, w, w, 0.0))
    return out


# ------------------------------------------------------------------------------------------
# depth

def _bleed(layers: RenderLayers, rng: np.random.Generator, p: RenderParams) -> np.ndarray:
    """The depth with far cones in front of a wall partly at the wall's depth (a copy when
    any pixel changes, else ``layers.depth_m`` itself)."""
    d = layers.depth_m
    w0, w1, w2, w3 = layers.cone_window or (0, d.shape[0], 0, d.shape[1])
    cone_px = layers.object_id[w0:w1, w2:w3] >= 0
    rows = np.flatnonzero(cone_px.any(axis=1))
    if not rows.size:
        return d
    cols = np.flatnonzero(cone_px.any(axis=0))
    cone_px = cone_px[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    r0, r1, c0, c1 = w0 + rows[0], w0 + rows[-1] + 1, w2 + cols[0], w2 + cols[-1] + 1
    dd = d[r0:r1, c0:c1]
    back = layers.backdrop_depth_m[r0:r1, c0:c1]
    with np.errstate(invalid="ignore"):
        prob = np.float32(p.bleed_max) * np.clip(
            (dd - np.float32(p.bleed_start_m)) / np.float32(p.bleed_full_m - p.bleed_start_m), 0.0, 1.0)
    field = _upsample(_blob_cells(rng, dd.shape, 3), dd.shape, 3, False, fresh, "")
    bleed = cone_px & (back <= p.max_depth_m) & (field < prob)
    if bleed.any():
        d = d.copy()
        np.copyto(d[r0:r1, c0:c1], back, where=bleed)
    return d


def _punch_holes(valid: np.ndarray, rng: np.random.Generator, fraction: float, blob_px: int) -> None:
    """Clear square blobs of ``blob_px`` pixels in ``valid`` (in place), each cell of the blob
    grid (:func:`_blob_grid`) a hole with probability ``fraction`` (16-bit resolution)."""
    H, W = valid.shape
    b = max(int(blob_px), 1)
    cells = _random_bytes(rng, _blob_grid((H, W), b), np.uint16)
    r, c = np.nonzero(cells < int(round(fraction * 65536.0)))
    inside = (r * b < H) & (c * b < W)
    r, c = r[inside], c[inside]
    if not r.size:
        return
    full = (r + 1) * b <= H
    full &= (c + 1) * b <= W
    if full.all() and H % b == 0 and W % b == 0:        # one fancy assignment on the blocks
        valid.reshape(H // b, b, W // b, b)[r, :, c, :] = False
        return
    for y, x in zip((r * b).tolist(), (c * b).tolist()):
        valid[y:y + b, x:x + b] = False


def _glare(layers: RenderLayers, d: np.ndarray, out: np.ndarray, valid: np.ndarray,
           rng: np.random.Generator, p: RenderParams, new: Alloc) -> np.ndarray:
    """Glare on the bright uniform walls: blobs of no depth (``valid`` cleared in place) or a
    wrong one (0.5 .. 1.5 x the true depth ``d``); returns the depth (``out``, or a copy
    when ``out`` is ``d``)."""
    H, W = d.shape
    cells = _blob_cells(rng, (H, W), p.glare_blob_px)
    field = _upsample(cells, (H, W), p.glare_blob_px, True, new, "glare.field")
    # a bilinear field is not uniform (it gathers around 0.5): the thresholds are moved
    # so that about glare_prob of a column's wall pixels fall below them
    gp = layers.glare_prob.astype(np.float32)
    thr = (np.float32(0.5) + (gp - np.float32(0.5)) / np.float32(1.6))[None, :]
    glare = np.less(field, thr, out=new("glare.mask", (H, W), bool))
    glare &= np.equal(layers.material, WALL, out=new("depth.mask", (H, W), bool))
    if not glare.any():
        return out
    thr_wrong = (np.float32(0.5)
                 + (gp * np.float32(p.glare_wrong) - np.float32(0.5)) / np.float32(1.6))[None, :]
    wrong = np.less(field, thr_wrong, out=new("glare.wrong", (H, W), bool))
    wrong &= glare
    wrong_px = np.flatnonzero(wrong)
    if wrong_px.size:
        b = max(int(p.glare_blob_px), 1)
        scale = _blob_cells(rng, (H, W), p.glare_blob_px)
        scale += np.float32(0.5)
        out = out.copy() if out is d else out
        r, c = np.divmod(wrong_px, W)
        out.reshape(-1)[wrong_px] = d.reshape(-1)[wrong_px] * scale[r // b, c // b]
        glare &= ~wrong
    valid &= ~glare
    return out


def sensor_depth(layers: RenderLayers, camera, rng: np.random.Generator,
                 params: RenderParams = DEFAULT_RENDER_PARAMS) -> np.ndarray:
    """Aligned depth (depth_height, depth_width) uint16 mm, 0 = no data, from the layers.

    Gaussian noise of sigma ``k d^2`` (tabulated quantiles, drawn on 2 x 2 RGB-pixel cells:
    stereo noise is spatially correlated), wall glare, far-cone bleed, hole blobs, holes at discontinuities,
    no data outside [min_depth_m, max_depth_m]; then resized (nearest pixel centre) to the
    depth image size.
    """
    p = params
    new = thread_scratch()
    d = layers.depth_m
    H, W = d.shape
    # the seed's weak spot: far cones in front of a white wall take the wall's depth in places
    if p.bleed_max > 0 and p.bleed_full_m > p.bleed_start_m:
        d = _bleed(layers, rng, p)
    out = d
    if p.depth_noise_k > 0:
        gh, gw = (H + 1) // 2, (W + 1) // 2
        small = _standard_normal(rng, (gh, gw), new("depth.noise_cells", (gh, gw), np.float32))
        noise = _upsample(small, (H, W), 2, False, new, "depth.noise")
        with np.errstate(invalid="ignore"):
            out = np.multiply(d, np.float32(p.depth_noise_k), out=new("depth.out", (H, W), np.float32))
            out *= d                                         # d + k d d noise, in that order
            out *= noise
            out += d
    valid = new("depth.valid", (H, W), bool)
    with np.errstate(invalid="ignore"):
        np.greater_equal(d, np.float32(p.min_depth_m), out=valid)
        valid &= np.less_equal(d, np.float32(p.max_depth_m), out=new("depth.mask", (H, W), bool))
    if p.glare > 0 and layers.glare_prob.max() > 0:
        out = _glare(layers, d, out, valid, rng, p, new)
    if p.hole_fraction > 0:
        _punch_holes(valid, rng, p.hole_fraction, p.hole_blob_px)
    if p.edge_hole_px > 0 and p.edge_jump > 0:
        # a depth jump (max / min of a neighbourhood above 1 + edge_jump) leaves a hole
        k = np.ones((2 * int(p.edge_hole_px) + 1,) * 2, np.uint8)
        hi = cv2.dilate(d, k, dst=new("depth.hi", (H, W), np.float32), borderType=cv2.BORDER_REPLICATE)
        lo = cv2.erode(d, k, dst=new("depth.mm", (H, W), np.float32), borderType=cv2.BORDER_REPLICATE)
        lo *= np.float32(1.0 + p.edge_jump)
        jump = np.greater(hi, lo, out=new("depth.mask", (H, W), bool))
        valid &= np.invert(jump, out=jump)
    mask = new("depth.mask", (H, W), bool)
    with np.errstate(invalid="ignore", over="ignore"):
        mm = np.multiply(out, np.float32(1000.0), out=new("depth.mm", (H, W), np.float32))
        mm += np.float32(0.5)
        valid &= np.greater_equal(mm, 0.0, out=mask)
        valid &= np.less(mm, 65535.0, out=mask)
        mm16 = new("depth.mm16", (H, W), np.uint16)
        np.copyto(mm16, mm, casting="unsafe")
    mm16 *= valid
    # to the depth image's size, nearest pixel centre (a new array)
    return cv2.resize(mm16, (int(camera.depth_width), int(camera.depth_height)),
                      interpolation=cv2.INTER_NEAREST_EXACT)

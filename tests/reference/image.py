"""Pixel-level references: bilinear resampling with pixel-centre mapping, Rec.709 grey, noise hash."""
from __future__ import annotations

import numpy as np


def bilinear_resample(src: np.ndarray, dw: int, dh: int) -> np.ndarray:
    """src (H, W, C) sampled at dst pixel centres: s = (d + 0.5) * S / D - 0.5, edge clamp."""
    src = np.asarray(src, dtype=np.float64)
    if src.ndim == 2:
        src = src[..., None]
    sh, sw = src.shape[:2]
    xs = (np.arange(dw) + 0.5) * sw / dw - 0.5
    ys = (np.arange(dh) + 0.5) * sh / dh - 0.5
    x0, y0 = np.floor(xs).astype(int), np.floor(ys).astype(int)
    fx, fy = xs - x0, ys - y0
    x0c, x1c = np.clip(x0, 0, sw - 1), np.clip(x0 + 1, 0, sw - 1)
    y0c, y1c = np.clip(y0, 0, sh - 1), np.clip(y0 + 1, 0, sh - 1)
    top = src[y0c][:, x0c] * (1 - fx)[None, :, None] + src[y0c][:, x1c] * fx[None, :, None]
    bot = src[y1c][:, x0c] * (1 - fx)[None, :, None] + src[y1c][:, x1c] * fx[None, :, None]
    return top * (1 - fy)[:, None, None] + bot * fy[:, None, None]


def grayscale(rgba: np.ndarray) -> np.ndarray:
    l = rgba[..., 0] * 0.2126 + rgba[..., 1] * 0.7152 + rgba[..., 2] * 0.0722
    out = np.empty_like(rgba, dtype=np.float64)
    out[..., 0] = out[..., 1] = out[..., 2] = l
    out[..., 3] = rgba[..., 3]
    return out


M32 = np.uint64(0xFFFFFFFF)


def lowbias32(x):
    """Chris Wellons' lowbias32 integer hash on uint32 arrays (computed in uint64 and masked)."""
    x = np.asarray(x, dtype=np.uint64) & M32
    x ^= x >> np.uint64(16)
    x = (x * np.uint64(0x7FEB352D)) & M32
    x ^= x >> np.uint64(15)
    x = (x * np.uint64(0x846CA68B)) & M32
    x ^= x >> np.uint64(16)
    return x


def hash4(a, b, c, d):
    return lowbias32(np.uint64(a) ^ lowbias32(np.uint64(b) ^ lowbias32(np.uint64(c) ^ lowbias32(d))))


def u01(h):
    return (np.asarray(h, dtype=np.uint64) >> np.uint64(8)).astype(np.float64) / 16777216.0


def dither_noise(width: int, height: int, frame: int, seed: int) -> np.ndarray:
    """Triangular noise in [-0.5, 0.5] (units of one LSB) per pixel: 0.5 * (u1 + u2 - 1)."""
    y, x = np.mgrid[0:height, 0:width]
    h = hash4(x.astype(np.uint64), y.astype(np.uint64), np.uint64(frame), np.uint64(seed))
    h2 = lowbias32(h ^ np.uint64(0x9E3779B9))
    return 0.5 * (u01(h) + u01(h2) - 1.0)

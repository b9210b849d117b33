"""NumPy reference of motion_blur.cl (MotionBlurPass), in float64: tile max, neighbour max, the gather."""
from __future__ import annotations

import numpy as np

from tests.reference.image import hash4, u01


def velocities(motion, scale, min_speed, max_speed):
    v = np.asarray(motion, np.float64) * scale
    streak = 2 * np.linalg.norm(v, axis=-1, keepdims=True)
    v = np.where(streak >= max(min_speed, 1e-300), v, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(streak > max_speed, v * (max_speed / streak), v)


def _longest(blocks):
    """The vector of largest length over axis -2 of (..., n, 2) (the first of equals)."""
    l2 = np.sum(blocks * blocks, axis=-1)
    k = np.argmax(l2, axis=-1)
    return np.take_along_axis(blocks, k[..., None, None], axis=-2)[..., 0, :]


def motion_blur(color, depth, motion, scale, min_speed, max_speed, tile, samples, background=1e9, seed=0,
                trailing=False):
    color = np.asarray(color, np.float64)
    h, w = depth.shape
    v = velocities(motion, scale, min_speed, max_speed)
    tw, th = -(-w // tile), -(-h // tile)
    pad = np.zeros((th * tile, tw * tile, 2))
    pad[:h, :w] = v
    tiles = _longest(pad.reshape(th, tile, tw, tile, 2).transpose(0, 2, 1, 3, 4).reshape(th, tw, tile * tile, 2))
    nb = np.zeros((th + 2, tw + 2, 2))
    nb[1:-1, 1:-1] = tiles
    stack = np.stack([nb[1 + dy:th + 1 + dy, 1 + dx:tw + 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=-2)
    neighbours = _longest(stack)
    d = np.asarray(depth, np.float64)
    d = np.where((d >= background) | ~(d > 0), 1e9, d)
    y, x = np.mgrid[0:h, 0:w]
    vn = neighbours[y // tile, x // tile]
    reach = 2.0 if trailing else 1.0  # a streak's reach from its pixel, in half-streaks
    lx = reach * np.linalg.norm(v, axis=-1)
    wsum = 1.0 / np.maximum(lx, 0.5)
    acc = color * wsum[..., None]
    jit = u01(hash4(x, y, 0x6D62, seed)) - 0.5

    def front(da, db):
        return np.clip(1 - (da - db) / (0.02 * np.minimum(da, db)), 0, 1)

    def cone(r, s):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(s > 0, np.clip(1 - r / s, 0, 1), 0.0)

    def cylinder(r, s):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip((r - 0.95 * s) / (0.1 * s), 0, 1)
        return np.where(s > 0, 1 - t * t * (3 - 2 * t), (r <= 0).astype(np.float64))

    for i in range(samples):
        t = -1 + 2 * (i + 0.5 + jit) / samples + (1.0 if trailing else 0.0)
        off = vn * t[..., None]
        sx = np.clip(np.floor(x + 0.5 + off[..., 0]).astype(np.int64), 0, w - 1)
        sy = np.clip(np.floor(y + 0.5 + off[..., 1]).astype(np.int64), 0, h - 1)
        dist = np.linalg.norm(off, axis=-1)
        dy, ly = d[sy, sx], lx[sy, sx]
        wy = front(dy, d) * cone(dist, ly) + front(d, dy) * cone(dist, lx) + 2 * cylinder(dist, ly) * cylinder(dist, lx)
        acc += wy[..., None] * color[sy, sx]
        wsum += wy
    out = acc / wsum[..., None]
    still = np.linalg.norm(vn, axis=-1) < 0.5
    return np.where(still[..., None], color, out)

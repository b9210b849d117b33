"""NumPy reference of lens.cl (LensDistortionPass), in float64: the Brown-Conrady model, its inverse by
fixed-point iteration (not the kernel's Newton steps), bilinear and Catmull-Rom sampling, dispersion."""
from __future__ import annotations

import numpy as np


def brown(x, y, k1, k2, k3, p1, p2):
    r2 = x * x + y * y
    s = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    return (x * s + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * s + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def brown_inverse(x, y, k1, k2, k3, p1, p2, iterations=200):
    """u with brown(u) = (x, y): u <- (q - tangential(u)) / s(u), which converges for moderate coefficients."""
    ux, uy = x.copy(), y.copy()
    for _ in range(iterations):
        r2 = ux * ux + uy * uy
        s = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
        tx = 2 * p1 * ux * uy + p2 * (r2 + 2 * ux * ux)
        ty = p1 * (r2 + 2 * uy * uy) + 2 * p2 * ux * uy
        ux, uy = (x - tx) / s, (y - ty) / s
    return ux, uy


def _catmull_rom(t):
    t = np.abs(t)
    return np.where(t < 1, (1.5 * t - 2.5) * t * t + 1, np.where(t < 2, ((-0.5 * t + 2.5) * t - 4) * t + 2, 0.0))


def sample(img, px, py, bicubic):
    """img (h, w, c) at continuous positions (pixel centres at +0.5): taps clamped to the edge, 0 outside."""
    h, w = img.shape[:2]
    x, y = px - 0.5, py - 0.5
    bx, by = np.floor(x), np.floor(y)
    fx, fy = x - bx, y - by
    out = np.zeros(px.shape + (img.shape[2],))
    taps = range(-1, 3) if bicubic else range(0, 2)
    for j in taps:
        wy = _catmull_rom(j - fy) if bicubic else np.where(j == 0, 1 - fy, fy)
        ty = np.clip(by.astype(np.int64) + j, 0, h - 1)
        for i in taps:
            wx = _catmull_rom(i - fx) if bicubic else np.where(i == 0, 1 - fx, fx)
            tx = np.clip(bx.astype(np.int64) + i, 0, w - 1)
            out += (wx * wy)[..., None] * img[ty, tx]
    inside = (px >= 0) & (py >= 0) & (px <= w) & (py <= h)
    return np.where(inside[..., None], out, 0.0)


def lens_distortion(img, coefficients, undistort=False, dispersion=0.0, bicubic=True, window=None):
    """The pass on an (h, w, 4) image: out(q) = img(D(q)) undistorting, img(D^-1(q)) distorting; ``window`` =
    (ox, oy, dw, dh) the display window the model is centred and normalised on (default: the whole image)."""
    img = np.asarray(img, np.float64)
    h, w = img.shape[:2]
    ox, oy, dw, dh = window or (0, 0, w, h)
    cx, cy, radius = ox + dw / 2, oy + dh / 2, np.hypot(dw, dh) / 2
    y, x = np.mgrid[0:h, 0:w] + 0.5
    qx, qy = (x - cx) / radius, (y - cy) / radius
    mx, my = brown(qx, qy, *coefficients) if undistort else brown_inverse(qx, qy, *coefficients)
    out = sample(img, cx + mx * radius, cy + my * radius, bicubic)
    if dispersion:
        red = sample(img, cx + mx * radius * (1 + dispersion), cy + my * radius * (1 + dispersion), bicubic)
        blue = sample(img, cx + mx * radius * (1 - dispersion), cy + my * radius * (1 - dispersion), bicubic)
        out[..., 0], out[..., 2] = red[..., 0], blue[..., 2]
    return out

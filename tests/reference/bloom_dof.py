"""NumPy references of BloomPass and DepthOfFieldPass, written from guide/passes.md section 4 (float64)."""
from __future__ import annotations

import numpy as np

from tests.reference.image import hash4, u01
from tests.reference.screen_space import is_sky

LUMA = np.array([0.2126, 0.7152, 0.0722])


def bilinear_at(img, px, py):
    """img (H, W, C) at continuous positions (pixel centres at +0.5), edge clamp."""
    h, w = img.shape[:2]
    x, y = px - 0.5, py - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0, y0 = x0.astype(int), y0.astype(int)
    xa, xb = np.clip(x0, 0, w - 1), np.clip(x0 + 1, 0, w - 1)
    ya, yb = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    top = img[ya, xa] * (1 - fx) + img[ya, xb] * fx
    bot = img[yb, xa] * (1 - fx) + img[yb, xb] * fx
    return top * (1 - fy) + bot * fy


def prefilter(c, threshold, knee):
    c = np.maximum(c, 0.0)
    b = c[..., :3].max(axis=-1, keepdims=True)
    s = np.clip(b - threshold + knee, 0.0, 2 * knee)
    s = s * s / (4 * knee + 1e-5)
    return c * (np.maximum(b - threshold, s) / np.maximum(b, 1e-5))


def downsample13(src, dw, dh, threshold=None, knee=None, karis=False):
    """Jimenez's 13 taps as five 2x2 boxes (inner 0.5, corners 0.125), optional prefilter; with ``karis`` each
    box is the average of its taps weighted by 1 / (1 + luma / 4)."""
    src = np.asarray(src, np.float64)
    sh, sw = src.shape[:2]
    y, x = np.mgrid[0:dh, 0:dw]
    cx, cy = (x + 0.5) * sw / dw, (y + 0.5) * sh / dh

    def tap(ox, oy):
        v = bilinear_at(src, cx + ox, cy + oy)
        return prefilter(v, threshold, knee) if threshold is not None else v

    t = {(ox, oy): tap(ox, oy) for ox, oy in [(-2, -2), (0, -2), (2, -2), (-1, -1), (1, -1), (-2, 0), (0, 0),
                                               (2, 0), (-1, 1), (1, 1), (-2, 2), (0, 2), (2, 2)]}
    boxes = [((-1, -1), (1, -1), (-1, 1), (1, 1)), ((-2, -2), (0, -2), (-2, 0), (0, 0)),
             ((0, -2), (2, -2), (0, 0), (2, 0)), ((-2, 0), (0, 0), (-2, 2), (0, 2)), ((0, 0), (2, 0), (0, 2), (2, 2))]
    acc = 0.0
    for q, box in enumerate(boxes):
        if karis:
            wts = [1 / (1 + (t[o][..., :3] @ LUMA)[..., None] / 4) for o in box]
            avg = sum(t[o] * wt for o, wt in zip(box, wts)) / sum(wts)
        else:
            avg = sum(t[o] for o in box) / 4
        acc = acc + avg * (0.5 if q == 0 else 0.125)
    return acc


def upsample_tent(low, high, radius, scale=1.0):
    """(high + 3x3 tent of bilinear taps of low at +-radius destination texels) * scale."""
    dh, dw = high.shape[:2]
    out = np.asarray(high, np.float64).copy()
    if low is not None:
        lh, lw = low.shape[:2]
        y, x = np.mgrid[0:dh, 0:dw]
        t = 0.0
        for j in (-1, 0, 1):
            for i in (-1, 0, 1):
                wt = (2 - abs(i)) * (2 - abs(j))
                t = t + wt * bilinear_at(np.asarray(low, np.float64), (x + 0.5 + i * radius) * lw / dw,
                                         (y + 0.5 + j * radius) * lh / dh)
        out = out + t / 16
    return out * scale


def bloom(scene, levels, threshold, knee, radius):
    """dict with bloom_mip{k}, bloom_up{k} and bloom for the level sizes ``levels``."""
    out = {}
    mips = [downsample13(scene, *levels[0], threshold, knee, karis=True)]
    for k in range(1, len(levels)):
        mips.append(downsample13(mips[-1], *levels[k]))
    n = len(levels)
    for k, m in enumerate(mips):
        out[f"bloom_mip{k}"] = m
    up = mips[-1]
    for k in range(n - 2, 0, -1):
        up = upsample_tent(up, mips[k], radius)
        out[f"bloom_up{k}"] = up
    out["bloom"] = upsample_tent(up if n > 1 else None, mips[0], radius, 1.0 / n)
    return out


def coc_depth(depth, focus, rng, max_r, background=1e9):
    z = np.asarray(depth, np.float64)
    sky = is_sky(z, background)
    zz = np.where(sky, focus, z)
    c = np.sign(zz - focus) * np.clip((np.abs(zz - focus) - rng / 2) / rng, 0, 1) * max_r
    return np.where(sky, max_r, c)


def coc_physical(depth, focus, f_stop, focal_mm, sensor_mm, height, max_r, background=1e9):
    """Thin lens: diameter A F |z - f| / (z (f - F)) on the sensor, A = F / N; radius = diameter / 2 in px."""
    F = focal_mm / 1000.0
    A = F / f_stop
    z = np.asarray(depth, np.float64)
    sky = is_sky(z, background)
    zz = np.where(sky, 1.0, z)
    dia = np.where(sky, A * F / (focus - F), A * F * np.abs(zz - focus) / (zz * (focus - F)))
    px = dia / (sensor_mm / 1000.0) * height
    return np.where(sky, 1.0, np.sign(zz - focus)) * np.minimum(px / 2, max_r)


def coc_tilt_shift(w, h, angle, center, amount, max_r):
    y, x = np.mgrid[0:h, 0:w]
    u, v = (x + 0.5) / w * 2 - 1, (y + 0.5) / h * 2 - 1
    d = np.abs(-np.sin(angle) * u + np.cos(angle) * v - center)
    return np.clip((d - 0.15) / 0.5, 0, 1) * amount * max_r


def golden_disc(n):
    i = np.arange(n)
    r = np.sqrt((i + 0.5) / n)
    return np.stack([r * np.cos(i * 2.39996323), r * np.sin(i * 2.39996323)], -1)


def dof_gather(scene, coc, n_taps, max_r, bokeh_threshold, bokeh_intensity, seed=0):
    """Scatter-as-gather: probe for foreground spreaders, then coverage-weighted golden-angle taps."""
    scene = np.asarray(scene, np.float64)
    coc = np.asarray(coc, np.float64)
    h, w = coc.shape
    y, x = np.mgrid[0:h, 0:w]
    rot = 2 * np.pi * u01(hash4(x, y, 0, seed))
    cr, sr = np.cos(rot), np.sin(rot)
    disc = golden_disc(n_taps)

    def at(off_x, off_y):
        qx = np.clip(np.floor(x + 0.5 + off_x).astype(int), 0, w - 1)
        qy = np.clip(np.floor(y + 0.5 + off_y).astype(int), 0, h - 1)
        return qx, qy

    radius = np.abs(coc)
    for ux, uy in disc:
        r = max_r * np.hypot(ux, uy)
        qx, qy = at(max_r * (ux * cr - uy * sr), max_r * (ux * sr + uy * cr))
        ct = coc[qy, qx]
        radius = np.where((ct < coc) & (np.abs(ct) >= r), np.maximum(radius, np.abs(ct)), radius)

    def bokeh(c):
        return 1 + bokeh_intensity * np.maximum(c[..., :3] @ LUMA - bokeh_threshold, 0)

    wc = bokeh(scene)
    acc = scene[..., :3] * wc[..., None]
    wsum = wc.copy()
    for ux, uy in disc:
        r = radius * np.hypot(ux, uy)
        qx, qy = at(radius * (ux * cr - uy * sr), radius * (ux * sr + uy * cr))
        ct = coc[qy, qx]
        e = np.where(ct < coc, np.abs(ct), np.minimum(np.abs(ct), np.abs(coc)))
        cover = np.clip(e - r + 0.5, 0, 1)
        c = scene[qy, qx]
        wt = cover * bokeh(c)
        acc += c[..., :3] * wt[..., None]
        wsum += wt
    out = scene.copy()
    blur = radius >= 0.5
    out[..., :3] = np.where(blur[..., None], acc / wsum[..., None], scene[..., :3])
    return out

"""NumPy reference of glare.cl (GlarePass), in float64, built from clfx.passes.glare's schedule (the angles,
pyramid sizes and shares are plain arithmetic there; the pixels are computed here)."""
from __future__ import annotations

import math

import numpy as np

GHOST_SCALE = (-0.5, -1.25, 0.6, -2.0, 0.3, -0.25)
GHOST_TINT = ((0.12, 0.09, 0.05), (0.04, 0.07, 0.12), (0.05, 0.10, 0.05), (0.02, 0.02, 0.04), (0.09, 0.04, 0.09),
              (0.07, 0.07, 0.07))


def tap0(img, px, py):
    """Bilinear taps of (h, w, c) at positions (centres at +0.5); taps beyond the edge weigh 0."""
    h, w = img.shape[:2]
    x, y = px - 0.5, py - 0.5
    bx, by = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = x - bx, y - by
    out = np.zeros(np.shape(px) + (img.shape[2],))
    for kx in (0, 1):
        for ky in (0, 1):
            tx, ty = bx + kx, by + ky
            wk = (fx if kx else 1 - fx) * (fy if ky else 1 - fy)
            ok = (tx >= 0) & (ty >= 0) & (tx < w) & (ty < h)
            out += np.where(ok, wk, 0.0)[..., None] * img[np.clip(ty, 0, h - 1), np.clip(tx, 0, w - 1)]
    return out


def highlights(c, threshold, smoothness, maximum):
    rgb = np.maximum(np.asarray(c, np.float64)[..., :3], 0)
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722])
    k = smoothness * threshold
    over = lum - threshold
    soft = np.where((k > 0) & (np.abs(over) < k), (over + k) ** 2 / (4 * k if k > 0 else 1), np.maximum(over, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        hl = np.where((lum > 1e-6)[..., None], rgb * (soft / lum)[..., None], 0.0)
    if maximum > 0:
        hl = np.minimum(hl, maximum)
    return np.concatenate([hl, np.zeros(hl.shape[:2] + (1,))], -1)


def streak(src, step, wgt):
    h, w = src.shape[:2]
    y, x = np.mgrid[0:h, 0:w] + 0.5
    acc, wsum, wk = np.zeros_like(src), 0.0, 1.0
    for k in range(4):
        acc += wk * tap0(src, x + step[0] * k, y + step[1] * k)
        wsum += wk
        wk *= wgt
    return acc / wsum


def downsample(src, f, dw, dh):
    sh, sw = src.shape[:2]
    out = np.zeros((dh, dw, src.shape[2]))
    for y in range(dh):
        for x in range(dw):
            out[y, x] = src[y * f:min(y * f + f, sh), x * f:min(x * f + f, sw)].reshape(-1, src.shape[2]).mean(0)
    return out


def upsample_add(low, high, weight):
    lh, lw = low.shape[:2]
    h, w = high.shape[:2]
    y, x = np.mgrid[0:h, 0:w] + 0.5
    px = np.clip(x * lw / w, 0.5, lw - 0.5)
    py = np.clip(y * lh / h, 0.5, lh - 0.5)
    return tap0(low, px, py) + weight * high


def ghosts(hq, w, h):
    qh, qw = hq.shape[:2]
    y, x = np.mgrid[0:h, 0:w] + 0.5
    acc = np.zeros((h, w, 4))
    for s, t in zip(GHOST_SCALE, GHOST_TINT):
        px = (w / 2 + (x - w / 2) * s) * qw / w
        py = (h / 2 + (y - h / 2) * s) * qh / h
        acc += np.array([*t, 0.0]) * tap0(hq, px, py)
    return acc


def glare(color, settings, angles, levels, shares):
    """The pass: ``angles`` (streaks), ``levels``/``shares`` (fog glow, over the glare's size) as
    clfx.passes.glare computes them."""
    g = settings.glare
    color = np.asarray(color, np.float64)
    fh, fw = color.shape[:2]
    f = g.factor()
    w, h = -(-fw // f), -(-fh // f)
    hl = downsample(highlights(color, g.threshold, g.smoothness, g.maximum), f, w, h)
    if g.mode in ("streaks", "simple_star"):
        acc = np.zeros_like(hl)
        for theta in angles:
            cur = hl
            for n in range(g.iterations):
                reach = 4.0 ** n
                cur = streak(cur, (-math.cos(theta) * reach / f, math.sin(theta) * reach / f), g.fade ** reach)
            acc += cur / len(angles)
    elif g.mode == "ghosts":
        acc = ghosts(downsample(hl, 4, -(-w // 4), -(-h // 4)), w, h)
    else:
        pyr = [hl]
        for k in range(1, len(levels)):
            pyr.append(downsample(pyr[-1], 2, *levels[k]))
        acc = shares[-1] * pyr[-1]
        for k in range(len(levels) - 2, -1, -1):
            acc = upsample_add(acc, pyr[k], shares[k])
    if (w, h) != (fw, fh):  # bilinear to the frame, edge-clamped
        y, x = np.mgrid[0:fh, 0:fw] + 0.5
        acc = tap0(acc, np.clip(x * w / fw, 0.5, w - 0.5), np.clip(y * h / fh, 0.5, h - 0.5))
    out = color.copy()
    out[..., :3] += g.strength * acc[..., :3]
    return out

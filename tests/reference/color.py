"""Tonemappers, grading and encodings in NumPy (float64), from docs/conventions.md, section 4."""
from __future__ import annotations

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])


def reinhard(c):
    return c / (1.0 + c)


def reinhard_extended(c, w):
    return c * (1.0 + c / (w * w)) / (1.0 + c)


def aces(c):
    x = 0.6 * c
    return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


ACES_IN = np.array([[0.59719, 0.35458, 0.04823], [0.07600, 0.90834, 0.01566], [0.02840, 0.13383, 0.83777]])
ACES_OUT = np.array([[1.60475, -0.53108, -0.07367], [-0.10208, 1.10813, -0.00605], [-0.00327, -0.07276, 1.07602]])


def aces_fitted(c):
    v = c @ ACES_IN.T
    v = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081)
    return np.clip(v @ ACES_OUT.T, 0.0, 1.0)


def _hable(x):
    a, b, c, d, e, f = 0.15, 0.50, 0.10, 0.20, 0.02, 0.30
    return ((x * (a * x + c * b) + d * e) / (x * (a * x + b) + d * f)) - e / f


def uncharted2(c):
    return _hable(2.0 * c) / _hable(11.2)


# AgX as Blender 5.0's AgX view forms it (clfx_color.h has the derivation and sources): float64, from
# E. Chow's AgX_LUT_Gen formulas (inset/outset of SB2383, log2 over [-10, 6.5] EV, J. Smith's sigmoid).
M709_2020 = np.array([[0.6274038959, 0.3292830384, 0.0433130657],
                      [0.0690972894, 0.9195403951, 0.0113623156],
                      [0.0163914389, 0.0880133079, 0.8955952532]])
AGX_INSET = np.array([[0.856627153315983, 0.0951212405381588, 0.0482516061458583],
                      [0.137318972929847, 0.761241990602591, 0.101439036467562],
                      [0.11189821299995, 0.0767994186031903, 0.811302368396859]])
AGX_OUTSET = np.linalg.inv(np.array([[0.899796955911611, 0.0871996192028351, 0.013003424885555],
                                     [0.11142098895748, 0.875575586156966, 0.0130034248855548],
                                     [0.11142098895748, 0.0871996192028349, 0.801379391839686]]))


def _agx_scale(lx, ly, tx, ty, power, slope):
    """The sigmoid's scale for limit (lx, ly) and transition (tx, ty) (J. Smith's tunable sigmoid)."""
    return ((slope * (lx - tx)) ** -power * ((slope * (lx - tx) / (ly - ty)) ** power - 1.0)) ** (-1.0 / power)


def agx_sigmoid(x, xp=10.0 / 16.5, yp=0.18 ** (1 / 2.4), slope=2.4, power=1.5):
    x = np.asarray(x, np.float64)
    s = np.where(x < xp, -_agx_scale(1.0, 1.0, 1.0 - xp, 1.0 - yp, power, slope), _agx_scale(1.0, 1.0, xp, yp, power, slope))
    u = slope * (x - xp) / s  # >= 0 on both sides (the toe's scale is negative)
    return s * u / (1.0 + u ** power) ** (1.0 / power) + yp


def _hue(c):
    mx, mn = c.max(-1), c.min(-1)
    d = mx - mn
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(mx == r, (g - b) / d, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4)) / 6
    return np.where(d > 0, h - np.floor(h), 0.0)


def _with_hue(c, h):
    v, mn = c.max(-1), c.min(-1)
    s = np.where(v > 0, (v - mn) / np.where(v > 0, v, 1.0), 0.0)
    h6 = (h - np.floor(h)) * 6
    k = np.floor(h6)
    f = h6 - k
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    k = k.astype(int) % 6
    return np.stack([np.choose(k, [v, q, p, p, t, v]), np.choose(k, [t, v, v, q, p, p]),
                     np.choose(k, [p, p, t, v, v, q])], -1)


def _guard_low(c, lum):
    """E. Chow's lower guard rail: offset negatives away, keeping the luminance (coefficients lum)."""
    inv = c.max(-1, keepdims=True) - c
    y_comp = inv.max(-1) - inv @ lum + c @ lum
    o = c + np.maximum(-c.min(-1), 0.0)[..., None]
    inv2 = o.max(-1, keepdims=True) - o
    y_new = inv2.max(-1) - inv2 @ lum + o @ lum
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(y_new > y_comp, y_comp / y_new, 1.0)
    return o * ratio[..., None]


def agx(c, look="None"):
    from clfx.agx_data import PUNCHY_LOG_CURVE

    v = np.maximum(np.asarray(c, np.float64), 0.0) @ M709_2020.T @ AGX_INSET.T
    if look == "Punchy":
        lo, rng = -12.47393, 12.5260688117 + 12.47393
        e = (np.log2(np.maximum(v, 1e-30)) - lo) / rng
        table = np.asarray(PUNCHY_LOG_CURVE)
        e = np.interp(np.clip(e, 0, 1), np.linspace(0, 1, len(table)), table)
        v = 2.0 ** (e * rng + lo)
    pre = _hue(v)
    y = agx_sigmoid((np.log2(np.maximum(v, 1e-30) / 0.18) + 10.0) / 16.5)
    lin = np.maximum(y, 0.0) ** 2.4
    lin = _with_hue(lin, pre + 0.4 * (_hue(lin) - pre))
    if look == "Golden":  # on the formed image, 2.4-encoded
        y = lin ** (1 / 2.4)
        luma = y @ LUMA
        y = np.maximum(y * np.array([1.0, 0.9, 0.5]), 0.0) ** 0.8
        lin = np.maximum(luma[..., None] + 0.8 * (y - luma[..., None]), 0.0) ** 2.4
    lin = lin @ AGX_OUTSET.T @ np.linalg.inv(M709_2020).T
    return np.clip(_guard_low(lin, LUMA), 0.0, 1.0)


def neutral(c):
    c = np.array(c, dtype=np.float64, copy=True)
    start, desat = 0.8 - 0.04, 0.15
    x = c.min(axis=-1, keepdims=True)
    offset = np.where(x < 0.08, x - 6.25 * x * x, 0.04)
    c = c - offset
    peak = c.max(axis=-1, keepdims=True)
    d = 1.0 - start
    new_peak = 1.0 - d * d / (peak + d - start)
    scaled = c * (new_peak / np.where(peak > 0, peak, 1.0))
    g = 1.0 - 1.0 / (desat * (peak - new_peak) + 1.0)
    compressed = scaled * (1 - g) + new_peak * g
    return np.where(peak < start, c, compressed)


def tonemap(c, name, white=4.0, look="None"):
    c = np.maximum(np.asarray(c, dtype=np.float64), 0.0)
    table = {"None": lambda v: np.clip(v, 0, 1), "Reinhard": reinhard,
             "ReinhardExtended": lambda v: reinhard_extended(v, white), "Aces": aces, "AcesFitted": aces_fitted,
             "Uncharted2": uncharted2, "AgX": lambda v: agx(v, look), "Neutral": neutral}
    return table[name](c)


def srgb_encode(v):
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(np.maximum(v, 0.0), 1 / 2.4) - 0.055)


def grade(t, saturation=1.0, contrast=1.0, brightness=0.0):
    """Step 8: saturation around Rec.709 luma, contrast around 0.5, brightness, clamp."""
    luma = (t @ LUMA)[..., None]
    t = luma + saturation * (t - luma)
    t = (t - 0.5) * contrast + 0.5
    return np.clip(t + brightness, 0.0, 1.0)

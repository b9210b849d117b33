"""Tonemappers, grading and encodings in NumPy (float64), from guide/passes.md section 4."""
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


# AgX (Sobotka), minimal form: inset, log2 over [-12.47393, 4.026069], polynomial sigmoid, outset, ^2.2
AGX_INSET = np.array([[0.842479062253094, 0.0423282422610123, 0.0423756549057051],
                      [0.0784335999999992, 0.878468636469772, 0.0784336],
                      [0.0792237451477643, 0.0791661274605434, 0.879142973793104]]).T
AGX_OUTSET = np.array([[1.19687900512017, -0.0528968517574562, -0.0529716355144438],
                       [-0.0980208811401368, 1.15190312990417, -0.0980434501171241],
                       [-0.0990297440797205, -0.0989611768448433, 1.15107367264116]]).T
AGX_LOOKS = {"None": None, "Golden": ((1.0, 0.9, 0.5), 0.8, 0.8), "Punchy": ((1.0, 1.0, 1.0), 1.35, 1.4)}


def agx(c, look="None"):
    lo, hi = -12.47393, 4.026069
    v = c @ AGX_INSET.T
    v = np.clip(np.log2(np.maximum(v, 1e-10)), lo, hi)
    x = (v - lo) / (hi - lo)
    v = (15.5 * x**6 - 40.14 * x**5 + 31.96 * x**4 - 6.868 * x**3 + 0.4298 * x**2 + 0.1191 * x - 0.00232)
    if AGX_LOOKS[look] is not None:
        slope, power, sat = AGX_LOOKS[look]
        luma = v @ LUMA
        v = np.maximum(v * np.array(slope), 0.0) ** power
        v = luma[..., None] + sat * (v - luma[..., None])
    v = v @ AGX_OUTSET.T
    return np.clip(np.maximum(v, 0.0) ** 2.2, 0.0, 1.0)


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

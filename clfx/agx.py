"""The AgX tonemap baked into a 3D LUT: what PostProcess applies for ``tonemap_algorithm = AgX`` by default.

The per-pixel AgX of ``clfx_color.h`` (``clfx_tm_agx``, Blender 5.0's "AgX" view formed analytically) costs
about as much as the rest of PostProcess several times over: two matrix products, a log2 encoding, a two-branch
sigmoid with fractional powers per channel, a power 2.4, two HSV hue round trips and a guard rail. Blender itself
applies AgX as a 3D LUT. So does clfx: :func:`agx_bake` evaluates the same formation (steps 1-5 of
``clfx_color.h``, the look included) in float64 on a 65^3 lattice behind a log2 shaper over [2^-16, 2^9]
(-13.5 .. +11.5 EV around 0.18), and the kernel interpolates it tetrahedrally.

The lattice holds the formed colour *before* the last two steps, the sRGB lower guard rail and the clamp to
[0, 1]: those are where AgX has kinks (a saturated red's blue channel sits at 0 and then rises), which a LUT
would round off; applied after the lookup they stay exact. The result is display-linear, graded and encoded
as the analytic curve's. Against the analytic kernel, over colours from 2^-14 to 2^9 including pure primaries:
mean 0.15 and at most 3.3 8-bit code values (the hue step's own kinks); ``color_grading.agx_exact`` (``--agx-exact``)
evaluates the formula per pixel instead.
"""
from __future__ import annotations

import functools

import numpy as np

from clfx.agx_data import PUNCHY_LOG_CURVE
from clfx.color import SHAPER_LOG2, LutBake

#: lattice points per side and the log2 shaper's range (absolute log2 of the working-space value)
AGX_LUT_SIZE = 65
AGX_SHAPER = (-16.0, 9.0)

_REC709_TO_REC2020 = np.array([[0.6274038959, 0.3292830384, 0.0433130657],
                               [0.0690972894, 0.9195403951, 0.0113623156],
                               [0.0163914389, 0.0880133079, 0.8955952532]])
_INSET = np.array([[0.856627153315983, 0.0951212405381588, 0.0482516061458583],
                   [0.137318972929847, 0.761241990602591, 0.101439036467562],
                   [0.11189821299995, 0.0767994186031903, 0.811302368396859]])
_OUTSET = np.array([[1.1271005818144366, -0.11060664309660322, -0.01649393871783457],
                    [-0.14132976349843826, 1.1578237022162718, -0.016493938717834253],
                    [-0.14132976349843823, -0.1106066430966029, 1.2519364065950402]])
_REC2020_TO_REC709 = np.array([[1.6604910022505237, -0.5876411388608229, -0.07284986333093674],
                               [-0.12455047460322743, 1.132899897131744, -0.008349422641806652],
                               [-0.01815076339335407, -0.10057889802510506, 1.118729661428517]])
#: the sigmoid's fulcrum, slope, toe/shoulder power and scales (clfx_color.h, step 4)
_XP, _YP, _SLOPE, _POWER = 10.0 / 16.5, 0.18 ** (1 / 2.4), 2.4, 1.5
_TOE, _SHOULDER = -0.5656756066543746, 0.7151982862790444
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def _sigmoid(x: np.ndarray) -> np.ndarray:
    s = np.where(x < _XP, _TOE, _SHOULDER)
    u = _SLOPE * (x - _XP) / s
    with np.errstate(invalid="ignore"):
        return s * u / (1.0 + np.abs(u) ** _POWER) ** (1.0 / _POWER) + _YP


def _hsv(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """HSV hue in [0, 1), saturation and value of (N, 3) colours (hue 0 where the colour is grey)."""
    v, mn = c.max(axis=1), c.min(axis=1)
    d = v - mn
    safe = np.where(d > 0, d, 1.0)
    r, g, b = c.T
    h = np.select([v == r, v == g], [(g - b) / safe, (b - r) / safe + 2.0], (r - g) / safe + 4.0) / 6.0
    h = np.where(d > 0, h - np.floor(h), 0.0)
    sat = np.where(v > 0, d / np.where(v > 0, v, 1.0), 0.0)
    return h, sat, v


def _from_hsv(h: np.ndarray, sat: np.ndarray, v: np.ndarray) -> np.ndarray:
    h6 = (h - np.floor(h)) * 6.0
    k = np.floor(h6).astype(int) % 6
    f = h6 - np.floor(h6)
    p, q, t = v * (1 - sat), v * (1 - sat * f), v * (1 - sat * (1 - f))
    table = np.stack([np.stack(x, axis=1) for x in ((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v),
                                                     (v, p, q))])  # (6, N, 3)
    return table[k, np.arange(len(k))]


def agx_formed(rgb: np.ndarray, look: str = "None") -> np.ndarray:
    """clfx_color.h's AgX up to (not including) the sRGB guard rail and the clamp, for (N, 3) linear Rec.709."""
    v = np.maximum(np.asarray(rgb, np.float64), 0.0) @ _REC709_TO_REC2020.T @ _INSET.T
    if look == "Punchy":
        lo, span = -12.47393, 12.5260688117 + 12.47393
        table = np.asarray(PUNCHY_LOG_CURVE, np.float64)
        e = np.clip((np.log2(np.maximum(v, 1e-30)) - lo) / span, 0.0, 1.0)
        v = 2.0 ** (np.interp(e, np.linspace(0.0, 1.0, len(table)), table) * span + lo)
    pre_hue = _hsv(v)[0]
    y = _sigmoid((np.log2(np.maximum(v, 1e-30) / 0.18) + 10.0) / 16.5)
    lin = np.maximum(y, 0.0) ** 2.4
    post_hue, sat, val = _hsv(lin)
    lin = _from_hsv(pre_hue + 0.4 * (post_hue - pre_hue), sat, val)
    if look == "Golden":
        y = lin ** (1 / 2.4)
        luma = (y @ _LUMA)[:, None]
        y = np.maximum(y * np.array([1.0, 0.9, 0.5]), 0.0) ** 0.8
        lin = np.maximum(luma + 0.8 * (y - luma), 0.0) ** 2.4
    return lin @ _OUTSET.T @ _REC2020_TO_REC709.T


@functools.lru_cache(maxsize=4)
def agx_bake(look: str = "None", size: int = AGX_LUT_SIZE) -> LutBake:
    """The AgX formation (``look``: None, Punchy, Golden) on a ``size``^3 lattice behind the log2 shaper
    AGX_SHAPER, as a :class:`clfx.color.LutBake` (indexed [b, g, r], float32; built once per process)."""
    lo, hi = AGX_SHAPER
    x = 2.0 ** (lo + np.linspace(0.0, 1.0, size) * (hi - lo)) - 2.0 ** lo  # the shaper's inverse at the nodes
    b, g, r = np.meshgrid(x, x, x, indexing="ij")
    lattice = agx_formed(np.stack([r.ravel(), g.ravel(), b.ravel()], axis=1), look)
    return LutBake(shaper=SHAPER_LOG2, lo=lo, hi=hi, lut3d=lattice.reshape(size, size, size, 3).astype(np.float32),
                   description=f"AgX ({look}) {size}^3")

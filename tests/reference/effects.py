"""NumPy reference of EffectsPass (clfx/kernels/effects.cl's order and formulas), float64."""
from __future__ import annotations

import numpy as np

from tests.reference.bloom_dof import LUMA, bilinear_at
from tests.reference.image import hash4, u01

MIRROR = {"None": 0, "Horizontal": 1, "Vertical": 2, "Both": 3}
GRADE = {"None": 0, "Cyberpunk": 1, "Sunset": 2, "Grayscale": 3, "Sepia": 4, "Matrix": 5, "HotMetal": 6}


def fx_u(a, b, frame, seed):
    return u01(hash4(a, b, frame, seed))


def grade_look(c, mode):
    l = c @ LUMA
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    if mode == 1:
        return np.stack([1.15 * r + 0.10 * b, 0.80 * g + 0.05 * b, 0.20 * r + 1.25 * b], -1)
    if mode == 2:
        return np.stack([1.20 * r + 0.10 * g, 0.05 * r + 0.90 * g, 0.70 * b], -1)
    if mode == 3:
        return np.repeat(l[..., None], 3, -1)
    if mode == 4:
        m = np.array([[0.393, 0.769, 0.189], [0.349, 0.686, 0.168], [0.272, 0.534, 0.131]])
        return c @ m.T
    if mode == 5:
        return np.stack([0.3 * l, 1.1 * l, 0.3 * l], -1)
    if mode == 6:
        return np.stack([np.clip(3 * l, 0, 1), np.clip(3 * l - 1, 0, 1), np.clip(3 * l - 2, 0, 1)], -1)
    return c


def hue_rotate(c, a):
    k = 1 / np.sqrt(3)
    axis = np.array([k, k, k])
    return c * np.cos(a) + np.cross(axis, c) * np.sin(a) + axis * (c @ axis)[..., None] * (1 - np.cos(a))


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0, 1)
    return t * t * (3 - 2 * t)


def effects(img, e: dict, frame=0, seed=0, fps=24.0, display=True):
    """``e``: effect parameters by their settings names (missing = off)."""
    g = lambda k, d=0.0: e.get(k, d)  # noqa: E731
    src = np.asarray(img, np.float64)
    h, w = src.shape[:2]
    t = frame / fps
    c = np.array([w / 2, h / 2])
    R = np.hypot(*c)
    y, x = np.mgrid[0:h, 0:w]
    p0x, p0y = x + 0.5, y + 0.5
    px, py = p0x.copy(), p0y.copy()
    if g("screen_shake"):
        px = px + g("screen_shake") * (2 * fx_u(0, 0, frame, seed) - 1)
        py = py + g("screen_shake") * (2 * fx_u(0, 1, frame, seed) - 1)
    m = MIRROR[g("mirror_mode", "None")]
    if m in (1, 3):
        px = np.where(px > c[0], w - px, px)
    if m in (2, 3):
        py = np.where(py > c[1], h - py, py)
    if g("kaleidoscope_segments"):
        seg = np.pi / g("kaleidoscope_segments")
        dx, dy = px - c[0], py - c[1]
        a = np.arctan2(dy, dx)
        a = np.abs(a - 2 * seg * np.floor(a / (2 * seg) + 0.5))
        r = np.hypot(dx, dy)
        px, py = c[0] + r * np.cos(a), c[1] + r * np.sin(a)
    if g("pixelate") > 1:
        b = g("pixelate")
        px = np.clip((np.floor(px / b) + 0.5) * b, 0.5, w - 0.5)
        py = np.clip((np.floor(py / b) + 0.5) * b, 0.5, h - 0.5)
    if g("wave_distortion"):
        px = px + g("wave_distortion") * np.sin(2 * np.pi * (py / 64 + t))
    if g("heat_distortion"):
        hx = g("heat_distortion") * np.sin(py * 0.15 + 4 * t)
        hy = g("heat_distortion") * np.cos(px * 0.12 + 3 * t)
        px, py = px + hx, py + hy
    if g("vhs_distortion"):
        px = px + g("vhs_distortion") * (2 * np.sin(p0y * 0.1 + 10 * t) + 6 * (fx_u(y, 2, frame, seed) - 0.5))
    if g("glitch_intensity"):
        band = y // 8
        on = fx_u(band, 3, frame, seed) < g("glitch_intensity")
        px = px + np.where(on, (fx_u(band, 4, frame, seed) - 0.5) * 0.2 * w * g("glitch_intensity"), 0.0)
    s = lambda qx, qy: bilinear_at(src, qx, qy)  # noqa: E731
    if g("radial_blur"):
        v = sum(s(c[0] + (px - c[0]) * (1 - g("radial_blur") * k / 8), c[1] + (py - c[1]) * (1 - g("radial_blur") * k / 8))
                for k in range(8)) / 8
    else:
        v = s(px, py)
    v = v.copy()
    if g("chromatic_aberration"):
        dx, dy = (px - c[0]) / R * g("chromatic_aberration"), (py - c[1]) / R * g("chromatic_aberration")
        v[..., 0] = s(px + dx, py + dy)[..., 0]
        v[..., 2] = s(px - dx, py - dy)[..., 2]
    if g("vhs_distortion"):
        v[..., 0] = s(px + 2 * g("vhs_distortion"), py)[..., 0]
        v[..., 2] = s(px - 2 * g("vhs_distortion"), py)[..., 2]
    if g("sharpen"):
        n = s(px + 1, py) + s(px - 1, py) + s(px, py + 1) + s(px, py - 1)
        v[..., :3] += g("sharpen") * (4 * v[..., :3] - n[..., :3])
    col = v[..., :3]
    if g("hue_rotation"):
        col = hue_rotate(col, g("hue_rotation"))
    if g("saturation"):
        l = (col @ LUMA)[..., None]
        col = l + (col - l) * (1 + g("saturation"))
    gm = GRADE[g("color_grade_mode", "None")]
    if gm:
        st = g("color_grade_strength", 1.0)
        col = col + (grade_look(col, gm) - col) * st
    if g("invert"):
        col = col + (np.maximum(1 - col, 0) - col) * g("invert")
    if g("color_posterize") > 1:
        lv = g("color_posterize") - 1
        col = np.floor(np.clip(col, 0, 1) * lv + 0.5) / lv
    if g("crt_scanlines"):
        col = np.where((y % 2 == 1)[..., None], col * (1 - g("crt_scanlines")), col)
    if g("vignette_intensity"):
        r = np.hypot(p0x - c[0], p0y - c[1]) / R
        rad, soft = g("vignette_radius", 0.75), g("vignette_smoothness", 0.5)
        col = col * (1 - g("vignette_intensity") * smoothstep(rad - soft, rad, r))[..., None]
    if g("film_grain"):
        col = col + g("film_grain") * (fx_u(x, y, frame, seed ^ 0x5BD1E995) - 0.5)[..., None]
    if g("letterbox"):
        bar = 0.5 * g("letterbox") * h
        col = np.where(((p0y < bar) | (p0y > h - bar))[..., None], 0.0, col)
    if display:
        col = np.clip(col, 0, 1)
    return np.concatenate([col, v[..., 3:4]], -1)

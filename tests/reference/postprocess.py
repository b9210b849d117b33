"""PostProcessPass reference: docs/conventions.md, section 4 steps 1-10, in float64."""
from __future__ import annotations

import numpy as np

from tests.reference import color, image, lut
from tests.reference.screen_space import depth_aware_upsample, is_sky


def postprocess(scene, *, ssgi=None, ssr=None, reflectivity=None, ssao=None, bloom=None, albedo=None, depth=None,
                background=1e9, ssgi_intensity=0.5,
                ssr_intensity=1.0, bloom_intensity=0.3, exposure=0.0, tonemap="Aces", white_point=4.0,
                agx_look="None", saturation=1.0, contrast=1.0, brightness=0.0, gamma=None, dither_levels=0,
                frame=0, seed=0, visualize_ssao=False, bake=None):
    h, w = scene.shape[:2]
    up = lambda a: image.bilinear_resample(a, w, h)  # noqa: E731
    c = np.asarray(scene[..., :3], dtype=np.float64)
    vis = np.ones((h, w, 1))
    # with depth: low-res ssgi/ssr/ssao upsampled depth-aware, and sky gets no screen-space lighting
    lit = np.ones((h, w, 1), bool) if depth is None else ~is_sky(depth, background)[..., None]
    low = up if depth is None else (lambda a: depth_aware_upsample(a, depth, background))  # noqa: E731
    if ssgi is not None:
        gi = low(ssgi)[..., :3] * ssgi_intensity
        if albedo is not None:
            gi = gi * up(albedo)[..., :3]
        c = c + np.where(lit, gi, 0.0)
    if ssr is not None:
        r = low(ssr)
        refl = up(reflectivity)[..., :1] if reflectivity is not None else 1.0
        a = np.where(lit, np.clip(r[..., 3:4] * ssr_intensity * refl, 0.0, 1.0), 0.0)
        c = c + (r[..., :3] - c) * a
    if ssao is not None:
        vis = np.where(lit, low(ssao)[..., :1], 1.0)
        c = c * vis
    if bloom is not None:
        c = c + up(bloom)[..., :3] * bloom_intensity
    alpha = np.asarray(scene[..., 3], dtype=np.float64)
    if visualize_ssao:
        t = np.repeat(np.clip(vis, 0, 1), 3, axis=-1)
        alpha = np.ones((h, w))
    else:
        # unassociate before the non-linear steps (alpha 0 keeps its colour); the display output is unassociated
        c = np.where(alpha[..., None] > 0, c / np.where(alpha > 0, alpha, 1.0)[..., None], c)
        c = c * 2.0**exposure
        if bake is not None:  # an OCIO view or LUT file: display code values, graded, not encoded again
            t = color.grade(lut.apply(bake, c), saturation, contrast, brightness)
        else:
            t = color.tonemap(c, tonemap, white_point, agx_look)
            t = color.grade(t, saturation, contrast, brightness)
            t = color.srgb_encode(t) if gamma is None else t ** (1.0 / gamma)
    if dither_levels:
        t = np.clip(t + image.dither_noise(w, h, frame, seed)[..., None] / dither_levels, 0.0, 1.0)
    return np.concatenate([t, alpha[..., None]], axis=-1)

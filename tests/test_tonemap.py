"""Tonemappers and colour grading of PostProcessPass vs the NumPy reference (tests/reference/color.py)."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.passes import PostProcessPass
from clfx.settings import GraphicsSettings, TonemapAlgorithm
from tests.helpers import ramp_image, run_passes
from tests.reference import color
from tests.reference.postprocess import postprocess

ALGOS = [a.value for a in TonemapAlgorithm if a is not TonemapAlgorithm.Lut]  # Lut (a file): test_color.py
# float32 kernel math vs float64 reference: rational curves agree to ~1e-6; AgX's log2/pow/HSV chain to ~1e-4.
TOL = {"AgX": 2e-4}


def _settings(algo: str, **grading) -> GraphicsSettings:
    s = GraphicsSettings()
    g = s.color_grading
    g.tonemap_algorithm = algo
    g.gamma = 1.0  # pure power 1/1: the output is the tonemapped value itself
    g.dither = False
    for k, v in grading.items():
        setattr(g, k, v)
    return s


def _run(runtime, img, s):
    """PostProcess of ``img``, whose colour is unassociated (straight): the pass takes associated colour and
    unassociates it before the tonemap, so the curve sees ``img``'s colour whatever its alpha."""
    assoc = img.copy()
    assoc[..., :3] *= img[..., 3:4]
    out, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": assoc})
    return out["output"].astype(np.float64)


@pytest.mark.parametrize("algo", ALGOS)
def test_tonemapper_matches_formula(runtime, algo):
    img = ramp_image(61, 13)
    got = _run(runtime, img, _settings(algo, agx_exact=True))  # AgX per pixel; its lattice: below
    want = np.clip(color.tonemap(img[..., :3], algo), 0.0, 1.0)  # step 8 clamps (ReinhardExtended, Hable > 1)
    np.testing.assert_allclose(got[..., :3], want, atol=TOL.get(algo, 2e-6), rtol=0)
    np.testing.assert_array_equal(got[..., 3], img[..., 3])  # alpha passes through


@pytest.mark.parametrize("algo", ALGOS)
def test_tonemapper_is_monotonic_and_bounded(runtime, algo):
    img = ramp_image(257, 7, hi=1000.0)
    got = _run(runtime, img, _settings(algo))
    assert got.min() >= 0.0 and got[..., :3].max() <= 1.0
    for row in range(7):  # grey ramp and the six saturated ramps
        luma = got[row, :, :3] @ color.LUMA
        # Blender's AgX keeps 40 % of the per-channel hue shift: far up a saturated ramp (x100 of white) a
        # secondary's luminance can sag a little as it turns to white. Every other curve is strict.
        drop = np.max(np.maximum.accumulate(luma) - luma)
        assert drop <= (1e-2 if algo == "AgX" else 1e-6), f"{algo}: luminance decreases on row {row} by {drop}"
        if algo == "AgX" and row > 0:
            # AgX drives bright primaries to white: the other channels rise, the primary's own may dip
            continue
        for ch in range(3):
            d = np.diff(got[row, :, ch])
            assert np.all(d >= -1e-6), f"{algo} decreases on row {row} channel {ch}: min step {d.min()}"
    assert got[0, -1, 0] > got[0, 1, 0]  # and it is not flat


def test_agx_looks_match_reference(runtime):
    img = ramp_image(31, 9)
    for look in ("Golden", "Punchy"):
        got = _run(runtime, img, _settings("AgX", agx_look=look, agx_exact=True))
        np.testing.assert_allclose(got[..., :3], color.tonemap(img[..., :3], "AgX", look=look), atol=2e-4)


def _srgb(x):
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.maximum(x, 0) ** (1 / 2.4) - 0.055)


@pytest.mark.parametrize("look", ["None", "Golden", "Punchy"])
def test_baked_agx_is_within_a_few_code_values_of_the_formula(runtime, look):
    """The default AgX: the formation baked on a 65^3 lattice behind a log2 shaper (clfx/agx.py), the guard rail
    and clamp exact after it. Against the formula over 2^-14 .. 2^9, greys, saturated and pure primaries: on
    average within 0.3 and at most 4 8-bit code values of the display encoding."""
    rng = np.random.default_rng(7)
    rgb = np.concatenate([2.0 ** rng.uniform(-14, 9, (3000, 3)), rng.uniform(0, 1, (1000, 3)),
                          2.0 ** rng.uniform(-8, 8, (600, 1)) * np.eye(3)[rng.integers(0, 3, 600)],
                          2.0 ** rng.uniform(-14, 9, (400, 1)) * np.ones((1, 3))]).astype(np.float32)
    img = np.concatenate([rgb, np.ones((len(rgb), 1), np.float32)], -1).reshape(50, 100, 4)
    got = _run(runtime, img, _settings("AgX", agx_look=look))[..., :3]
    want = color.tonemap(img[..., :3].astype(np.float64), "AgX", look=look)
    err = np.abs(_srgb(got) - _srgb(np.clip(want, 0, 1))).max(-1) * 255
    assert err.mean() < 0.3 and err.max() < 4.0, (err.mean(), err.max())
    exact = _run(runtime, img, _settings("AgX", agx_look=look, agx_exact=True))[..., :3]
    assert np.abs(exact - got).max() > 1e-4  # the default really is the lattice, not the formula


@pytest.mark.parametrize("look", ["None", "Punchy"])
def test_agx_matches_blender(runtime, look):
    """Blender 5.0.1's AgX view (display sRGB), as tools/agx_blender.py measured it through OpenColorIO on
    Blender's own config: greys, saturated and very bright colours within 0.01 (display-encoded)."""
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parent / "data" / "agx_blender.json").read_text())
    rgb = np.asarray(data["colours"], np.float32)
    img = np.concatenate([rgb, np.ones((len(rgb), 1), np.float32)], -1)[None]
    s = _settings("AgX", agx_look=look)
    s.color_grading.gamma = None  # the sRGB OETF, as Blender's sRGB display
    got = _run(runtime, img, s)[0, :, :3]
    want = np.asarray(data["none" if look == "None" else "punchy"])
    err = np.abs(got - want).max(axis=-1)
    # Blender evaluates through 3D LUTs (its formation and, on the look's round trip, its guard-rail LUT):
    # their interpolation is what remains - 0.0036 without a look, 0.011 on saturated cyan with Punchy
    assert err.max() < (0.005 if look == "None" else 0.012), dict(zip(map(tuple, rgb.tolist()), err.round(4)))
    if look == "None":  # the three values of Blender's AgX that users compare against
        def at(c):
            return int(np.argmin(np.abs(rgb - np.asarray(c, np.float32)).sum(-1)))
        assert abs(got[at((0.18, 0.18, 0.18)), 0] - 0.4613) < 0.002
        assert abs(got[at((1.0, 1.0, 1.0)), 0] - 0.7710) < 0.002
        np.testing.assert_allclose(got[at((0.05, 0.05, 1.0))], (0.2865, 0.4071, 0.8176), atol=0.005)


def test_reinhard_extended_maps_white_point_to_one(runtime):
    img = np.full((2, 3, 4), 4.0, dtype=np.float32)
    got = _run(runtime, img, _settings("ReinhardExtended", white_point=4.0))
    np.testing.assert_allclose(got[..., :3], 1.0, atol=1e-6)


def test_neutral_identity_region(runtime):
    """Khronos PBR Neutral is c - 0.04 where min(c) >= 0.08 and the peak stays below 0.76 after the offset."""
    rng = np.random.default_rng(3)
    rgb = rng.uniform(0.08, 0.79, size=(9, 11, 3)).astype(np.float32)
    img = np.concatenate([rgb, np.ones((9, 11, 1), np.float32)], axis=-1)
    got = _run(runtime, img, _settings("Neutral"))
    np.testing.assert_allclose(got[..., :3], rgb - 0.04, atol=1e-6)


def test_none_clamps(runtime):
    img = np.array([[[-1.0, 0.25, 3.0, 1.0], [0.5, 1.0, 1e6, 0.5]]], dtype=np.float32)
    got = _run(runtime, img, _settings("None"))
    np.testing.assert_allclose(got[..., :3], [[[0.0, 0.25, 1.0], [0.5, 1.0, 1.0]]], atol=0)


def test_grading_order_and_srgb(runtime):
    img = ramp_image(41, 11, hi=8.0)
    kw = dict(exposure=0.7, saturation=1.6, contrast=1.3, brightness=-0.05)
    s = _settings("Aces", **kw)
    s.color_grading.gamma = None  # sRGB OETF
    got = _run(runtime, img, s)
    assoc = img.copy()
    assoc[..., :3] *= img[..., 3:4]
    want = postprocess(assoc, tonemap="Aces", bloom=None, **kw)
    np.testing.assert_allclose(got, want, atol=3e-6)
    # the order is part of the spec: saturation before tonemapping gives a different image
    wrong = color.srgb_encode(color.grade(color.tonemap(
        color.grade(img[..., :3] * 2**0.7, 1.6, 1.0, 0.0) * 1.0, "Aces"), 1.0, 1.3, -0.05))
    assert np.abs(wrong - got[..., :3]).max() > 1e-2


def test_gamma_power_encoding(runtime):
    img = ramp_image(33, 8, hi=4.0)
    s = _settings("Reinhard")
    s.color_grading.gamma = 2.2
    got = _run(runtime, img, s)
    np.testing.assert_allclose(got[..., :3], color.reinhard(np.maximum(img[..., :3], 0)) ** (1 / 2.2), atol=3e-6)

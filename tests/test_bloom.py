"""BloomPass vs tests/reference/bloom_dof.py: every mip level, the upsample chain, energy and edge cases."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.graph import RenderGraph
from clfx.passes import PostProcessPass
from clfx.passes.bloom import BloomPass, bloom_levels
from clfx.settings import GraphicsSettings
from tests.helpers import ramp_image, run_passes
from tests.reference import bloom_dof as ref


def _settings(**kw):
    s = GraphicsSettings(bloom_enabled=True)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _run(runtime, img, s, dtype="float32"):
    h, w = img.shape[:2]
    levels = bloom_levels(w, h, s.bloom_mip_count)
    names = [f"bloom_mip{k}" for k in range(len(levels))] + [f"bloom_up{k}" for k in range(1, len(levels) - 1)]
    out, plan = run_passes(runtime, [BloomPass(s, dtype=dtype)], {"scene_color": img}, outputs=("bloom",),
                           capture=tuple(names))
    return out, plan, levels


def test_levels_are_clamped_to_two_pixels():
    assert bloom_levels(1920, 1080, 6) == [(960, 540), (480, 270), (240, 135), (120, 68), (60, 34), (30, 17)]
    assert bloom_levels(37, 23, 12) == [(19, 12), (10, 6), (5, 3), (3, 2)]
    assert bloom_levels(5, 5, 6) == [(3, 3), (2, 2)]
    assert bloom_levels(4, 4, 6) == [(2, 2)]
    assert bloom_levels(1, 1, 6) == [(1, 1)]


@pytest.mark.parametrize("size", [(37, 23), (64, 36), (9, 7), (3, 3), (1, 1)])
def test_every_level_matches_reference(runtime, size):
    w, h = size
    img = ramp_image(w, h, hi=20.0, seed=w)
    s = _settings(bloom_threshold=0.8, bloom_knee=0.4, bloom_filter_radius=1.5)
    out, _, levels = _run(runtime, img, s)
    want = ref.bloom(img, levels, 0.8, 0.4, 1.5)
    for name, arr in want.items():
        got = out[name]
        assert got.shape == arr.shape, name
        # bilinear taps and the 13-tap sums in float32: 1e-5 relative
        np.testing.assert_allclose(got, arr, rtol=2e-5, atol=1e-5, err_msg=name)
    if w >= 9:
        assert want["bloom_mip0"].max() > 0.1  # the threshold let something through


def test_karis_average_tames_a_firefly(runtime):
    img = np.zeros((32, 32, 4), np.float32)
    img[16, 16, :3] = 1e4
    s = _settings()
    out, _, levels = _run(runtime, img, s)
    # without the Karis weight the firefly's level-0 energy would be its share of the box (1e4 * ...)
    plain = ref.downsample13(img, *levels[0], 1.0, 0.5, karis=False)
    assert out["bloom_mip0"][..., 0].max() < 0.01 * plain[..., 0].max()


def test_intensity_zero_is_bit_identical_to_no_bloom(runtime):
    img = ramp_image(37, 23, hi=30.0)
    on = _settings(bloom_intensity=0.0)
    off = GraphicsSettings()
    a, _ = run_passes(runtime, [BloomPass(on), PostProcessPass(on, dither_bits=0)], {"scene_color": img})
    b, _ = run_passes(runtime, [PostProcessPass(off, dither_bits=0)], {"scene_color": img})
    np.testing.assert_array_equal(a["output"], b["output"])


def test_single_bright_pixel_spreads_symmetrically_and_monotonically(runtime):
    n = 65
    img = np.zeros((n, n, 4), np.float32)
    img[n // 2, n // 2, :3] = 50.0
    img[..., 3] = 1
    s = _settings(bloom_mip_count=5)
    out, _, _ = _run(runtime, img, s)
    b = out["bloom"][..., 0].astype(np.float64)
    np.testing.assert_allclose(b, b[::-1, :], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(b, b[:, ::-1], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(b, b.T, rtol=1e-5, atol=1e-9)
    c = b.shape[0] // 2
    row = b[c, c:]
    assert np.all(np.diff(row) <= 1e-9) and row[0] > 0 and row[-1] < row[0] * 0.1
    assert row[8] > 0  # it spreads well beyond the 13-tap footprint


@pytest.mark.parametrize("value", [0.0, 1e6])
@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_no_nan_or_inf_from_zero_or_huge_input(runtime, value, dtype):
    img = np.full((23, 37, 4), value, np.float32)
    out, _, _ = _run(runtime, img, _settings(), dtype=dtype)
    for k, v in out.items():
        assert np.all(np.isfinite(v)), k
    if value == 0.0:
        assert not out["bloom"].any()


def test_constant_frame_blooms_to_its_prefiltered_value(runtime):
    img = np.full((40, 60, 4), 3.0, np.float32)
    out, _, _ = _run(runtime, img, _settings())
    want = ref.prefilter(np.full(4, 3.0), 1.0, 0.5)
    np.testing.assert_allclose(out["bloom"], np.broadcast_to(want, out["bloom"].shape), rtol=1e-5)


def test_mips_are_planned_and_aliased(runtime):
    from clfx.passes import BlitPass

    g = RenderGraph()
    g.add_input("scene_color")
    s = _settings()
    g.add_pass(BloomPass(s))
    g.add_pass(BlitPass("bloom", "b2", scale=0.5))  # half-res transients that can reuse the mips' memory
    g.add_pass(BlitPass("b2", "b3", scale=0.5, name="Blit2"))
    g.add_output("b3")
    plan = g.compile(runtime, 128, 72)
    text = plan.plan_text()
    assert "internal: bloom_mip0 [64x36x4 float32]" in text and "internal: bloom_up1" in text
    assert plan.plan.transient_bytes < plan.plan.transient_bytes_unaliased  # the mips' memory is reused after BloomPass

"""PostProcessPass compositing (steps 1-5), dither and debug views vs tests/reference/postprocess.py."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.graph import RenderGraph
from clfx.passes import PostProcessPass
from clfx.settings import GraphicsSettings
from tests.helpers import ramp_image, run_passes
from tests.reference import image as ref_image
from tests.reference.postprocess import postprocess


def _lighting_inputs(w=37, h=23, seed=1):
    rng = np.random.default_rng(seed)
    hw, hh = (w + 1) // 2, (h + 1) // 2
    return {
        "scene_color": ramp_image(w, h, hi=6.0, seed=seed),
        "ssgi": rng.uniform(0, 2, (hh, hw, 4)).astype(np.float32),
        "ssr": rng.uniform(0, 3, (h, w, 4)).astype(np.float32) * np.array([1, 1, 1, 0.33], np.float32),
        "reflectivity": rng.uniform(0, 1, (h, w)).astype(np.float32),
        "ssao": rng.uniform(0.2, 1, (h, w)).astype(np.float32),
        "bloom": rng.uniform(0, 4, (hh, hw, 4)).astype(np.float32),
    }


def _settings():
    s = GraphicsSettings()
    s.ssgi_intensity, s.ssr_intensity, s.bloom_intensity = 0.7, 0.8, 0.4
    s.color_grading.exposure = -0.5
    s.color_grading.dither = False
    s.color_grading.tonemap_algorithm = "Aces"  # the reference's default curve: these tests are of the composite
    return s


def test_full_composite_matches_reference(runtime):
    inp = _lighting_inputs()
    s = _settings()
    out, plan = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], inp)
    want = postprocess(inp["scene_color"], ssgi=inp["ssgi"], ssr=inp["ssr"], reflectivity=inp["reflectivity"],
                       ssao=inp["ssao"], bloom=inp["bloom"], ssgi_intensity=0.7, ssr_intensity=0.8,
                       bloom_intensity=0.4, exposure=-0.5)
    # bilinear taps in float32 and sRGB's pow: 1e-5 absolute on display values
    np.testing.assert_allclose(out["output"], want, atol=1e-5)
    assert "bloom@0" in plan.plan_text()


def _run_and_check_against_reference(runtime, s, inp):
    """PostProcess with _settings() on ``inp`` vs the reference given the same inputs (1e-5 on display values)."""
    out, plan = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], inp)
    kw = {k: v for k, v in inp.items() if k != "scene_color"}
    want = postprocess(inp["scene_color"], ssgi_intensity=0.7, ssr_intensity=0.8, bloom_intensity=0.4,
                       exposure=-0.5, **kw)
    np.testing.assert_allclose(out["output"], want, atol=1e-5)
    return out, plan


@pytest.mark.parametrize("absent", ["ssgi", "ssr", "ssao", "bloom"])
def test_absent_inputs_are_neutral(runtime, absent):
    inp = _lighting_inputs()
    del inp[absent]
    if absent == "ssr":
        del inp["reflectivity"]
    s = _settings()
    out, plan = _run_and_check_against_reference(runtime, s, inp)
    assert f"{absent}(absent: neutral)" in plan.plan_text()


def test_zero_intensities_equal_no_inputs_bit_for_bit(runtime):
    inp = _lighting_inputs()
    s = _settings()
    s.ssgi_intensity = s.bloom_intensity = s.ssr_intensity = 0.0
    inp["ssao"][:] = 1.0
    with_inputs, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], inp)
    without, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": inp["scene_color"]})
    np.testing.assert_array_equal(with_inputs["output"], without["output"])


def test_dither_is_deterministic_bounded_and_matches_hash(runtime):
    img = np.full((29, 31, 4), 0.18, dtype=np.float32)
    img[..., 3] = 1.0  # opaque: the colour is its own unassociated value
    s = GraphicsSettings()
    s.noise_seed = 7
    s.color_grading.tonemap_algorithm = "None"
    s.color_grading.gamma = 1.0
    a, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=8)], {"scene_color": img}, frame=12)
    b, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=8)], {"scene_color": img}, frame=12)
    c, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=8)], {"scene_color": img}, frame=13)
    np.testing.assert_array_equal(a["output"], b["output"])
    assert not np.array_equal(a["output"], c["output"])
    noise = (a["output"][..., 0].astype(np.float64) - 0.18) * 255.0
    assert np.abs(noise).max() <= 0.5 + 1e-4
    np.testing.assert_allclose(noise, ref_image.dither_noise(31, 29, 12, 7), atol=2e-4)
    # no dither for 16-bit or float outputs, or when the setting is off
    d, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=16)], {"scene_color": img}, frame=12)
    np.testing.assert_allclose(d["output"][..., :3], 0.18, atol=1e-7)


def test_ssao_visualization_outputs_ao(runtime):
    inp = _lighting_inputs()
    s = _settings()
    s.ssao_visualization = True
    out, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)],
                        {"scene_color": inp["scene_color"], "ssao": inp["ssao"]})
    np.testing.assert_allclose(out["output"][..., 0], inp["ssao"], atol=1e-6)
    np.testing.assert_array_equal(out["output"][..., 3], 1.0)


def test_half_storage_scene_color_within_half_precision(runtime):
    img = ramp_image(37, 23, hi=6.0)
    s = _settings()
    full, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": img})
    half, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": img},
                         dtypes={"scene_color": "float16"})
    want = postprocess(img.astype(np.float16).astype(np.float32), exposure=-0.5, bloom_intensity=0.4)
    np.testing.assert_allclose(half["output"], want, atol=1e-5)
    # half storage moves the input by <= 2^-11 relative: the display value by well under one 8-bit step
    assert np.abs(half["output"] - full["output"]).max() < 1.0 / 255


def test_scene_color_size_mismatch_is_an_error(runtime):
    from clfx.errors import GraphError
    from clfx.buffers import ImageDesc

    g = RenderGraph()
    g.add_input("scene_color", size=(10, 10))
    g.add_pass(PostProcessPass(GraphicsSettings()))
    g.add_output("output")
    with pytest.raises(GraphError, match=r"PostProcessPass reads 'scene_color' at 10x10 but needs 20x10"):
        g.compile(runtime, 20, 10, inputs={"scene_color": ImageDesc(10, 10)})


def test_depth_aware_upsample_albedo_and_sky(runtime):
    """With depth: half-res ssao/ssgi are upsampled depth-aware, ssgi is multiplied by albedo, and sky pixels
    get no SSGI, SSR or AO (reference: tests/reference/screen_space.depth_aware_upsample)."""
    w, h = 37, 23
    inp = _lighting_inputs(w, h, seed=3)
    rng = np.random.default_rng(3)
    depth = np.where(np.arange(w)[None, :] < 17, 2.0, 9.0) + rng.uniform(0, 0.05, (h, w))
    depth[:4] = np.inf  # sky rows
    depth[4:6, :5] = 1e10  # Blender's sky value, over background_depth
    inp["depth"] = depth.astype(np.float32)
    inp["ssao"] = rng.uniform(0.2, 1, ((h + 1) // 2, (w + 1) // 2)).astype(np.float32)
    inp["albedo"] = rng.uniform(0, 1, (h, w, 4)).astype(np.float32)
    s = _settings()
    out, plan = _run_and_check_against_reference(runtime, s, inp)
    # sky pixels equal a run without any screen-space input
    plain = {k: inp[k] for k in ("scene_color", "bloom")}
    base, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], plain)
    np.testing.assert_allclose(out["output"][:4], base["output"][:4], atol=1e-6)
    assert "depth@0" in plan.plan_text()


def test_depth_aware_upsample_keeps_ao_edges(runtime):
    """Half-res AO of 0.25 on a near surface and 1 on a far one: full-res pixels next to the depth edge take
    their own side's value, where a plain bilinear upsample would blend the two."""
    w, h = 36, 20
    depth = np.where(np.arange(w)[None, :] < 17, 2.0, 9.0).repeat(h, 0).astype(np.float32)
    low_x = (np.arange(w // 2) + 0.5) * 2  # full-res x each low-res pixel stands for
    ao = np.where(low_x[None, :] < 17, 0.25, 1.0).repeat(h // 2, 0).astype(np.float32)
    scene = np.full((h, w, 4), 0.5, np.float32)
    scene[..., 3] = 1.0
    s = GraphicsSettings()
    s.color_grading.tonemap_algorithm = "None"
    s.color_grading.gamma = 1.0
    s.color_grading.dither = False
    out, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": scene, "depth": depth,
                                                                       "ssao": ao})
    got = out["output"][..., 0] / 0.5
    np.testing.assert_allclose(got[:, :17], 0.25, atol=1e-5)
    np.testing.assert_allclose(got[:, 17:], 1.0, atol=1e-5)
    blurred, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": scene, "ssao": ao})
    assert np.abs(blurred["output"][:, 16, 0] / 0.5 - 0.25).max() > 0.1  # without depth: the edge blends


def test_display_colour_is_unassociated_whatever_the_alpha(runtime):
    """The tonemap sees the colour itself: one straight colour, premultiplied by alphas from 1 down to 0.05,
    gives one display colour (to float rounding); alpha 0 keeps its (associated) colour; alpha passes through."""
    straight = np.array([0.9, 0.35, 2.5], np.float32)
    alphas = np.array([1.0, 0.75, 0.5, 0.2, 0.05, 0.0], np.float32)
    img = np.zeros((1, alphas.size, 4), np.float32)
    img[0, :, :3] = straight * alphas[:, None]
    img[0, -1, :3] = straight  # alpha 0: nothing to divide by; the colour is taken as it is
    img[0, :, 3] = alphas
    s = GraphicsSettings()
    s.color_grading.dither = False
    s.color_grading.agx_exact = True  # the default AgX, from its formula: the reference's to 1e-5
    out, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0)], {"scene_color": img})
    got = out["output"][0]
    np.testing.assert_allclose(got[:, :3], np.broadcast_to(got[0, :3], got[:, :3].shape), atol=2e-6)
    np.testing.assert_array_equal(got[:, 3], alphas)
    np.testing.assert_allclose(got, postprocess(img, tonemap="AgX")[0], atol=1e-5)
    lin, _ = run_passes(runtime, [PostProcessPass(s, dither_bits=0, linear=True)], {"scene_color": img})
    np.testing.assert_allclose(lin["output"], img * np.array([2.0**s.color_grading.exposure] * 3 + [1.0], np.float32),
                               rtol=1e-6)  # scene-linear output stays associated

"""EffectsPass vs tests/reference/effects.py, custom effects and OutlinePass."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clfx.errors import KernelBuildError, SettingsError
from clfx.passes.effects import CustomEffect, CustomEffectPass, EffectsPass
from clfx.passes.outline import OutlinePass
from clfx.settings import BUILTIN_EFFECTS, Effects, GraphicsSettings
from tests.helpers import ramp_image, run_passes
from tests.reference import effects as ref
from tests.reference.bloom_dof import LUMA

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "effects"

#: one "on" value per built-in effect (and its companions)
ON = {
    "screen_shake": {"screen_shake": 3.0},
    "mirror_mode": {"mirror_mode": "Both"},
    "kaleidoscope_segments": {"kaleidoscope_segments": 5},
    "pixelate": {"pixelate": 4},
    "wave_distortion": {"wave_distortion": 2.5},
    "heat_distortion": {"heat_distortion": 1.5},
    "vhs_distortion": {"vhs_distortion": 0.7},
    "glitch_intensity": {"glitch_intensity": 0.6},
    "chromatic_aberration": {"chromatic_aberration": 3.0},
    "radial_blur": {"radial_blur": 0.3},
    "sharpen": {"sharpen": 0.8},
    "hue_rotation": {"hue_rotation": 1.2},
    "saturation": {"saturation": 0.7},
    "color_grade_mode": {"color_grade_mode": "Sepia", "color_grade_strength": 0.8},
    "invert": {"invert": 0.6},
    "color_posterize": {"color_posterize": 5},
    "crt_scanlines": {"crt_scanlines": 0.4},
    "vignette_intensity": {"vignette_intensity": 0.8, "vignette_radius": 0.6, "vignette_smoothness": 0.4},
    "film_grain": {"film_grain": 0.3},
    "letterbox": {"letterbox": 0.3},
}


def _display_image(w=37, h=23, seed=0):
    return np.clip(ramp_image(w, h, hi=1.0, seed=seed), 0, 1)


def _settings(values, **kw):
    s = GraphicsSettings(**kw)
    for k, v in values.items():
        setattr(s.effects, k, v)
    return s


def _run(runtime, img, s, frame=5, image="output", extra=()):
    passes = [EffectsPass(s, image=image), *extra]
    out, plan = run_passes(runtime, passes, {image: img}, outputs=(image,), frame=frame)
    return out[image], plan


def test_every_builtin_has_a_test_value():
    assert set(ON) == set(BUILTIN_EFFECTS)


@pytest.mark.parametrize("effect", list(ON))
def test_each_effect_alone_matches_reference(runtime, effect):
    img = _display_image()
    s = _settings(ON[effect], noise_seed=3)
    got, _ = _run(runtime, img, s)
    want = ref.effects(img, ON[effect], frame=5, seed=3)
    diff = np.abs(got.astype(np.float64) - want).max(axis=-1)
    # bilinear taps and sin/cos in float32: 1e-4; a coordinate that lands exactly on a floor() boundary
    # (pixelate, kaleidoscope, glitch bands) may pick the neighbour: at most 1 % of pixels
    assert np.mean(diff > 1e-4) <= 0.01, (effect, np.mean(diff > 1e-4), diff.max())
    assert not np.allclose(got, img, atol=1e-3)  # the effect did something


def test_all_effects_at_once_match_reference_and_order(runtime):
    img = _display_image(41, 29, seed=1)
    values = {}
    for v in ON.values():
        values.update(v)
    values["mirror_mode"] = "None"
    values["kaleidoscope_segments"] = 0
    s = _settings(values, noise_seed=9)
    got, _ = _run(runtime, img, s, frame=17)
    want = ref.effects(img, values, frame=17, seed=9)
    diff = np.abs(got.astype(np.float64) - want).max(axis=-1)
    assert np.mean(diff > 1e-4) <= 0.02


def test_all_off_is_culled_and_the_kernel_is_an_exact_identity(runtime):
    s = GraphicsSettings()
    assert not EffectsPass(s).enabled and not s.effects.any_builtin

    class Forced(EffectsPass):
        enabled = True

    img = _display_image()
    out, _ = run_passes(runtime, [Forced(s)], {"output": img}, outputs=("output",))
    np.testing.assert_array_equal(out["output"], img)


def test_grain_is_deterministic_per_frame(runtime):
    img = _display_image()
    s = _settings({"film_grain": 0.2})
    a, _ = _run(runtime, img, s, frame=3)
    b, _ = _run(runtime, img, s, frame=3)
    c, _ = _run(runtime, img, s, frame=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_display_results_stay_in_unit_range_and_hdr_is_not_clamped(runtime):
    img = _display_image()
    values = {k: v for on in ON.values() for k, v in on.items()}
    values.update(sharpen=5.0, saturation=3.0, film_grain=1.0)
    got, _ = _run(runtime, img, _settings(values))
    assert got[..., :3].min() >= 0.0 and got[..., :3].max() <= 1.0
    hdr = _settings({"sharpen": 2.0, "saturation": 2.0}, )
    hdr.effects.placement = "hdr"
    out, _ = _run(runtime, img * 4, hdr, image="scene_color")
    assert out[..., :3].max() > 1.5 or out[..., :3].min() < 0  # HDR values are left as computed


def test_looks_turn_effects_on():
    for name in Effects.LOOKS:
        assert Effects().look(name).any_builtin
    with pytest.raises(SettingsError, match="unknown effects look"):
        Effects().look("sparkle")


# ---------------------------------------------------------------------------------------------- custom
def test_example_effects_build_and_their_parameters_reach_the_kernel(runtime):
    img = _display_image()
    fx = CustomEffect(EXAMPLES / "duotone.cl", params={"shadows": [0, 0, 0, 1], "highlights": [1, 0.5, 0.25, 1],
                                                       "amount": 0.75})
    s = GraphicsSettings()
    out, _ = run_passes(runtime, [CustomEffectPass(fx, s)], {"output": img}, outputs=("output",))
    l = np.clip(img[..., :3] @ LUMA, 0, 1)[..., None]
    tone = l * np.array([1, 0.5, 0.25])
    want = img[..., :3] + (tone - img[..., :3]) * 0.75
    np.testing.assert_allclose(out["output"][..., :3], want, atol=1e-5)
    sw = CustomEffect(EXAMPLES / "swirl.cl", params={"strength": 3.0})
    out2, _ = run_passes(runtime, [CustomEffectPass(sw, s)], {"output": img}, outputs=("output",))
    assert not np.allclose(out2["output"], img, atol=1e-3)
    np.testing.assert_array_equal(out2["output"][0, 0], img[0, 0])  # outside the radius: unchanged


def test_custom_effects_chain_after_the_builtins(runtime):
    img = _display_image()
    s = _settings({"invert": 1.0})
    a = CustomEffect(source="float4 half_(const clfx_fx* fx, float4 c) { return (float4)(c.xyz * 0.5f, c.w); }",
                     name="half_")
    b = CustomEffect(source="// param: add float 0.25 [0, 1]\n"
                            "float4 lift(const clfx_fx* fx, float4 c, float add) { return c + (float4)(add, add, add, 0); }",
                     name="lift", params={"add": 0.1})
    out, plan = run_passes(runtime, [EffectsPass(s), CustomEffectPass(a, s, name="A"), CustomEffectPass(b, s, name="B")],
                           {"output": img}, outputs=("output",))
    np.testing.assert_allclose(out["output"][..., :3], np.clip((1 - img[..., :3]) * 0.5 + 0.1, 0, 1), atol=1e-6)
    assert "output@3" in plan.plan_text()


def test_bad_parameters_are_clear_errors():
    path = EXAMPLES / "duotone.cl"
    with pytest.raises(SettingsError, match="no parameter 'amout' \\(did you mean 'amount'\\?\\)"):
        CustomEffect(path, params={"amout": 0.5})
    with pytest.raises(SettingsError, match=r"steps \(int\) must be a whole number"):
        CustomEffect(path, params={"steps": 2.5})
    with pytest.raises(SettingsError, match=r"shadows \(float4\) needs 4 number"):
        CustomEffect(path, params={"shadows": [1, 2]})
    with pytest.raises(SettingsError, match="outside its range"):
        CustomEffect(path, params={"amount": 3})
    with pytest.raises(SettingsError, match="cannot read the parameter declaration"):
        CustomEffect(source="// param: x double 1\nfloat4 e(const clfx_fx* fx, float4 c) { return c; }", name="e")
    with pytest.raises(SettingsError, match="no function nope"):
        CustomEffect(source="float4 e(const clfx_fx* fx, float4 c) { return c; }", name="nope")


def test_syntax_error_names_the_users_file_and_line(runtime, tmp_path):
    bad = tmp_path / "broken_fx.cl"
    bad.write_text("// clfx-effect: broken\n\nfloat4 broken(const clfx_fx* fx, float4 c)\n{\n    return c +* 2;\n}\n")
    fx = CustomEffect(bad)
    with pytest.raises(KernelBuildError) as info:
        run_passes(runtime, [CustomEffectPass(fx, GraphicsSettings())], {"output": _display_image()},
                   outputs=("output",))
    assert f"{bad}:5:" in str(info.value)


def test_a_compiler_that_ignores_line_directives_still_names_the_users_file_and_line(tmp_path):
    """NVIDIA's OpenCL compiler (CUDA 13.0, H100) reports ``<kernel>:LINE:COL:`` in the text's own lines and
    ignores ``#line``: the log is rewritten to the user's file and line, as PoCL and Intel's compilers give it."""
    from clfx.device.errors import readable_log

    bad = tmp_path / "broken_fx.cl"
    bad.write_text("// clfx-effect: broken\n\nfloat4 broken(const clfx_fx* fx, float4 c)\n{\n    return c +* 2;\n}\n")
    source = f'#line 1 "{CustomEffect(bad).filename}"\n' + CustomEffect(bad).kernel_source()
    physical = next(k for k, line in enumerate(source.splitlines(), 1) if "c +* 2" in line)
    assert physical != 5  # the wrapper's lines come first: the compiler's number is not the user's
    log = (f"Build on <pyopencl.Device 'NVIDIA H100 80GB HBM3'>:\n\n<kernel>:{physical}:15: error: indirection "
           "requires pointer operand ('int' invalid)\n    return c +* 2;\n")
    text = readable_log(log, source, "fx")
    assert f"{bad}:5:15: error: indirection" in text and "<kernel>:" not in text
    wrapper = next(k for k, line in enumerate(source.splitlines(), 1) if "__kernel void clfx_custom_effect" in line)
    assert f"<clfx wrapper of {bad}>:1:1:" in readable_log(f"<kernel>:{wrapper}:1: error: x", source, "fx")
    assert readable_log("<kernel>:3:1: error", None, "fx") == "<kernel>:3:1: error"  # no source: as given


# --------------------------------------------------------------------------------------------- outline
def test_one_pixel_object_gets_a_ring_of_the_outline_width(runtime):
    w, h, r = 31, 25, 3
    img = np.zeros((h, w, 4), np.float32)
    img[..., 3] = 1
    mask = np.zeros((h, w), np.float32)
    mask[12, 15] = 1
    s = GraphicsSettings(outline_enabled=True, outline_width=r)
    s.outline_color = (1.0, 0.5, 0.0, 1.0)
    out, _ = run_passes(runtime, [OutlinePass(s)], {"output": img, "selection_mask": mask}, outputs=("output",))
    yy, xx = np.mgrid[0:h, 0:w]
    d2 = (xx - 15) ** 2 + (yy - 12) ** 2
    ring = (d2 > 0) & (d2 <= r * r)
    np.testing.assert_array_equal(out["output"][ring][:, :3], np.tile([1.0, 0.5, 0.0], (ring.sum(), 1)))
    np.testing.assert_array_equal(out["output"][~ring], img[~ring])


def test_outline_from_an_id_channel_with_alpha_blend(runtime):
    w, h = 30, 20
    img = np.full((h, w, 4), 0.5, np.float32)
    ids = np.zeros((h, w), np.float32)
    ids[5:9, 5:9] = 12
    ids[5:9, 20:24] = 40
    ids[12:16, 12:16] = 7  # not selected
    s = GraphicsSettings(outline_enabled=True, outline_width=1, outline_select=(12, 40))
    s.outline_color = (1.0, 0.0, 0.0, 0.5)
    out, _ = run_passes(runtime, [OutlinePass(s)], {"output": img, "object_id": ids}, outputs=("output",))
    o = out["output"]
    np.testing.assert_allclose(o[4, 6, :3], [0.75, 0.25, 0.25])  # mix(0.5, red, 0.5) above object 12
    np.testing.assert_allclose(o[6, 19, :3], [0.75, 0.25, 0.25])  # left of object 40
    np.testing.assert_array_equal(o[11, 13], img[11, 13])  # around object 7: nothing
    np.testing.assert_array_equal(o[6, 6], img[6, 6])  # inside a selected object: nothing
    with pytest.raises(SettingsError, match="whole-number ids"):
        GraphicsSettings(outline_select="a,b")


# ------------------------------------------------------------------------------------------- chain, CLI
def _clfx(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "clfx.cli", *args], capture_output=True, text=True)


def test_cli_effects_looks_custom_and_outline(tmp_path):
    out = tmp_path / "a.png"
    r = _clfx("demo", "-o", str(out), "--size", "48x27", "--look", "retro", "--outline", "--select", "10",
              "--effect", str(EXAMPLES / "swirl.cl"), "--effect-param", "strength=2.5")
    assert r.returncode == 0, r.stderr
    assert out.exists()
    r = _clfx("demo", "-o", str(tmp_path / "b.png"), "--size", "48x27", "--effect", str(EXAMPLES / "swirl.cl"),
              "--effect-param", "strenght=2")
    assert r.returncode == 2 and "did you mean 'strength'" in r.stderr
    r = _clfx("demo", "-o", str(tmp_path / "c.png"), "--size", "48x27", "--effect", str(EXAMPLES / "swirl.cl"),
              "--effect", str(EXAMPLES / "duotone.cl"), "--effect-param", "amount=0.5")
    assert r.returncode == 2 and "EFFECT.NAME=VALUE" in r.stderr
    r = _clfx("graph", "--size", "48x27", "--effect", str(EXAMPLES / "swirl.cl"), "--effect", str(EXAMPLES / "duotone.cl"),
              "--effect-param", "duotone.amount=0.5", "--vignette-intensity", "0.3")
    assert r.returncode == 0, r.stderr
    assert r.stdout.index("EffectsPass") < r.stdout.index("CustomEffect0:swirl") < r.stdout.index("CustomEffect1:duotone")


def test_custom_effects_round_trip_through_toml(tmp_path):
    s = GraphicsSettings()
    s.effects.custom = [{"path": str(EXAMPLES / "swirl.cl"), "params": {"strength": 0.7}}]
    s.effects.vignette_intensity = 0.2
    again = GraphicsSettings.from_toml(s.to_toml())
    assert again.effects.custom == s.effects.custom and again.effects.vignette_intensity == 0.2
    with pytest.raises(SettingsError, match="needs a path"):
        s.effects.custom = [{"params": {}}]


def test_hdr_placement_runs_before_postprocess(runtime):
    from clfx.pipeline import FrameProcessor

    s = GraphicsSettings()
    s.effects.placement = "hdr"
    s.effects.chromatic_aberration = 2.0
    text = FrameProcessor(runtime, s).compiled(48, 27, None).plan_text()
    assert text.index("EffectsPass") < text.index("PostProcessPass")
    s.effects.placement = "display"
    text = FrameProcessor(runtime, s).compiled(48, 27, None).plan_text()
    assert text.index("PostProcessPass") < text.index("EffectsPass")


def test_dither_comes_after_display_effects(runtime):
    """With effects on the display image, PostProcess does not dither and DitherPass adds the same noise last."""
    from clfx.pipeline import FrameProcessor
    from tests.reference import image as ref_image

    s = GraphicsSettings()
    s.effects.vignette_intensity = 0.7
    s.noise_seed = 4
    dithered = FrameProcessor(runtime, s, dither_bits=8)
    plain = FrameProcessor(runtime, s, dither_bits=0)
    text = dithered.compiled(37, 23, None).plan_text()
    assert text.index("EffectsPass") < text.index("DitherPass")
    a = dithered.demo(37, 23, frame=6).image.astype(np.float64)
    b = plain.demo(37, 23, frame=6).image.astype(np.float64)
    noise = ref_image.dither_noise(37, 23, 6, 4)
    inside = (b[..., :3] > 1 / 255) & (b[..., :3] < 1 - 1 / 255)  # away from the clamp
    np.testing.assert_allclose(((a - b)[..., :3] * 255)[inside], np.repeat(noise[..., None], 3, -1)[inside], atol=2e-4)

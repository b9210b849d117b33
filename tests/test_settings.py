"""GraphicsSettings: spec defaults, validation, presets, TOML round trip."""
from __future__ import annotations

import pytest

from clfx.errors import SettingsError
from clfx.settings import (DepthOfField, DofQuality, GraphicsSettings, TonemapAlgorithm,
                           set_quality_low, set_quality_medium)


def test_defaults_follow_the_spec():
    s = GraphicsSettings()
    assert (s.bloom_enabled, s.bloom_intensity, s.bloom_threshold, s.bloom_knee, s.bloom_mip_count) == (False, 0.3, 1.0, 0.5, 6)
    assert (s.ssao_radius, s.ssao_intensity, s.ssao_bias, s.ssao_sample_count, s.ssao_blur_radius) == (1.0, 1.0, 0.025, 32, 4)
    # ssao_radius: the original design's 0.5 m; 1 m is the AO distance renders are scored with (docs/passes.md)
    # SSGI's defaults are the ones scored against the one-bounce reference (README, Image quality), not the
    # original design's (2.0, 0.5, 16, 8, 0.3), which found a fifth of the indirect light
    assert (s.ssgi_radius, s.ssgi_intensity, s.ssgi_max_steps, s.ssgi_ray_count, s.ssgi_thickness) == (8.0, 1.0, 32, 8, 1.0)
    assert (s.ssr_max_steps, s.ssr_thickness, s.ssr_max_distance, s.ssr_stride) == (64, 0.15, 50.0, 1.0)
    # ssr_fade_start: the original design's 0.7 faded reflections a fifth of the half-screen before the edge; 0.8
    # covers more of what the reference sees on screen, with no more false hits (docs/quality.md)
    assert (s.ssr_fade_start, s.ssr_fade_end, s.ssr_intensity) == (0.8, 1.0, 1.0)
    d = s.depth_of_field
    assert (d.enabled, d.focus_distance, d.focus_range, d.max_blur_radius, d.quality) == (False, 10.0, 5.0, 10.0, DofQuality.Medium)
    g = s.color_grading
    assert (g.tonemap_algorithm, g.exposure, g.saturation, g.contrast, g.brightness, g.gamma, g.white_point, g.dither) == (
        TonemapAlgorithm.AgX, 0.0, 1.0, 1.0, 0.0, None, 4.0, True)  # AgX: the original design said Aces
    assert not g.agx_exact  # AgX through its baked lattice
    assert s.outline_color == (1.0, 0.45, 0.0, 1.0) and s.outline_width == 2 and s.background_depth == 1e9
    # the original design said Low 16, High 64 taps; the fixed-cost gather takes 48 at half resolution at High and
    # gathers nearly-in-focus pixels at full resolution with 8 (Low) or 24 more (docs/passes.md)
    assert DofQuality.Low.taps == 16 and DofQuality.High.taps == 48
    assert (DofQuality.Low.small_taps, DofQuality.Medium.small_taps, DofQuality.High.small_taps) == (8, 24, 24)


def test_seed_example_works():
    s = GraphicsSettings()
    s.bloom_enabled = True
    s.bloom_intensity = 0.3
    s.ssao_radius = 0.5
    s.color_grading.tonemap_algorithm = TonemapAlgorithm.Aces
    s.depth_of_field.focus_distance = 10.0
    assert s.to_dict()["color_grading"]["tonemap_algorithm"] == "Aces"


@pytest.mark.parametrize("field,value,match", [
    ("ssao_radius", -1.0, r"ssao_radius = -1.0 is outside its range"),
    ("ssao_sample_count", 65, "outside its range"),
    ("ssao_sample_count", 4.5, "whole number"),
    ("bloom_enabled", 1, "true or false"),
    ("bloom_intensity", "a lot", "must be a number"),
    ("bloom_intensity", float("nan"), "finite"),
    ("outline_color", (1, 2, 3), "4 numbers"),
])
def test_validation_errors(field, value, match):
    s = GraphicsSettings()
    with pytest.raises(SettingsError, match=match):
        setattr(s, field, value)


def test_unknown_names_and_enums():
    s = GraphicsSettings()
    with pytest.raises(SettingsError, match=r"no setting 'ssao_radus' \(did you mean 'ssao_radius'\?\)"):
        s.ssao_radus = 1.0
    s.color_grading.tonemap_algorithm = "agx"
    assert s.color_grading.tonemap_algorithm is TonemapAlgorithm.AgX
    s.color_grading.tonemap_algorithm = "None"
    assert s.color_grading.tonemap_algorithm is TonemapAlgorithm.NONE
    with pytest.raises(SettingsError, match="must be one of"):
        s.color_grading.tonemap_algorithm = "filmic"
    with pytest.raises(SettingsError, match="must not exceed"):
        GraphicsSettings(ssr_fade_start=0.9, ssr_fade_end=0.5)


def test_quality_presets():
    s = set_quality_low(GraphicsSettings(ssao_enabled=True, bloom_enabled=True))
    assert not s.ssao_enabled and not s.bloom_enabled and s.depth_of_field.quality is DofQuality.Low
    s = set_quality_medium(GraphicsSettings())
    assert s.ssao_enabled and s.bloom_enabled and s.ssao_sample_count == 16
    s = GraphicsSettings().set_quality_high()
    assert s.ssao_enabled and s.bloom_enabled and s.ssao_sample_count == 32
    assert GraphicsSettings.preset("HIGH").depth_of_field.quality is DofQuality.High
    # screen-space sample and step counts scale with the preset
    counts = [(p.ssao_sample_count, p.ssgi_ray_count, p.ssgi_max_steps, p.ssr_max_steps)
              for p in (GraphicsSettings.preset(q) for q in ("low", "medium", "high"))]
    assert counts[0] < counts[1] < counts[2] and all(a < b for a, b in zip(counts[0], counts[2]))
    assert counts[2] == (32, 8, 32, 64)
    with pytest.raises(SettingsError, match="unknown quality preset"):
        GraphicsSettings.preset("ultra")
    for name in DepthOfField.PRESETS:
        assert getattr(DepthOfField, name)().enabled


def test_toml_round_trip(tmp_path):
    s = GraphicsSettings()
    s.bloom_enabled = True
    s.ssao_sample_count = 48
    s.color_grading.tonemap_algorithm = "AgX"
    s.color_grading.gamma = 2.4
    s.depth_of_field = DepthOfField.cinematic()
    s.outline_color = (0.1, 0.2, 0.3, 1.0)
    path = tmp_path / "clfx.toml"
    s.save(path)
    back = GraphicsSettings.load(path)
    assert back == s and back.to_toml() == s.to_toml()
    assert "[graphics.color_grading]" in path.read_text()


def test_toml_errors(tmp_path):
    with pytest.raises(SettingsError, match=r"cfg.toml: GraphicsSettings has no setting 'bloom_intensty'"):
        GraphicsSettings.from_toml("[graphics]\nbloom_intensty = 1\n", "cfg.toml")
    with pytest.raises(SettingsError, match="not valid TOML"):
        GraphicsSettings.from_toml("[graphics\n")
    with pytest.raises(SettingsError, match="outside its range"):
        GraphicsSettings.from_toml("[graphics.color_grading]\nexposure = 99\n")
    with pytest.raises(SettingsError, match="settings file .*missing.toml: no such file"):
        GraphicsSettings.load(tmp_path / "missing.toml")


def test_set_path():
    s = GraphicsSettings()
    s.set_path("color_grading.exposure", 1.5)
    s.set_path("depth_of_field.quality", "high")
    assert s.color_grading.exposure == 1.5 and s.depth_of_field.quality is DofQuality.High
    with pytest.raises(SettingsError, match="not a settings group"):
        s.set_path("bloom_intensity.x", 1)

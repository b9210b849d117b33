"""DepthOfFieldPass vs tests/reference/bloom_dof.py: CoC in every mode, the gather, and the invariants."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.passes.dof import DepthOfFieldPass
from clfx.settings import DepthOfField, DofQuality, GraphicsSettings
from tests.helpers import ramp_image, run_passes
from tests.reference import bloom_dof as ref


def _settings(**kw):
    s = GraphicsSettings()
    s.depth_of_field = DepthOfField(enabled=True, **kw)
    return s


def _layers(w=37, h=23, seed=0):
    """Random colour over a depth field of three layers (near 2, focus 10, far 40) plus sky."""
    rng = np.random.default_rng(seed)
    img = ramp_image(w, h, hi=4.0, seed=seed)
    depth = np.full((h, w), 10.0, np.float32)
    depth[:, : w // 3] = 2.0
    depth[:, 2 * w // 3:] = 40.0
    depth[:3] = np.inf
    depth += rng.uniform(0, 0.5, (h, w)).astype(np.float32)
    return img, depth


def _dof(runtime, img, depth, s, camera=None):
    inputs = {"scene_color": img} if depth is None else {"scene_color": img, "depth": depth}
    out, plan = run_passes(runtime, [DepthOfFieldPass(s, camera)], inputs, outputs=("scene_color", "coc"))
    return out, plan


def test_coc_depth_mode_matches_formula(runtime):
    img, depth = _layers()
    s = _settings(focus_distance=10.0, focus_range=4.0, max_blur_radius=7.0)
    out, _ = _dof(runtime, img, depth, s)
    np.testing.assert_allclose(out["coc"], ref.coc_depth(depth, 10.0, 4.0, 7.0), atol=1e-5)
    assert out["coc"].min() < 0 < out["coc"].max()  # near negative, far positive


def test_coc_physical_mode_matches_thin_lens_and_prefers_the_camera(runtime):
    img, depth = _layers()
    s = _settings(physical=True, focus_distance=5.0, f_stop=2.0, focal_length=85.0, sensor_height=24.0,
                  max_blur_radius=30.0)
    out, _ = _dof(runtime, img, depth, s)
    want = ref.coc_physical(depth, 5.0, 2.0, 85.0, 24.0, 23, 30.0)
    np.testing.assert_allclose(out["coc"], want, rtol=1e-5, atol=1e-5)
    cam = Camera(37, 23, 30, 30, 18.5, 11.5, focal_length_mm=50.0, sensor_height_mm=36.0, f_stop=8.0)
    out2, _ = _dof(runtime, img, depth, s, camera=cam)
    np.testing.assert_allclose(out2["coc"], ref.coc_physical(depth, 5.0, 8.0, 50.0, 36.0, 23, 30.0), rtol=1e-5,
                               atol=1e-5)


def test_coc_tilt_shift_needs_no_depth(runtime):
    img, _ = _layers()
    s = _settings(tilt_shift_enabled=True, tilt_shift_angle=0.3, tilt_shift_center=0.2, tilt_shift_blur_amount=1.5,
                  max_blur_radius=6.0)
    out, _ = _dof(runtime, img, None, s)
    np.testing.assert_allclose(out["coc"], ref.coc_tilt_shift(37, 23, 0.3, 0.2, 1.5, 6.0), atol=1e-5)


@pytest.mark.parametrize("quality", list(DofQuality))
def test_gather_matches_reference(runtime, quality):
    img, depth = _layers(41, 29, seed=2)
    s = _settings(focus_distance=10.0, focus_range=3.0, max_blur_radius=6.0, bokeh_threshold=1.5,
                  bokeh_intensity=2.0, quality=quality)
    s.noise_seed = 5
    out, _ = _dof(runtime, img, depth, s)
    want = ref.dof(img, out["coc"], quality.taps, 6.0, 1.5, 2.0, seed=5, n_small=quality.small_taps)
    diff = np.abs(out["scene_color"].astype(np.float64) - want).max(axis=-1)
    # taps land on the nearest pixel: a float32 offset exactly on a pixel edge may round the other way, and a
    # half-resolution texel that differs so reaches the 12 full-resolution pixels that read it (bilinear)
    assert np.mean(diff > 1e-4) < 0.03, np.mean(diff > 1e-4)
    assert diff.max() < 2e-3 * np.abs(want).max(), diff.max()
    np.testing.assert_array_equal(out["scene_color"][..., 3], img[..., 3])  # alpha passes through


def test_frame_at_the_focus_distance_is_unchanged(runtime):
    img = ramp_image(37, 23, hi=8.0)
    depth = np.full((23, 37), 10.0, np.float32)
    out, _ = _dof(runtime, img, depth, _settings(focus_distance=10.0, max_blur_radius=12.0))
    np.testing.assert_array_equal(out["scene_color"], img)


def test_constant_colour_stays_constant_under_any_blur(runtime):
    _, depth = _layers(45, 31, seed=3)
    img = np.empty((31, 45, 4), np.float32)
    img[...] = (0.3, 2.5, 0.7, 1.0)
    out, _ = _dof(runtime, img, depth, _settings(focus_distance=3.0, focus_range=0.5, max_blur_radius=9.0,
                                                  bokeh_intensity=3.0, bokeh_threshold=0.1))
    np.testing.assert_allclose(out["scene_color"], img, rtol=2e-6)


def _edge_scene(w=48, h=24, near_blurred=False):
    """Left half: a foreground at z = 2, right half a background at z = 50; colours A and B."""
    img = np.zeros((h, w, 4), np.float32)
    img[:, : w // 2] = (1.0, 0.2, 0.1, 1.0)
    img[:, w // 2:] = (0.1, 0.3, 1.0, 1.0)
    depth = np.full((h, w), 50.0, np.float32)
    depth[:, : w // 2] = 2.0
    return img, depth


def test_sharp_foreground_keeps_its_edge_over_a_blurred_background(runtime):
    img, depth = _edge_scene()
    s = _settings(focus_distance=2.0, focus_range=1.0, max_blur_radius=10.0, quality=DofQuality.High)
    out, _ = _dof(runtime, img, depth, s)
    res = out["scene_color"]
    # the foreground is in focus: exactly unchanged, no background colour creeps in
    np.testing.assert_array_equal(res[:, :24], img[:, :24])
    # the background is blurred, but only with itself: no foreground colour bleeds into it (1e-6)
    np.testing.assert_allclose(res[:, 24:], img[:, 24:], atol=1e-6)


def test_blurred_foreground_spreads_over_a_sharp_background(runtime):
    img, depth = _edge_scene()
    s = _settings(focus_distance=50.0, focus_range=2.0, max_blur_radius=8.0, quality=DofQuality.High)
    out, _ = _dof(runtime, img, depth, s)
    res = out["scene_color"]
    assert out["coc"][0, 0] == pytest.approx(-8.0)
    red = res[:, 24:, 0]
    # background pixels within the foreground's CoC pick up its colour, falling off with distance
    assert red[:, 0].mean() > 0.3 and red[:, 3].mean() > red[:, 7].mean() > 0.1
    np.testing.assert_allclose(res[:, 24 + 10:], img[:, 24 + 10:], atol=1e-6)  # beyond the CoC: untouched


@pytest.mark.parametrize("quality", [DofQuality.Medium, DofQuality.High])
def test_a_blurred_foreground_edge_spreads_smoothly_both_ways(runtime, quality):
    """A blurred foreground (CoC 8 px) over a sharp background: its share of the colour falls from 1 inside
    to about 1/2 at its edge and on to 0 at 8 px outside, as an edge blurred by a disc does - not a hard,
    stippled edge (the front taps used to outweigh the sharp centre: 94 % foreground right outside the edge)."""
    img, depth = _edge_scene()
    s = _settings(focus_distance=50.0, focus_range=2.0, max_blur_radius=8.0, quality=quality)
    out, _ = _dof(runtime, img, depth, s)
    share = (out["scene_color"][:, 14:36, 0] - 0.1) / 0.9  # red: 1.0 in front, 0.1 behind
    profile = share.mean(axis=0)
    inside, outside = profile[:10], profile[10:]
    assert inside[0] > 0.99 and 0.45 < inside[-1] < 0.6 and 0.35 < outside[0] < 0.5
    # falling, and gone beyond R but for the half-resolution texel's 2 px (bilinear) at its end
    assert np.all(np.diff(profile[2:]) < 0.005) and outside[8:].max() < 0.03 and outside[10:].max() < 0.01
    # smooth along the edge: rows of this scene are alike, so their spread is the gather's noise
    spread = share.std(axis=0)[10:18]
    assert spread.max() < (0.03 if quality is DofQuality.Medium else 0.02), spread


def test_bokeh_of_a_bright_pixel_is_a_disc_of_the_coc_radius(runtime):
    n, r = 41, 8.0
    img = np.zeros((n, n, 4), np.float32)
    img[..., 3] = 1
    img[n // 2, n // 2, :3] = 100.0
    depth = np.full((n, n), 30.0, np.float32)
    s = _settings(focus_distance=5.0, focus_range=2.0, max_blur_radius=r, quality=DofQuality.High,
                  bokeh_intensity=0.0)  # no emphasis: a plain disc (emphasis gives it a rim on purpose)
    out, _ = _dof(runtime, img, depth, s)
    lit = out["scene_color"][..., 0] > 1e-6
    y, x = np.nonzero(lit)
    d = np.hypot(x - n // 2, y - n // 2)
    light = out["scene_color"][..., 0]
    far = np.hypot(*(np.mgrid[0:n, 0:n] - n // 2)) > r + 1.0
    assert d.max() >= r - 1.0 and light[far].sum() < 0.03 * light.sum()  # it reaches the CoC radius, and
    # beyond it only the soft edge of the taps' mip footprint (dof.cl step 3)
    for qx, qy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):  # in every quadrant (the outer taps are sparse)
        q = (np.sign(x - n // 2) == qx) & (np.sign(y - n // 2) == qy)
        assert d[q].max() >= r - 2.5
    # the light spreads like a uniform disc (mean distance 2r/3), not a ring (~r) or a blob (~0)
    mean_d = (d * light[y, x]).sum() / light[y, x].sum()
    assert abs(mean_d - 2 * r / 3) < 1.0, mean_d
    disc = np.hypot(*np.mgrid[-20:21, -20:21]) <= r - 0.5
    assert lit[disc].mean() > 0.15  # a (noisy) filled disc, not a ring or a spiral


def test_visualize_coc_is_blue_near_and_red_far(runtime):
    img, depth = _layers()
    s = _settings(focus_distance=10.0, focus_range=2.0, max_blur_radius=5.0, visualize_coc=True)
    out, _ = _dof(runtime, img, depth, s)
    res = out["scene_color"]
    assert res[10, 2, 2] > 0.9 and res[10, 2, 0] == 0  # near: blue
    assert res[10, 34, 0] > 0.9 and res[10, 34, 2] == 0  # far: red
    assert np.all(res[10, 14:22, :3] == 0)  # in focus: black


def test_dof_is_deterministic(runtime):
    img, depth = _layers()
    s = _settings(focus_distance=10.0, max_blur_radius=6.0)
    a, _ = _dof(runtime, img, depth, s)
    b, _ = _dof(runtime, img, depth, s)
    np.testing.assert_array_equal(a["scene_color"], b["scene_color"])


@pytest.mark.parametrize("quality", [DofQuality.Low, DofQuality.High])
def test_gather_with_mip_taps_matches_reference(runtime, quality):
    img, depth = _layers(64, 40, seed=4)
    s = _settings(focus_distance=10.0, focus_range=1.0, max_blur_radius=24.0, bokeh_threshold=0.5,
                  bokeh_intensity=0.7, quality=quality)
    out, _ = _dof(runtime, img, depth, s)
    want = ref.dof(img, out["coc"], quality.taps, 24.0, 0.5, 0.7, seed=s.noise_seed, n_small=quality.small_taps)
    diff = np.abs(out["scene_color"].astype(np.float64) - want).max(axis=-1)
    assert np.mean(diff > 1e-4) < 0.02, np.mean(diff > 1e-4)


@pytest.mark.parametrize("size", [(64, 40), (65, 39)])
def test_half_resolution_gather_and_composite_match_reference(runtime, size):
    """depth_of_field.half_resolution: the gather over the half-size image (float32 storage, disc radius in .w),
    then the full-res composite, against the references of both; in-focus pixels stay exactly the input."""
    w, h = size
    img, depth = _layers(w, h, seed=4)
    s = _settings(focus_distance=10.0, focus_range=1.0, max_blur_radius=24.0, bokeh_threshold=0.5,
                  bokeh_intensity=0.7, quality=DofQuality.Medium, half_resolution=True)
    out, _ = _dof(runtime, img, depth, s)
    want = ref.dof(img, out["coc"], DofQuality.Medium.taps, 24.0, 0.5, 0.7, seed=s.noise_seed, half=True)
    diff = np.abs(out["scene_color"].astype(np.float64) - want).max(axis=-1)
    assert np.mean(diff > 1e-3 * (1 + np.abs(want).max(axis=-1))) < 0.02
    np.testing.assert_array_equal(out["scene_color"][..., 3], img[..., 3])
    sharp = np.abs(out["coc"]) <= 1.0
    blurred = np.abs(out["coc"]) >= 2.0
    assert sharp.any() and blurred.any()
    full = ref.dof(img, out["coc"], DofQuality.Medium.taps, 24.0, 0.5, 0.7, seed=s.noise_seed,
                   n_small=DofQuality.Medium.small_taps)
    # far from focus the half-resolution gather keeps the full one's light (same disc, a quarter of the pixels)
    far = np.abs(out["coc"]) >= 8.0
    got_mean, full_mean = out["scene_color"][..., :3][far].mean(), full[..., :3][far].mean()
    assert abs(got_mean - full_mean) < 0.02 * full_mean, (got_mean, full_mean)


def _highlight(runtime, r, quality, intensity=0.0, n=129, energy=0.01, **kw):
    img = np.zeros((n, n, 4), np.float32)
    img[..., 3] = 1
    img[..., :3] = 0.05
    img[n // 2, n // 2, :3] = 500.0
    depth = np.full((n, n), 30.0, np.float32)
    s = _settings(focus_distance=5.0, focus_range=2.0, max_blur_radius=r, quality=quality,
                  bokeh_intensity=intensity, bokeh_threshold=1.0, **kw)
    res = _dof(runtime, img, depth, s)[0]["scene_color"]
    luma = lambda a: a[..., :3] @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    extra = luma(res) - luma(img[:1, :1])[0, 0]
    assert extra.sum() == pytest.approx(luma(img).sum() - luma(img[:1, :1])[0, 0] * n * n, rel=energy)  # energy
    return extra, np.hypot(*(np.mgrid[0:n, 0:n] - n // 2))


@pytest.mark.parametrize("quality", [DofQuality.Medium, DofQuality.High])
@pytest.mark.parametrize("r", [4.0, 8.0, 16.0, 24.0])
def test_an_isolated_highlight_becomes_a_smooth_disc_of_the_same_energy(runtime, r, quality):
    extra, d = _highlight(runtime, r, quality)
    inner = extra[d < r - min(3.0, r / 4)]
    # smooth: the coefficient of variation inside the disc was 0.15-0.66 with the gather alone (mip taps)
    assert inner.std() / inner.mean() < 0.1, inner.std() / inner.mean()
    assert inner.min() > 0.5 * inner.mean()  # filled: no holes
    # the edge is the pixel grid's: nothing beyond R + 1 (the gather alone spread it about one tap spacing)
    assert extra[d > r + 1].sum() < 1e-3 * extra.sum()


def test_bokeh_emphasis_gives_a_highlight_a_brighter_rim_of_the_same_energy(runtime):
    r = 16.0
    extra, d = _highlight(runtime, r, DofQuality.Medium, intensity=1.0)
    rho = d / r
    # profile 1 + a (2 rho^2 - 1) with a = 1/2 (the most emphasis): centre 0.5, rim 1.4 at rho = 0.9
    centre, rim = extra[rho < 0.25].mean(), extra[(rho > 0.85) & (rho < 0.95)].mean()
    assert rim / centre == pytest.approx((1 + 0.5 * (2 * 0.9 ** 2 - 1)) / (1 + 0.5 * (2 * 0.125 ** 2 - 1)), rel=0.1)


def test_without_the_highlight_layer_the_gather_alone_spreads_it(runtime):
    """highlight_scatter off: the gather alone spreads a lone highlight as a disc of its energy, but speckled:
    each tap is one texel of the pyramid level at least as wide as the taps' spacing, and a texel holding the
    highlight is hit by a few taps of each receiver (coefficient of variation 0.41 here, its light up to one 8 px texel beyond the disc, 0.1-0.3 with the
    bilinear mip taps of the gather before the fixed-cost design; the default highlight layer makes it < 0.1)."""
    # a gather samples a lone pixel only through its taps (at half resolution): its energy within 3 %
    extra, d = _highlight(runtime, 16.0, DofQuality.High, highlight_scatter=False, energy=0.03)
    inner = extra[d < 13]
    assert 0.1 < inner.std() / inner.mean() < 0.6 and np.mean(inner > 0.1 * inner.mean()) > 0.97
    assert extra[d > 24].sum() < 0.02 * extra.sum()  # and no further than the disc and one 8 px texel


def test_highlights_over_a_tiles_list_stay_in_the_gather(runtime):
    """A tile lists at most 32 highlights; the rest are gathered as before. Both against the reference."""
    n = 48
    img = np.zeros((n, n, 4), np.float32)
    img[..., 3] = 1
    img[..., :3] = 0.1
    img[0::2, 1::3, :3] = (40.0, 20.0, 10.0)  # 40 or 48 per 16x16 tile, each 8x its ring two pixels away
    depth = np.full((n, n), 30.0, np.float32)
    s = _settings(focus_distance=5.0, focus_range=2.0, max_blur_radius=6.0, quality=DofQuality.Medium,
                  bokeh_threshold=1.0, bokeh_intensity=1.0)
    out, _ = _dof(runtime, img, depth, s)
    base, listed = ref.dof_highlights(img, out["coc"], 1.0, 1.0, 6.0)
    assert len(listed) == 32 * 9 and np.sum(base[..., 0] == 40.0) == 24 * 16 - 32 * 9  # every tile overflowed
    want = ref.dof(img, out["coc"], DofQuality.Medium.taps, 6.0, 1.0, 1.0, seed=s.noise_seed,
                   n_small=DofQuality.Medium.small_taps)
    diff = np.abs(out["scene_color"].astype(np.float64) - want).max(axis=-1)
    assert np.mean(diff > 1e-4 * (1 + np.abs(want).max(axis=-1))) < 0.01


def test_the_showcase_sphere_has_a_soft_silhouette(runtime):
    """The showcase (clfx demo) at 640x360: the defocused white sphere's lower silhouette over the floor. Before,
    SSR and AO were composited after the DoF (in PostProcess), so their edges stayed sharp over the blurred
    picture: a hard, pixel-stepped silhouette, 57 8-bit levels between neighbouring pixels. The screen-space
    lighting now goes in before the DoF (LightingCompositePass) and the lens blurs it: 23 here."""
    from clfx.pipeline import FrameProcessor
    from clfx.settings import demo_showcase

    img = FrameProcessor(runtime, demo_showcase(), dither_bits=0).demo(640, 360).image[..., :3]
    r = img[185:225, 360:425].astype(np.float64)
    step = 255 * max(np.abs(np.diff(r, axis=0)).max(), np.abs(np.diff(r, axis=1)).max())
    assert step < 35, step


def test_with_dof_the_lighting_is_composited_before_it_and_the_display_after(runtime):
    """The default chain with DoF and screen-space lighting: LightingCompositePass (PostProcess steps 1-4, linear)
    before DepthOfFieldPass, PostProcessPass (steps 5-10) after bloom; without DoF, one PostProcessPass."""
    from clfx.graph import RenderGraph
    from clfx.passes.configure import configure_render_graph
    from clfx.passes.demo_scene import demo_camera

    def order(**kw):
        s = GraphicsSettings(ssao_enabled=True, ssr_enabled=True, bloom_enabled=True)
        s.depth_of_field = DepthOfField(**kw)
        g = RenderGraph()
        configure_render_graph(g, s, source="demo", camera=demo_camera(32, 18))
        names = [p.name for p in g.compile(runtime, 32, 18).plan.passes]
        return [n for n in names if n in ("LightingCompositePass", "DepthOfFieldPass", "BloomPass", "PostProcessPass")]

    assert order(enabled=True) == ["LightingCompositePass", "DepthOfFieldPass", "BloomPass", "PostProcessPass"]
    assert order(enabled=False) == ["BloomPass", "PostProcessPass"]
    assert order(enabled=True, visualize_coc=True) == ["DepthOfFieldPass", "BloomPass", "PostProcessPass"]

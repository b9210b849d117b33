"""SsaoPass (both methods) and SsaoBlurPass vs tests/reference/screen_space.py, plus the invariants of docs/conventions.md.
The hemisphere tests pin ssao_method = hemisphere; the GTAO tests are at the end."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.graph import RenderGraph
from clfx.passes.demo_scene import DemoScenePass, demo_camera
from clfx.passes.bilateral import SsaoBlurPass
from clfx.passes.ssao import SsaoPass, ssao_kernel
from clfx.settings import GraphicsSettings, SsaoMethod
from tests.helpers import plane_gbuffer, run_passes
from tests.reference import screen_space as ref


def demo_gbuffer(runtime, w, h):
    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("scene_color", "depth", "normals", "albedo"):
        g.add_output(n)
    out = g.compile(runtime, w, h).execute()
    return out, demo_camera(w, h)


def cam4(c: Camera):
    return (c.fx, c.fy, c.cx, c.cy)


def _settings(**kw):
    s = GraphicsSettings()
    s.ssao_enabled = True
    s.ssao_method = SsaoMethod.Hemisphere
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _ssao(runtime, depth, normals, cam, s, blur=False):
    passes = [SsaoPass(s, cam)] + ([SsaoBlurPass(s, cam)] if blur else [])
    outs = ("ssao_raw", "ssao") if blur else ("ssao_raw",)
    out, plan = run_passes(runtime, passes, {"depth": depth, "normals": normals}, outputs=outs)
    return out, plan


def _ref_ssao(depth, normals, cam, s, out_size=None):
    return ref.ssao(depth, normals, cam4(cam), ssao_kernel(s.ssao_sample_count), s.ssao_radius, s.ssao_bias,
                    s.ssao_intensity, s.background_depth, s.noise_seed, out_size)


def _assert_close_with_flips(got, want, n_samples, what):
    """float32 vs float64: a sample whose test sits on a boundary may flip. Tolerance: 2e-3 (float16 storage)
    on 99 % of pixels, and no pixel off by more than one full sample weight (+ storage)."""
    diff = np.abs(np.asarray(got, np.float64) - want)
    assert np.mean(diff > 2e-3) <= 0.01, f"{what}: {np.mean(diff > 2e-3):.2%} of pixels differ"
    assert diff.max() <= 1.0 / n_samples + 2e-3, f"{what}: max diff {diff.max()}"


@pytest.mark.parametrize("size", [(37, 23), (61, 37)])
@pytest.mark.parametrize("half", [False, True])
def test_ssao_matches_reference_on_demo_gbuffer(runtime, size, half):
    w, h = size
    gb, cam = demo_gbuffer(runtime, w, h)
    s = _settings(ssao_radius=0.8, ssao_sample_count=16, ssao_half_resolution=half, noise_seed=3)
    out, _ = _ssao(runtime, gb["depth"], gb["normals"], cam, s)
    osize = ((w + 1) // 2, (h + 1) // 2) if half else None
    want = _ref_ssao(gb["depth"], gb["normals"], cam, s, osize)
    assert out["ssao_raw"].shape == want.shape
    _assert_close_with_flips(out["ssao_raw"], want, 16, "ssao_raw")
    assert want.min() < 0.9  # the scene has occlusion to find (the test is not trivially all ones)


def test_ssao_blur_matches_reference(runtime):
    w, h = 45, 29
    gb, cam = demo_gbuffer(runtime, w, h)
    s = _settings(ssao_radius=0.8, ssao_sample_count=16, ssao_blur_radius=3, bilateral_separable=False)  # square
    out, _ = _ssao(runtime, gb["depth"], gb["normals"], cam, s, blur=True)
    raw = out["ssao_raw"].astype(np.float64)
    want = ref.bilateral(raw, gb["depth"], gb["normals"], 3, normal_pow=8, mode=0)
    np.testing.assert_allclose(out["ssao"], want, atol=2e-3)  # float16 storage of the result


def test_flat_plane_facing_camera_has_no_occlusion(runtime):
    cam = Camera.from_fov(41, 27, 60.0)
    depth, normals = plane_gbuffer(41, 27, cam4(cam), [((0, 0, 1), 4.0)])  # z = -4
    s = _settings(ssao_radius=1.0, ssao_intensity=2.0)
    out, _ = _ssao(runtime, depth, normals, cam, s, blur=True)
    np.testing.assert_allclose(out["ssao_raw"], 1.0, atol=1e-3)
    np.testing.assert_allclose(out["ssao"], 1.0, atol=1e-3)


def _corner(w, h, combine):
    """Two planes at +-45 degrees to the view axis meeting in the vertical line x = 0, z = -6: the nearer of
    the two along each ray ("min") is a concave 90-degree corner (a valley), the farther ("max") a convex
    ridge pointing at the camera."""
    cam = Camera.from_fov(w, h, 20.0)
    a = (np.sqrt(0.5), 0.0, np.sqrt(0.5))
    b = (-np.sqrt(0.5), 0.0, np.sqrt(0.5))
    planes = [(a, 6 * np.sqrt(0.5)), (b, 6 * np.sqrt(0.5))]
    depth, normals = plane_gbuffer(w, h, cam4(cam), planes, combine=combine)
    return depth, normals, cam


def test_concave_corner_is_occluded_and_convex_edge_is_not(runtime):
    w, h = 47, 31
    s = _settings(ssao_radius=1.0, ssao_sample_count=32)
    depth, normals, cam = _corner(w, h, "min")
    concave, _ = _ssao(runtime, depth, normals, cam, s)
    depth2, normals2, cam2 = _corner(w, h, "max")
    convex, _ = _ssao(runtime, depth2, normals2, cam2, s)
    ao, cv = concave["ssao_raw"].astype(np.float64), convex["ssao_raw"].astype(np.float64)
    line = w // 2  # the column whose centre lies on the corner line
    assert ao[:, line].mean() < 0.75, ao[:, line].mean()
    assert ao[:, line - 2:line + 3].mean() < ao[:, :8].mean() - 0.05  # occlusion falls off away from it
    # convex: nothing occludes. A 45-degree plane changes depth by more than ssao_bias per pixel, so a
    # sample may see its own surface one pixel over (the point-sampled depth of docs/conventions.md): allow 1-2 of 32.
    assert cv.min() >= 0.9 and cv[:, line - 2:line + 3].mean() >= 0.97, (cv.min(), cv[:, line - 2:line + 3].mean())
    # both agree with the reference
    _assert_close_with_flips(concave["ssao_raw"], _ref_ssao(depth, normals, cam, s), 32, "corner")


def test_sky_pixels_are_one_and_ao_stays_in_unit_range(runtime):
    w, h = 37, 23
    rng = np.random.default_rng(4)
    depth = rng.uniform(1.0, 3.0, (h, w)).astype(np.float32)
    depth[:5] = np.inf
    depth[5:8, :4] = 1e10
    normals = rng.normal(size=(h, w, 4)).astype(np.float32)
    normals[..., 2] = np.abs(normals[..., 2]) + 0.2
    normals[..., 3] = 0
    cam = Camera.from_fov(w, h, 60.0)
    s = _settings(ssao_radius=2.0, ssao_intensity=10.0)
    out, _ = _ssao(runtime, depth, normals, cam, s, blur=True)
    for name in ("ssao_raw", "ssao"):
        a = out[name]
        assert a.min() >= 0.0 and a.max() <= 1.0
        np.testing.assert_array_equal(a[:5], 1.0)
        np.testing.assert_array_equal(a[5:8, :4], 1.0)
    assert out["ssao_raw"][8:].min() == 0.0  # intensity 10 saturates somewhere: the clamp is exercised


@pytest.mark.parametrize("separable", [True, False])
def test_blur_does_not_mix_across_a_depth_step(runtime, separable):
    w, h = 33, 21
    depth = np.full((h, w), 10.0, np.float32)
    depth[:, : w // 2] = 2.0
    normals = np.zeros((h, w, 4), np.float32)
    normals[..., 2] = 1.0
    raw = np.where(depth < 5, 0.2, 1.0).astype(np.float32)
    s = _settings(ssao_blur_radius=6, bilateral_separable=separable)
    out, _ = run_passes(runtime, [SsaoBlurPass(s, None)], {"ssao_raw": raw, "depth": depth, "normals": normals},
                        outputs=("ssao",), dtypes={"ssao_raw": "float16"})
    # exp(-8 / (0.05 * 2)) ~ 1e-35: no halo on either side of the edge
    np.testing.assert_allclose(out["ssao"][:, : w // 2], 0.2, atol=1e-3)
    np.testing.assert_allclose(out["ssao"][:, w // 2:], 1.0, atol=1e-3)


def test_ssao_is_deterministic(runtime):
    gb, cam = demo_gbuffer(runtime, 40, 24)
    s = _settings()
    a, _ = _ssao(runtime, gb["depth"], gb["normals"], cam, s, blur=True)
    b, _ = _ssao(runtime, gb["depth"], gb["normals"], cam, s, blur=True)
    np.testing.assert_array_equal(a["ssao"], b["ssao"])
    np.testing.assert_array_equal(a["ssao_raw"], b["ssao_raw"])


def test_kernel_vectors_follow_the_spec():
    k = ssao_kernel(32)
    assert k.shape == (32, 4) and k.dtype == np.float32
    assert np.all(k[:, 2] >= 0)
    lengths = np.linalg.norm(k[:, :3], axis=1)
    scale = 0.1 + 0.9 * (np.arange(32) / 32) ** 2
    assert np.all(lengths <= scale + 1e-6)
    np.testing.assert_array_equal(k, ssao_kernel(32))  # fixed seed


# ---------------------------------------------------------------------------------------------------
# GTAO
# ---------------------------------------------------------------------------------------------------
def _gtao_settings(**kw):
    s = GraphicsSettings(ssao_enabled=True, ssao_method=SsaoMethod.Gtao)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _ref_gtao(depth, normals, cam, s, out_size=None):
    return ref.gtao(depth, normals, cam4(cam), s.ssao_radius, s.ssao_falloff, s.ssao_thickness, s.ssao_slices,
                    s.ssao_steps, s.ssao_intensity, s.background_depth, s.noise_seed, out_size)


@pytest.mark.parametrize("kw", [{}, {"ssao_falloff": 0.3, "ssao_thickness": 0.5, "ssao_radius": 1.2},
                                {"ssao_slices": 2, "ssao_steps": 3, "ssao_intensity": 1.5},
                                {"ssao_half_resolution": True}])
def test_gtao_matches_reference_on_demo_gbuffer(runtime, kw):
    gb, cam = demo_gbuffer(runtime, 61, 37)
    s = _gtao_settings(**kw)
    out, _ = _ssao(runtime, gb["depth"], gb["normals"], cam, s)
    got = out["ssao_raw"]
    want = _ref_gtao(gb["depth"], gb["normals"], cam, s, (got.shape[1], got.shape[0]))
    # float32 acos/cos vs float64, and a sample whose weight sits on the radius may flip: 99 % of pixels
    # within 3e-3 (float16 storage), none by more than one slice's share of the horizon
    diff = np.abs(got.astype(np.float64) - want)
    assert np.mean(diff > 3e-3) <= 0.01, f"{np.mean(diff > 3e-3):.2%} of pixels differ"
    assert diff.max() <= 1.0 / s.ssao_slices + 3e-3


def test_gtao_of_an_open_plane_is_one_and_of_a_crease_is_darker(runtime):
    w, h = 48, 32
    cam = (40.0, 40.0, w / 2, h / 2)
    plane = [((0.0, 1.0, 0.2), 1.0)]  # a floor seen at an angle
    depth, normals = plane_gbuffer(w, h, cam, plane)
    s = _gtao_settings(ssao_radius=0.5)
    c = Camera(w, h, *cam)
    vis = _ssao(runtime, depth, normals, c, s)[0]["ssao_raw"].astype(np.float64)
    floor = np.isfinite(depth) & (depth < 1e9)
    assert floor.mean() > 0.3
    # an open surface: the slices' integral over its own open value is 1; samples at pixel centres sit a
    # little off their slice, which at this grazing view lifts horizons by a few per cent (ssao.cl)
    assert vis[floor].max() == 1.0 and vis[floor].mean() > 0.95 and np.percentile(vis[floor], 5) > 0.85
    crease = [((0.0, 1.0, 0.0), 1.0), ((1.0, 0.0, 0.0), 0.3)]  # floor y = -1 meeting a wall x = -0.3
    depth, normals = plane_gbuffer(w, h, cam, crease)
    vis = _ssao(runtime, depth, normals, c, s)[0]["ssao_raw"].astype(np.float64)
    assert vis[np.isfinite(depth)].min() < 0.75  # the corner is occluded


def test_gtao_is_visible_on_the_demo(runtime):
    from clfx.pipeline import FrameProcessor

    off = FrameProcessor(runtime, GraphicsSettings()).demo(320, 180).image
    change = {}
    for method in SsaoMethod:
        s = GraphicsSettings(ssao_enabled=True, ssao_method=method)
        change[method] = np.abs(FrameProcessor(runtime, s).demo(320, 180).image - off)[..., :3].mean()
    # the hemisphere barely shows at its defaults (a mean of 0.005 of the display range at the 1 m radius, 0.002
    # at the original 0.5 m); the bitmask, the default, does, and GTAO (whose thin-occluder heuristic reads the
    # 0.4 m thickness as a strong fade) less
    assert change[SsaoMethod.Bitmask] > 0.006 and change[SsaoMethod.Bitmask] > 2.5 * change[SsaoMethod.Hemisphere]
    assert change[SsaoMethod.Gtao] > 1.5 * change[SsaoMethod.Hemisphere]


# ---------------------------------------------------------------------------------------------------
# visibility bitmask
# ---------------------------------------------------------------------------------------------------
def _bitmask_settings(**kw):
    s = GraphicsSettings(ssao_enabled=True, ssao_method=SsaoMethod.Bitmask)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _ref_bitmask(depth, normals, cam, s, out_size=None):
    return ref.gtao_bitmask(depth, normals, cam4(cam), s.ssao_radius, s.ssao_thickness, s.ssao_slices, s.ssao_steps,
                            s.ssao_intensity, s.background_depth, s.noise_seed, out_size)


@pytest.mark.parametrize("kw", [{}, {"ssao_thickness": 0.1, "ssao_radius": 1.2},
                                {"ssao_slices": 2, "ssao_steps": 3, "ssao_intensity": 1.5},
                                {"ssao_thickness": 1e6}, {"ssao_half_resolution": True}])
def test_bitmask_matches_reference_on_demo_gbuffer(runtime, kw):
    gb, cam = demo_gbuffer(runtime, 61, 37)
    s = _bitmask_settings(**kw)
    out, _ = _ssao(runtime, gb["depth"], gb["normals"], cam, s)
    got = out["ssao_raw"]
    want = _ref_bitmask(gb["depth"], gb["normals"], cam, s, (got.shape[1], got.shape[0]))
    # float32 (a polynomial acos) vs float64: a sector whose centre sits on a sample's angle may flip, which
    # moves a pixel by 1/32 of one slice's share; 98 % of pixels within 3e-3 (float16 storage), none by more
    # than two sectors of every slice
    diff = np.abs(got.astype(np.float64) - want)
    assert np.mean(diff > 3e-3) <= 0.02, f"{np.mean(diff > 3e-3):.2%} of pixels differ"
    assert diff.max() <= 2.0 / 32 + 3e-3
    assert np.mean(diff) <= 2e-3


def test_bitmask_open_plane_crease_and_thin_occluders(runtime):
    """An open floor is nearly 1 (GTAO's off-slice lift of samples at pixel centres, ssao.cl); a crease is
    dark; a thin slab floating above the floor darkens the floor under it less when it is taken to be thin
    (thickness 0.05 m) than when every occluder is solid (1e6: the horizon's answer)."""
    w, h = 48, 32
    cam = (40.0, 40.0, w / 2, h / 2)
    c = Camera(w, h, *cam)
    depth, normals = plane_gbuffer(w, h, cam, [((0.0, 1.0, 0.2), 1.0)])
    vis = _ssao(runtime, depth, normals, c, _bitmask_settings(ssao_radius=0.5))[0]["ssao_raw"].astype(np.float64)
    floor = np.isfinite(depth) & (depth < 1e9)
    assert floor.mean() > 0.3 and np.percentile(vis[floor], 5) > 0.85 and vis[floor].mean() > 0.95
    depth, normals = plane_gbuffer(w, h, cam, [((0.0, 1.0, 0.0), 1.0), ((1.0, 0.0, 0.0), 0.3)])
    vis = _ssao(runtime, depth, normals, c, _bitmask_settings(ssao_radius=0.5))[0]["ssao_raw"].astype(np.float64)
    assert vis[np.isfinite(depth)].min() < 0.75
    # a floor y = -1 seen from above, a slab 0.3 above it over the middle of the frame
    top = (40.0, 40.0, w / 2, h / 2)
    ys, xs = np.mgrid[0:h, 0:w]
    depth = np.full((h, w), 3.0, np.float32)
    normals = np.zeros((h, w, 4), np.float32)
    normals[..., 2] = 1.0  # the floor faces the camera (view +z)
    slab = (np.abs(xs - w / 2) < 6) & (np.abs(ys - h / 2) < 6)
    depth[slab] = 2.7
    sc = Camera(w, h, *top)
    thin = _ssao(runtime, depth, normals, sc, _bitmask_settings(ssao_thickness=0.05))[0]["ssao_raw"]
    solid = _ssao(runtime, depth, normals, sc, _bitmask_settings(ssao_thickness=1e6))[0]["ssao_raw"]
    rim = ~slab & (np.abs(xs - w / 2) < 9) & (np.abs(ys - h / 2) < 9)  # floor beside the slab
    assert thin[rim].mean() > solid[rim].mean() + 0.03, (thin[rim].mean(), solid[rim].mean())


def test_bitmask_with_solid_occluders_is_the_horizon(runtime):
    """With an infinite thickness a sample occludes everything above it: the bitmask estimate is GTAO's (same
    slices, samples and hard AO distance) up to its 32 sectors and GTAO's off-plane horizon lift."""
    gb, cam = demo_gbuffer(runtime, 96, 54)
    b = _ssao(runtime, gb["depth"], gb["normals"], cam, _bitmask_settings(ssao_thickness=1e6))[0]["ssao_raw"]
    g = _ssao(runtime, gb["depth"], gb["normals"], cam, _gtao_settings(ssao_thickness=1e6))[0]["ssao_raw"]
    surface = np.isfinite(gb["depth"]) & (gb["depth"] < 1e9)
    diff = np.abs(b.astype(np.float64) - g)[surface]
    assert diff.mean() < 0.02 and np.percentile(diff, 95) < 0.08, (diff.mean(), np.percentile(diff, 95))


def test_gtao_acos_polynomial_error(runtime):
    """ssao.cl's gtao_acos (Abramowitz & Stegun 4.4.46, used instead of acos so that CPU implementations widen
    the loop) against double acos at 2^20 + 1 points of [-1, 1]: within the 4.1e-7 rad its comment states,
    exact at the ends, and monotone decreasing."""
    import pyopencl as cl

    from clfx.device.runtime import KERNEL_DIR

    text = (KERNEL_DIR / "ssao.cl").read_text()
    text += """
__kernel void acos_probe(__global const float* x, __global float* y) { int i = get_global_id(0); y[i] = gtao_acos(x[i]); }
"""
    prg = runtime.build_source(text, "ssao_acos_probe.cl", options=("-DNORMALS_CH=4", "-DNORMALS_HALF=0",
                                                                     "-DOUT_CH=1", "-DOUT_HALF=0"))
    x = np.linspace(-1.0, 1.0, 2**20 + 1).astype(np.float32)
    mf = cl.mem_flags
    xb = cl.Buffer(runtime.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x)
    yb = cl.Buffer(runtime.context, mf.WRITE_ONLY, x.nbytes)
    prg.acos_probe(runtime.queue, x.shape, None, xb, yb)
    y = np.empty_like(x)
    cl.enqueue_copy(runtime.queue, y, yb)
    err = np.abs(y.astype(np.float64) - np.arccos(x.astype(np.float64)))
    assert err.max() <= 4.1e-7, err.max()
    assert abs(float(y[-1])) <= 1e-7 and abs(float(y[0]) - np.pi) <= 4.1e-7
    assert np.all(np.diff(y) <= 0.0)

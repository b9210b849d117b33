"""SsgiPass, SsrPass, their blurs and NormalsFromDepthPass vs tests/reference/screen_space.py, plus invariants."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.graph import RenderGraph
from clfx.passes.bilateral import SsgiBlurPass, SsrBlurPass
from clfx.passes.normals import NormalsFromDepthPass
from clfx.passes.ssgi import SsgiPass
from clfx.passes.ssr import SsrPass
from clfx.settings import GraphicsSettings, SsgiMethod
from tests.helpers import plane_gbuffer, run_passes
from tests.reference import screen_space as ref
from tests.test_ssao import cam4, demo_gbuffer


def _settings(**kw):
    s = GraphicsSettings()
    s.ssgi_enabled = s.ssr_enabled = True
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _frac_off(got, want, tol):
    return float(np.mean(np.any(np.abs(np.asarray(got, np.float64) - want) > tol, axis=-1)))


# ---------------------------------------------------------------------------------------------------- SSGI
@pytest.mark.parametrize("size", [(37, 23), (61, 37)])
def test_ssgi_matches_reference(runtime, size):
    w, h = size
    gb, cam = demo_gbuffer(runtime, w, h)
    s = _settings(ssgi_radius=3.0, ssgi_ray_count=6, ssgi_max_steps=12, ssgi_thickness=0.5, noise_seed=9)
    out, _ = run_passes(runtime, [SsgiPass(s, cam)], {k: gb[k] for k in ("scene_color", "depth", "normals")},
                        outputs=("ssgi_raw",))
    want = ref.ssgi(gb["scene_color"], gb["depth"], gb["normals"], cam4(cam), 3.0, 0.5, 6, 12, s.background_depth, s.noise_seed)
    got = out["ssgi_raw"]
    assert got.shape == want.shape == ((h + 1) // 2, (w + 1) // 2, 4)
    # a ray whose hit test sits on a float32/float64 boundary can flip: allow 3 % of pixels, the rest 1e-4
    assert _frac_off(got, want, 1e-4 * (1 + np.abs(want))) <= 0.03
    assert want[..., :3].max() > 0.05  # light was gathered (not a trivially black comparison)


@pytest.mark.parametrize("kw", [{}, {"ssgi_thickness": 0.2, "ssgi_radius": 2.0, "ssgi_slices": 2, "ssgi_steps": 9}])
def test_ssgi_bitmask_matches_reference(runtime, kw):
    w, h = 61, 37
    gb, cam = demo_gbuffer(runtime, w, h)
    s = _settings(**{"ssgi_method": SsgiMethod.Bitmask, "ssgi_radius": 3.0, "ssgi_thickness": 0.5, "noise_seed": 9,
                     **kw})
    out, _ = run_passes(runtime, [SsgiPass(s, cam)], {k: gb[k] for k in ("scene_color", "depth", "normals")},
                        outputs=("ssgi_raw",))
    got = out["ssgi_raw"].astype(np.float64)
    want = ref.ssgi_bitmask(gb["scene_color"], gb["depth"], gb["normals"], cam4(cam), s.ssgi_radius, s.ssgi_thickness,
                            s.ssgi_slices, s.ssgi_steps, s.background_depth, s.noise_seed, (got.shape[1], got.shape[0]))
    assert got.shape == want.shape == ((h + 1) // 2, (w + 1) // 2, 4)
    # a sector whose centre sits on a sample's measure may flip (float32 and a polynomial acos vs float64): it
    # moves that sample's colour by 1/32 of a slice's share; 97 % of pixels within 1e-3 of the light, the mean
    # within 2e-3
    scale = max(float(want[..., :3].max()), 1e-6)
    diff = np.abs(got - want)[..., :3].max(axis=-1) / scale
    assert np.mean(diff > 1e-3) <= 0.03, f"{np.mean(diff > 1e-3):.2%}"
    assert diff.mean() <= 2e-3 and want[..., :3].max() > 0.05
    np.testing.assert_array_equal(got[..., 3], want[..., 3])


def test_ssgi_bitmask_is_linear_in_the_light(runtime):
    """A black scene gives no light; twice the scene colour gives twice the light (the visibility depends on the
    depth and normals alone)."""
    gb, cam = demo_gbuffer(runtime, 37, 23)
    s = _settings(ssgi_method=SsgiMethod.Bitmask, ssgi_radius=3.0)
    inputs = {k: gb[k] for k in ("scene_color", "depth", "normals")}
    runs = {}
    for scale in (0.0, 1.0, 2.0):
        inputs["scene_color"] = (gb["scene_color"] * scale).astype(np.float32)
        runs[scale] = run_passes(runtime, [SsgiPass(s, cam)], inputs, outputs=("ssgi_raw",))[0]["ssgi_raw"]
    assert np.all(runs[0.0][..., :3] == 0) and runs[1.0][..., :3].mean() > 0.05
    np.testing.assert_allclose(runs[2.0][..., :3], 2.0 * runs[1.0][..., :3], rtol=1e-5, atol=1e-6)


def test_ssgi_blur_matches_reference(runtime):
    w, h = 45, 29
    gb, cam = demo_gbuffer(runtime, w, h)
    rng = np.random.default_rng(2)
    raw = rng.uniform(0, 2, ((h + 1) // 2, (w + 1) // 2, 4)).astype(np.float32)
    s = _settings(bilateral_separable=False)  # the square blur (tests/test_bilateral.py: the separable one)
    out, _ = run_passes(runtime, [SsgiBlurPass(s)], {"depth": gb["depth"], "normals": gb["normals"], "ssgi_raw": raw},
                        outputs=("ssgi",))
    want = ref.bilateral(raw, gb["depth"], gb["normals"], s.ssgi_blur_radius, normal_pow=8, mode=1)
    np.testing.assert_allclose(out["ssgi"], want, rtol=1e-5, atol=1e-5)


def test_ssgi_of_a_black_scene_is_black(runtime):
    gb, cam = demo_gbuffer(runtime, 37, 23)
    black = np.zeros_like(gb["scene_color"])
    black[..., 3] = 1
    s = _settings()
    out, _ = run_passes(runtime, [SsgiPass(s, cam), SsgiBlurPass(s)],
                        {"scene_color": black, "depth": gb["depth"], "normals": gb["normals"]},
                        outputs=("ssgi_raw", "ssgi"))
    np.testing.assert_array_equal(out["ssgi_raw"][..., :3], 0.0)
    np.testing.assert_array_equal(out["ssgi"][..., :3], 0.0)


# ----------------------------------------------------------------------------------------------------- SSR
def _mirror_room(w=64, h=48):
    """Camera at the origin looking down -Z; a black mirror floor y = -1 and a wall z = -8 whose colour encodes
    the pixel it is seen at: rgb = ((x + 0.5) / W, (y + 0.5) / H, 1) (a blend of wall pixels decodes as rg / b)."""
    cam = Camera.from_fov(w, h, 60.0)
    depth, normals = plane_gbuffer(w, h, cam4(cam), [((0, 1, 0), 1.0), ((0, 0, 1), 8.0)])
    y, x = np.mgrid[0:h, 0:w]
    color = np.zeros((h, w, 4), np.float32)
    wall = normals[..., 2] > 0.5
    color[..., 0] = np.where(wall, (x + 0.5) / w, 0.0)
    color[..., 1] = np.where(wall, (y + 0.5) / h, 0.0)
    color[..., 2] = np.where(wall, 1.0, 0.0)
    color[..., 3] = 1.0
    return color, depth, normals, cam


def test_ssr_on_a_mirror_floor_hits_the_analytic_pixel(runtime):
    color, depth, normals, cam = _mirror_room()
    h, w = depth.shape
    # the wall is perpendicular to the view axis: near it a 1 px step moves the ray far in depth, so the
    # hit window (thickness) must be wider than that step
    s = _settings(ssr_max_steps=256, ssr_thickness=3.0, ssr_fade_start=0.9, ssr_fade_end=1.0)
    out, _ = run_passes(runtime, [SsrPass(s, cam)], {"scene_color": color, "depth": depth, "normals": normals},
                        outputs=("ssr_raw",))
    ssr = out["ssr_raw"]
    fx, fy, cx, cy = cam4(cam)
    checked = 0
    for y in range(h):
        for x in range(w):
            if normals[y, x, 1] < 0.5:
                continue  # floor pixels only
            dx, dy = (x + 0.5 - cx) / fx, -(y + 0.5 - cy) / fy  # ray (dx, dy, -1); depth = t
            t = -1.0 / dy
            p = np.array([dx * t, -1.0, -t])
            r = np.array([dx, -dy, -1.0])  # mirrored about the floor
            s_wall = (8.0 - t)  # z reaches -8
            hit = p + r * s_wall
            u, v = cx + fx * hit[0] / -hit[2], cy - fy * hit[1] / -hit[2]
            if not (2 <= u < w - 2 and 2 <= v < h - 2) or hit[1] < -1.0:
                continue
            # hit the wall (its colour is bilinear over the wall's pixels around the hit: the floor's may join
            # them at the crease, where they lie within the thickness)
            assert ssr[y, x, 2] > 0.5, (x, y)
            b = ssr[y, x, 2]
            hx, hy = ssr[y, x, 0] / b * w - 0.5, ssr[y, x, 1] / b * h - 0.5  # the wall position it hit (sub-pixel)
            assert abs(hx - np.floor(u)) <= 1 and abs(hy - np.floor(v)) <= 1, ((x, y), (hx, hy), (u, v))
            assert ssr[y, x, 3] > 0
            checked += 1
    assert checked > 100


def test_ssr_fades_over_a_pixel_at_a_silhouette_instead_of_a_stair(runtime):
    """A wall that ends at height 0 over sky: the floor's reflection of its top edge has confidence 1 where the
    hit lies a pixel or more below the edge, 0 above it, and partial values (the silhouette fade, an
    anti-aliased edge) only where the hit lies within a pixel of it."""
    w, h = 96, 64
    cam = Camera.from_fov(w, h, 60.0)
    fx, fy, cx, cy = cam4(cam)
    depth, normals = plane_gbuffer(w, h, cam4(cam), [((0, 1, 0), 1.0), ((0, 0, 1), 8.0)])
    y, x = np.mgrid[0:h, 0:w]
    world_y = -(y + 0.5 - cy) / fy * depth  # the wall's height at each pixel
    top = (normals[..., 2] > 0.5) & (world_y > 0.0)
    depth[top], normals[top] = np.inf, 0.0
    color = np.where((normals[..., 2] > 0.5)[..., None], 1.0, 0.0).astype(np.float32)
    s = _settings(ssr_max_steps=256, ssr_thickness=3.0, ssr_fade_start=1.0, ssr_fade_end=1.0,
                  ssr_max_distance=1000.0)
    out, _ = run_passes(runtime, [SsrPass(s, cam)], {"scene_color": color, "depth": depth, "normals": normals},
                        outputs=("ssr_raw",))
    conf = out["ssr_raw"][..., 3]
    edge_v = cy  # the wall's top edge (height 0 at z = -8) is the row of the horizon
    partial = 0
    for py, px in zip(*np.nonzero(normals[..., 1] > 0.5)):
        t = -1.0 / (-(py + 0.5 - cy) / fy)
        dx = (px + 0.5 - cx) / fx
        hit = np.array([dx * t, -1.0, -t]) + np.array([dx, 1.0 / t, -1.0]) * (8.0 - t)
        u, v = cx + fx * hit[0] / -hit[2], cy - fy * hit[1] / -hit[2]
        if not 2 <= u < w - 2:
            continue
        c = conf[py, px]
        if v >= edge_v + 1.5:
            assert c > 0.99, (px, py, v, c)
        elif v <= edge_v - 1.0:
            assert c < 0.01, (px, py, v, c)
        partial += 0.05 < c < 0.95
    assert partial > 0


@pytest.mark.parametrize("half", [False, True])
def test_ssr_matches_reference(runtime, half):
    color, depth, normals, cam = _mirror_room(45, 33)
    gb, dcam = demo_gbuffer(runtime, 53, 31)
    s = _settings(ssr_max_steps=48, ssr_thickness=0.4, ssr_stride=1.5, ssr_max_distance=20.0, ssr_half_resolution=half)
    for c, d, n, k in ((color, depth, normals, cam), (gb["scene_color"], gb["depth"], gb["normals"], dcam)):
        out, _ = run_passes(runtime, [SsrPass(s, k)], {"scene_color": c, "depth": d, "normals": n},
                            outputs=("ssr_raw",))
        h, w = d.shape
        size = ((w + 1) // 2, (h + 1) // 2) if half else None
        want = ref.ssr(c, d, n, cam4(k), 48, 1.5, 20.0, 0.4, s.ssr_fade_start, s.ssr_fade_end, out_size=size)
        assert out["ssr_raw"].shape == want.shape == ((size[1], size[0], 4) if half else (h, w, 4))
        assert _frac_off(out["ssr_raw"], want, 1e-3) <= 0.02
        assert want[..., 3].max() > 0.1


def test_ssr_half_resolution_chain_matches_reference(runtime):
    """ssr_half_resolution end to end: the march, the blur and PostProcess's depth-aware upsample at half size,
    against the references of the three (linear output, so that the comparison is of light, not code values)."""
    from clfx.passes.postprocess import PostProcessPass

    w, h = 45, 29
    gb, cam = demo_gbuffer(runtime, w, h)
    s = _settings(ssgi_enabled=False, ssr_half_resolution=True, ssr_max_steps=48, ssr_thickness=0.4, ssr_stride=1.5,
                  ssr_max_distance=20.0, bilateral_separable=False)
    inputs = {k: gb[k] for k in ("scene_color", "depth", "normals")}
    out, _ = run_passes(runtime, [SsrPass(s, cam), SsrBlurPass(s), PostProcessPass(s, dither_bits=0, linear=True)],
                        inputs, outputs=("ssr_raw", "ssr", "output"))
    hw, hh = (w + 1) // 2, (h + 1) // 2
    assert out["ssr"].shape == (hh, hw, 4)
    blur = ref.bilateral(out["ssr_raw"], gb["depth"], gb["normals"], 3, depth_k=0.05, depth_hard=True, normal_pow=16,
                         mode=2)
    np.testing.assert_allclose(out["ssr"], blur, rtol=1e-5, atol=1e-5)
    # linear output: docs/conventions.md steps 1-3 (and exposure 0): c + (r - c) a, r the depth-aware upsample of ssr
    r = ref.depth_aware_upsample(out["ssr"], gb["depth"], s.background_depth)
    lit = ~ref.is_sky(gb["depth"], s.background_depth)[..., None]
    a = np.where(lit, np.clip(r[..., 3:4] * s.ssr_intensity, 0.0, 1.0), 0.0)
    c = gb["scene_color"][..., :3].astype(np.float64)
    np.testing.assert_allclose(out["output"][..., :3], c + (r[..., :3] - c) * a, rtol=1e-4, atol=1e-4)
    assert out["ssr"][..., 3].max() > 0.1


def test_ssr_falls_back_to_the_environment_map(runtime):
    gb, dcam = demo_gbuffer(runtime, 53, 31)
    rng = np.random.default_rng(5)
    env = rng.uniform(0, 3, (16, 32, 4)).astype(np.float32)  # a lat-long map, 2:1
    s = _settings(ssr_max_steps=48, ssr_thickness=0.4, ssr_stride=1.5, ssr_max_distance=20.0)
    g = RenderGraph()
    for name, ch in (("scene_color", 4), ("depth", 1), ("normals", 4)):
        g.add_input(name, channels=ch)
    g.add_input("environment", channels=4, size=(32, 16))
    g.add_input("reflectivity", channels=1)
    g.add_pass(SsrPass(s, dcam))
    g.add_output("ssr_raw")
    out = g.compile(runtime, 53, 31).execute({**{k: gb[k] for k in ("scene_color", "depth", "normals")},
                                              "environment": env, "reflectivity": gb["depth"] * 0})["ssr_raw"]
    want = ref.ssr(gb["scene_color"], gb["depth"], gb["normals"], cam4(dcam), 48, 1.5, 20.0, 0.4, s.ssr_fade_start,
                   s.ssr_fade_end, env=env, c2w=dcam.c2w_array())
    assert _frac_off(out, want, 2e-3) <= 0.02
    surface = np.isfinite(gb["depth"]) & (gb["depth"] < 1e9)
    assert (out[..., 3][surface] > 0.99).mean() > 0.9  # a reflection everywhere the camera sees a surface
    assert ((want[..., 3] == 1) & (out[..., 3] == 1)).any()


def test_ssr_reads_only_inside_the_frame(runtime):
    """Reflections that leave the frame find nothing: the wall above the frame is not in the buffers,
    and every reported hit is a pixel inside the frame."""
    w, h = 48, 32
    cam = Camera.from_fov(w, h, 40.0)
    cam = Camera(w, h, cam.fx, cam.fy, cam.cx, -4.0)  # principal point above the frame: only floor is seen
    depth, normals = plane_gbuffer(w, h, cam4(cam), [((0, 1, 0), 1.0)])
    color = np.ones((h, w, 4), np.float32)
    s = _settings(ssr_max_steps=512, ssr_max_distance=1e4, ssr_thickness=3.0)
    out, _ = run_passes(runtime, [SsrPass(s, cam)], {"scene_color": color, "depth": depth, "normals": normals},
                        outputs=("ssr_raw",))
    np.testing.assert_array_equal(out["ssr_raw"], 0.0)
    # a mirror room: every hit is a pixel of this frame
    color2, depth2, normals2, cam2 = _mirror_room(40, 30)
    out2, _ = run_passes(runtime, [SsrPass(s, cam2)], {"scene_color": color2, "depth": depth2, "normals": normals2},
                         outputs=("ssr_raw",))
    hit = (out2["ssr_raw"][..., 3] > 0) & (out2["ssr_raw"][..., 2] > 0)  # (hits on the wall: its colour decodes)
    b = out2["ssr_raw"][..., 2][hit]
    hx = out2["ssr_raw"][..., 0][hit] / b * 40 - 0.5
    hy = out2["ssr_raw"][..., 1][hit] / b * 30 - 0.5
    assert hit.sum() > 50 and hx.min() >= -1e-4 and hx.max() <= 39 + 1e-4 and hy.min() >= -1e-4 and \
        hy.max() <= 29 + 1e-4


def test_ssr_sky_and_back_faces_give_nothing(runtime):
    color, depth, normals, cam = _mirror_room(40, 30)
    depth[:4] = np.inf
    normals[:4] = 0
    normals_flipped = normals.copy()
    wall = normals[..., 2] > 0.5
    normals_flipped[wall] *= -1  # the wall faces away: every floor ray would hit its back
    s = _settings(ssr_max_steps=256)
    out, _ = run_passes(runtime, [SsrPass(s, cam), SsrBlurPass(s)],
                        {"scene_color": color, "depth": depth, "normals": normals_flipped}, outputs=("ssr_raw", "ssr"))
    assert not np.any(out["ssr_raw"][~wall][..., 3] > 0)
    np.testing.assert_array_equal(out["ssr"][:4], 0.0)


def test_ssr_blur_matches_reference_and_respects_depth_steps(runtime):
    gb, cam = demo_gbuffer(runtime, 45, 29)
    rng = np.random.default_rng(5)
    raw = rng.uniform(0, 2, (29, 45, 4)).astype(np.float32)
    raw[..., 3] = rng.uniform(0, 1, (29, 45)) * (rng.uniform(size=(29, 45)) > 0.3)
    s = _settings(bilateral_separable=False)  # the square blur (tests/test_bilateral.py: the separable one)
    out, _ = run_passes(runtime, [SsrBlurPass(s)], {"ssr_raw": raw, "depth": gb["depth"], "normals": gb["normals"]},
                        outputs=("ssr",))
    want = ref.bilateral(raw, gb["depth"], gb["normals"], 3, depth_k=0.05, depth_hard=True, normal_pow=16, mode=2)
    np.testing.assert_allclose(out["ssr"], want, rtol=1e-5, atol=1e-5)
    # a depth step: the near half's reflections never pick up the far half's colour
    h, w = 21, 33
    depth = np.full((h, w), 10.0, np.float32)
    depth[:, : w // 2] = 2.0
    normals = np.zeros((h, w, 4), np.float32)
    normals[..., 2] = 1
    raw = np.zeros((h, w, 4), np.float32)
    raw[:, : w // 2] = (1, 0, 0, 1)
    raw[:, w // 2:] = (0, 0, 1, 1)
    out, _ = run_passes(runtime, [SsrBlurPass(s)], {"ssr_raw": raw, "depth": depth, "normals": normals},
                        outputs=("ssr",))
    np.testing.assert_array_equal(out["ssr"], raw)


@pytest.mark.parametrize("separable", [True, False])
def test_the_ssr_blur_keeps_misses_missed(runtime, separable):
    """A pixel whose own ray found nothing keeps confidence 0 among hits (the blur smooths reflections, it does not
    spread them past their edge: that made false hits); its hit neighbours keep theirs."""
    h, w = 21, 33
    depth = np.full((h, w), 10.0, np.float32)
    normals = np.zeros((h, w, 4), np.float32)
    normals[..., 2] = 1
    raw = np.zeros((h, w, 4), np.float32)
    raw[..., :3], raw[..., 3] = 0.5, 1.0
    raw[8:13, 15:18, 3] = 0.0  # a hole of misses
    s = _settings(bilateral_separable=separable)
    out, _ = run_passes(runtime, [SsrBlurPass(s)], {"ssr_raw": raw, "depth": depth, "normals": normals},
                        outputs=("ssr",))
    conf = out["ssr"][..., 3]
    assert conf[8:13, 15:18].max() == 0.0
    assert conf[7, 16] > 0.5 and conf[10, 14] > 0.5 and conf[0, 0] == pytest.approx(1.0)


def test_ssgi_and_ssr_are_deterministic(runtime):
    gb, cam = demo_gbuffer(runtime, 40, 24)
    s = _settings()
    passes = lambda: [SsgiPass(s, cam), SsgiBlurPass(s), SsrPass(s, cam), SsrBlurPass(s)]  # noqa: E731
    inp = {k: gb[k] for k in ("scene_color", "depth", "normals")}
    a, _ = run_passes(runtime, passes(), inp, outputs=("ssgi", "ssr"))
    b, _ = run_passes(runtime, passes(), inp, outputs=("ssgi", "ssr"))
    for k in ("ssgi", "ssr"):
        np.testing.assert_array_equal(a[k], b[k])


# ------------------------------------------------------------------------------------------- normals
def test_normals_from_depth_match_reference_and_are_exact_on_planes(runtime):
    gb, cam = demo_gbuffer(runtime, 53, 31)
    s = GraphicsSettings()
    out, _ = run_passes(runtime, [NormalsFromDepthPass(s, cam)], {"depth": gb["depth"]}, outputs=("normals",))
    want = ref.normals_from_depth(gb["depth"], cam4(cam))
    np.testing.assert_allclose(out["normals"], want, atol=2e-3)
    # on the demo's planes (floor, walls) away from edges the reconstruction is the true normal
    good = np.sum(out["normals"][..., :3] * gb["normals"][..., :3], axis=-1)
    valid = np.isfinite(gb["depth"]) & (gb["depth"] < 1e9)
    assert np.median(good[valid]) > 0.999
    assert np.mean(good[valid] > 0.99) > 0.8
    # sky stays zero
    np.testing.assert_array_equal(out["normals"][~valid], 0.0)


def test_cli_environment_is_reflected_where_ssr_finds_nothing(tmp_path):
    """clfx process --environment: a bright uniform sky map brightens what reflective surfaces reflect."""
    import subprocess
    import sys

    import OpenImageIO as oiio

    from tests.conftest import shared_file

    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = shared_file("blender-small", "camera.json")
    sky = tmp_path / "sky.exr"
    buf = oiio.ImageBuf(oiio.ImageSpec(32, 16, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, 32, 0, 16), np.full((16, 32, 3), 20.0, np.float32))
    assert buf.write(str(sky))
    refl = tmp_path / "refl.exr"
    rb = oiio.ImageBuf(oiio.ImageSpec(64, 48, 1, oiio.FLOAT))
    rb.set_pixels(oiio.ROI(0, 64, 0, 48), np.full((48, 64, 1), 0.5, np.float32))
    assert rb.write(str(refl))
    base = [sys.executable, "-m", "clfx.cli", "process", str(exr), f"reflectivity={refl}", "--camera", str(cam),
            "--ssr", "--bits", "float"]
    r0 = subprocess.run(base + ["-o", str(tmp_path / "a.exr")], capture_output=True, text=True, timeout=300)
    r1 = subprocess.run(base + ["-o", str(tmp_path / "b.exr"), "--environment", str(sky), "--linear"],
                        capture_output=True, text=True, timeout=300)
    r2 = subprocess.run(base + ["-o", str(tmp_path / "c.exr"), "--linear"], capture_output=True, text=True, timeout=300)
    assert r0.returncode == r1.returncode == r2.returncode == 0, r1.stderr
    with_env = oiio.ImageBuf(str(tmp_path / "b.exr")).get_pixels(oiio.FLOAT)
    without = oiio.ImageBuf(str(tmp_path / "c.exr")).get_pixels(oiio.FLOAT)
    assert (with_env[..., :3] - without[..., :3]).mean() > 0.05  # the sky is reflected
    r = subprocess.run(base + ["-o", str(tmp_path / "d.exr"), "--environment", str(tmp_path / "none.exr")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "none.exr" in r.stderr and not (tmp_path / "d.exr").exists()

"""The reference renderer (reference.cl) against closed forms: the AO of an open floor is 1, the AO of a floor
point at distance x from a wall is 1 - (acos(a) - a sqrt(1 - a^2)) / pi with a = x / d; a mirror floor under
an open sky reflects the sky; a pinhole-sized lens gives the pinhole image (and, for dof_ao, the AO pass); an
open floor seen through any lens has AO 1; a fixed seed gives a fixed image."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.errors import SettingsError
from clfx.graph import RenderGraph
from clfx.passes.demo_scene import DemoScenePass
from clfx.passes.reference import ReferencePass, lens_radius
from clfx.settings import GraphicsSettings


def _render(runtime, passes, w, h):
    g = RenderGraph()
    outs = []
    for p in passes:
        g.add_pass(p)
        outs += [r.name for r in p.writes]
    for o in outs:
        g.add_output(o)
    return g.compile(runtime, w, h).execute()


def _world(gb, cam: Camera) -> np.ndarray:
    """World positions of every pixel from the G-buffer depth (view z = -depth)."""
    h, w = gb["depth"].shape
    y, x = np.mgrid[0:h, 0:w]
    d = gb["depth"].astype(np.float64)
    v = np.stack([(x + 0.5 - cam.cx) / cam.fx * d, -(y + 0.5 - cam.cy) / cam.fy * d, -d, np.ones_like(d)], -1)
    return (v @ cam.c2w_array().astype(np.float64).reshape(4, 4).T)[..., :3]


def _crease_ao(x: np.ndarray, d: float) -> np.ndarray:
    a = np.clip(x / d, 0.0, 1.0)
    return 1.0 - (np.arccos(a) - a * np.sqrt(1.0 - a * a)) / np.pi


def test_ao_of_an_open_floor_is_one(runtime):
    cam = Camera.look_at(48, 32, 30.0, eye=(0.0, 0.6, 2.5), target=(0.0, 0.0, 2.5), up=(0.0, 0.0, -1.0))
    out = _render(runtime, [DemoScenePass(cam), ReferencePass("ao", camera=cam, spp=256)], 48, 32)
    floor = out["object_id"] == 1
    assert floor.mean() > 0.95
    np.testing.assert_array_equal(out["reference"][..., 0][floor], 1.0)


def test_ao_of_a_floor_point_beside_a_wall_has_the_closed_form(runtime):
    cam = Camera.look_at(96, 64, 40.0, eye=(-3.4, 1.6, -3.0), target=(-3.4, 0.0, -3.0), up=(0.0, 0.0, -1.0))
    d = 1.0
    out = _render(runtime, [DemoScenePass(cam), ReferencePass("ao", camera=cam, spp=1024, ao_distance=d)], 96, 64)
    p = _world(out, cam)
    floor = (out["object_id"] == 1) & (np.abs(p[..., 2] + 3.0) < 0.8)
    dist = p[..., 0] + 4.0  # to the left wall at x = -4
    assert floor.sum() > 1000 and dist[floor].min() < 0.05 and dist[floor].max() > 1.0  # the crease and open floor
    want = _crease_ao(dist, d)[floor]
    got = out["reference"][..., 0][floor]
    err = np.abs(got - want)
    assert err.mean() < 0.006 and err.max() < 0.05, (err.mean(), err.max())
    near = dist[floor] < 0.02
    np.testing.assert_allclose(got[near].mean(), 0.5, atol=0.02)  # Cycles: 0.5 in a right-angled crease


def test_a_mirror_floor_under_open_sky_reflects_the_sky(runtime):
    cam = Camera.look_at(64, 48, 40.0, eye=(0.0, 3.0, 3.0), target=(0.0, 0.0, 3.0), up=(0.0, 0.0, -1.0))
    out = _render(runtime, [DemoScenePass(cam), ReferencePass("reflections", camera=cam)], 64, 48)
    p = _world(out, cam)
    eye = np.array([0.0, 3.0, 3.0])
    d = p - eye
    r = d * np.array([1.0, -1.0, 1.0])  # mirrored about the floor's normal
    r /= np.linalg.norm(r, axis=-1, keepdims=True)
    # steep reflections from floor points well away from the spheres, boxes and walls leave the scene
    far = np.ones(p.shape[:2], bool)
    for c in ((-1.3, 1.2), (1.3, -3.0), (3.5, -1.0)):
        far &= np.hypot(p[..., 0] - c[0], p[..., 2] - c[1]) > 1.6
    sel = (out["object_id"] == 1) & (r[..., 1] > np.sin(np.radians(70))) & (np.abs(p[..., 0]) < 2.5) & far
    assert sel.sum() > 200
    up = np.clip(r[..., 1], -1, 1)
    sky = (np.array([0.9, 0.95, 1.0]) + (np.array([0.25, 0.45, 0.9]) - np.array([0.9, 0.95, 1.0]))
           * np.sqrt(np.maximum(up, 0))[..., None]) * 1.2  # sky_radiance of clfx_scene.h
    np.testing.assert_allclose(out["reference"][..., :3][sel], sky[sel], atol=2e-4)
    assert not out["reference"][..., 3][sel].any()  # the sky is never on screen: nothing for SSR to find


def test_a_pinhole_sized_lens_gives_the_pinhole_image(runtime):
    s = GraphicsSettings()
    s.depth_of_field.f_stop = 128.0
    s.depth_of_field.focal_length = 1.0
    pinhole = _render(runtime, [DemoScenePass()], 80, 45)["scene_color"]
    lens = _render(runtime, [ReferencePass("dof", s, spp=4)], 80, 45)["scene_color"]
    assert lens_radius(s, Camera.from_fov(80, 45, 50.0))[0] < 1e-4
    err = np.abs(lens - pinhole)[..., :3].max(axis=-1)
    assert np.median(err) < 1e-4 and (err < 1e-2).mean() > 0.99  # only silhouettes may pick another surface


def test_thin_lens_ao_with_a_pinhole_sized_lens_is_the_ao_pass(runtime):
    s = GraphicsSettings()
    s.depth_of_field.f_stop, s.depth_of_field.focal_length = 128.0, 1.0
    out = _render(runtime, [DemoScenePass()], 80, 45)
    ao = _render(runtime, [ReferencePass("ao", spp=1024)], 80, 45)["reference"]
    lensed = _render(runtime, [ReferencePass("dof_ao", s, spp=1024)], 80, 45)["reference"][..., 0]
    surface = out["object_id"] > 0
    np.testing.assert_array_equal(lensed[~surface], 0.0)  # sky counts 0, as in Cycles' AO pass
    err = np.abs(lensed - ao[..., 0])[surface]
    # two independent 1024-sample estimates: per-pixel sd <= 0.016 each
    assert err.mean() < 0.01 and np.median(err) < 0.012, (err.mean(), np.median(err))


def test_thin_lens_ao_of_an_open_floor_is_one_through_any_aperture(runtime):
    cam = Camera.look_at(48, 32, 30.0, eye=(0.0, 0.6, 2.5), target=(0.0, 0.0, 2.5), up=(0.0, 0.0, -1.0))
    s = GraphicsSettings()
    s.depth_of_field.f_stop, s.depth_of_field.focus_distance = 0.5, 3.0  # focus far behind the floor
    out = _render(runtime, [DemoScenePass(cam), ReferencePass("dof_ao", s, camera=cam, spp=64)], 48, 32)
    assert lens_radius(s, cam)[0] > 0.02  # a wide lens: every pixel is blurred over many pixels
    np.testing.assert_array_equal(out["reference"][..., 0], 1.0)


def test_lens_radius_matches_the_physical_circle_of_confusion():
    s = GraphicsSettings()
    d = s.depth_of_field
    d.f_stop, d.focal_length, d.sensor_height, d.focus_distance = 1.8, 50.0, 24.0, 4.0
    cam = Camera.from_fov(640, 360, 50.0)
    r, focus = lens_radius(s, cam)
    f, sensor, n = 0.05, 0.024, 1.8
    for z in (1.0, 3.0, 9.0):
        screen = cam.fx * r * abs(z - focus) / (z * focus)  # a lens point at radius r moves the point this far
        coc = 0.5 * (f / n) * f * abs(z - focus) / (z * (focus - f)) * 360 / sensor  # dof.cl, physical mode
        assert screen == pytest.approx(coc, rel=1e-9)
    d.focus_distance = 0.01
    with pytest.raises(SettingsError, match="must exceed the focal length"):
        lens_radius(s, cam)


def test_references_are_deterministic_for_a_seed(runtime):
    a = _render(runtime, [ReferencePass("gi", spp=8, seed=3)], 40, 24)["reference"]
    b = _render(runtime, [ReferencePass("gi", spp=8, seed=3)], 40, 24)["reference"]
    c = _render(runtime, [ReferencePass("gi", spp=8, seed=4)], 40, 24)["reference"]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert (a >= 0).all()


def test_bad_reference_settings_are_usage_errors():
    with pytest.raises(SettingsError, match="mode must be one of"):
        ReferencePass("shadows")
    with pytest.raises(SettingsError, match="--spp"):
        ReferencePass("ao", spp=0)


def test_clfx_reference_writes_an_image(tmp_path):
    import subprocess
    import sys

    import OpenImageIO as oiio

    out = tmp_path / "ao.exr"
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "reference", "ao", "-o", str(out), "--size", "32x18",
                        "--spp", "16"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    img = oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT)
    assert img.shape == (18, 32, 4) and 0.0 <= img[..., 0].min() and img[..., 0].max() <= 1.0
    assert (img[..., 3] == 0).any() and (img[..., 3] == 1).any()  # sky and surfaces
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "reference", "shadows", "-o", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "shadows" in r.stderr

"""The screen-space passes in the default chain: configuration errors, culling, real Blender data, the CLI."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.errors import InputError
from clfx.graph import RenderGraph
from clfx.io import read_frame, read_image_file
from clfx.passes import configure_render_graph
from clfx.pipeline import FrameProcessor
from clfx.settings import GraphicsSettings
from tests.conftest import shared_file
from tests.test_ssao import demo_gbuffer


def _all_on(**kw):
    s = GraphicsSettings(ssao_enabled=True, ssgi_enabled=True, ssr_enabled=True)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def test_missing_camera_depth_or_normals_are_clear_errors():
    s = _all_on()
    with pytest.raises(InputError, match="SSAO/SSGI/SSR needs the camera.*--fov"):
        configure_render_graph(RenderGraph(), s, inputs=("scene_color", "depth", "normals"))
    with pytest.raises(InputError, match="needs a depth channel"):
        configure_render_graph(RenderGraph(), s, inputs=("scene_color", "normals"), camera=Camera.from_fov(8, 8, 50))
    with pytest.raises(InputError, match="--reconstruct-normals"):
        configure_render_graph(RenderGraph(), s, inputs=("scene_color", "depth"), camera=Camera.from_fov(8, 8, 50))


def test_disabled_passes_are_culled(runtime):
    s = GraphicsSettings(ssao_enabled=True)
    plan = FrameProcessor(runtime, s).compiled(32, 18, None).plan
    culled = dict(plan.culled)
    for name in ("SsgiPass", "SsgiBlurPass", "SsrPass", "SsrBlurPass"):
        assert culled[name] == "disabled"
    assert "SsaoPass" not in culled and "SsaoBlurPass" not in culled


def test_reconstructed_normals_give_close_ssao(runtime):
    gb, cam = demo_gbuffer(runtime, 64, 36)
    s = _all_on(ssgi_enabled=False, ssr_enabled=False, ssao_radius=0.8, reconstruct_normals=True)
    proc = FrameProcessor(runtime, s)
    with_n = proc.process({k: gb[k] for k in ("scene_color", "depth", "normals")}, camera=cam, capture=("ssao",))
    without = proc.process({k: gb[k] for k in ("scene_color", "depth")}, camera=cam, capture=("ssao", "normals"))
    assert "NormalsFromDepthPass" in proc.compiled(64, 36, ("depth", "scene_color"), cam).plan_text()
    diff = np.abs(with_n.intermediates["ssao"].astype(np.float64) - without.intermediates["ssao"])
    assert np.median(diff) < 0.02 and np.mean(diff < 0.1) > 0.95


def test_blender_projection_matrix_gives_the_intrinsics():
    path = shared_file("blender-small", "camera.json")
    data = json.loads(path.read_text())
    cam = Camera.from_projection(64, 48, data["projection_opengl"])
    intr = data["intrinsics_px"]
    assert cam.fx == pytest.approx(intr["fx"], rel=1e-6) and cam.fy == pytest.approx(intr["fy"], rel=1e-6)
    assert (cam.cx, cam.cy) == pytest.approx((intr["cx"], intr["cy"]), abs=1e-6)
    assert cam.near == pytest.approx(data["clip_start"], rel=1e-5)
    with pytest.raises(InputError, match="not a pinhole perspective"):
        Camera.from_projection(64, 48, np.eye(4))


def _blender_frame():
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = Camera.from_json(shared_file("blender-small", "camera.json"))
    frame = read_frame([str(exr)], camera=cam, require=("color", "depth", "normals"))
    cycles_ao = read_image_file(exr).find(["ViewLayer.Ambient Occlusion.R"])[1][0]
    return frame, cam, cycles_ao


def test_ssao_on_a_blender_render_follows_cycles_ao(runtime):
    """Cycles' own AO (1 m) is ground truth for where occlusion is: clfx's SSAO (radius 1 m) must be darker
    in Cycles' creases (AO < 0.75) than in the open (AO > 0.95). The docs/conventions.md kernel gathers close to the
    point, so it is much lighter than Cycles overall; only the ordering is asserted."""
    frame, cam, cycles = _blender_frame()
    s = _all_on(ssgi_enabled=False, ssr_enabled=False, ssao_radius=1.0, ssao_sample_count=64, ssao_blur_radius=2)
    res = FrameProcessor(runtime, s).process(frame.graph_inputs(), camera=cam, capture=("ssao",))
    v = res.intermediates["ssao"].astype(np.float64)
    hit = np.isfinite(frame.depth)
    crease, open_ = hit & (cycles < 0.75), hit & (cycles > 0.95)
    assert crease.sum() > 100 and open_.sum() > 100
    assert v[crease].mean() < v[open_].mean() - 0.03, (v[crease].mean(), v[open_].mean())
    np.testing.assert_array_equal(v[~hit], 1.0)  # sky


def test_blender_render_mirror_floor_reflects_the_spheres(runtime):
    frame, cam, _ = _blender_frame()
    s = _all_on(ssao_enabled=False, ssgi_enabled=False)
    res = FrameProcessor(runtime, s).process(frame.graph_inputs(), camera=cam, capture=("ssr",))
    ssr = res.intermediates["ssr"]
    floor = np.isfinite(frame.depth) & (frame.normals[..., 1] > 0.9)  # view-space up: the floor
    assert floor.sum() > 200
    assert np.mean(ssr[floor][:, 3] > 0.2) > 0.2  # a good part of the floor finds a reflection
    assert np.all(ssr[~np.isfinite(frame.depth)] == 0)


def _clfx(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "clfx.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_process_needs_a_camera_for_screen_space(tmp_path):
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = shared_file("blender-small", "camera.json")
    r = _clfx("process", str(exr), "-o", str(tmp_path / "a.png"), "--ssao", "--normals-space", "view")
    assert r.returncode == 1 and "needs the camera" in r.stderr and "--fov" in r.stderr
    assert not (tmp_path / "a.png").exists()
    r = _clfx("process", str(exr), "-o", str(tmp_path / "b.png"), "--ssao", "--ssgi", "--ssr", "--camera", str(cam))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b.png").exists()


def test_cli_demo_writes_screen_space_aovs(tmp_path):
    r = _clfx("demo", "-o", str(tmp_path / "d.png"), "--size", "48x27", "--ssao", "--ssr", "--aov", "ssao",
              "--aov", "ssr", "--floor-reflectivity", "0.8")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "d.ssao.exr").exists() and (tmp_path / "d.ssr.exr").exists()  # OUT.AOV.exr
    r = _clfx("demo", "-o", str(tmp_path / "e.png"), "--size", "48x27", "--aov", "ssgi")
    assert r.returncode == 2 and "enabled pass" in r.stderr


def test_reflectivity_from_roughness_and_albedo_roles(tmp_path):
    import OpenImageIO as oiio

    h, w = 6, 8
    spec = oiio.ImageSpec(w, h, 8, oiio.FLOAT)
    spec.channelnames = ("R", "G", "B", "A", "roughness", "albedo.R", "albedo.G", "albedo.B")
    px = np.random.default_rng(0).uniform(0, 1, (h, w, 8)).astype(np.float32)
    out = oiio.ImageOutput.create(str(tmp_path / "f.exr"))
    out.open(str(tmp_path / "f.exr"), spec)
    out.write_image(px)
    out.close()
    f = read_frame([str(tmp_path / "f.exr")])
    np.testing.assert_allclose(f.reflectivity, 1 - px[..., 4], atol=1e-6)
    np.testing.assert_allclose(f.albedo, px[..., 5:8], atol=1e-6)
    assert "1 - roughness" in f.sources["reflectivity"]
    assert set(f.graph_inputs()) == {"scene_color", "reflectivity", "albedo"}

"""Bloom and depth of field in the default chain: order, inputs, the camera's lens, the CLI."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from clfx.camera import Camera
from clfx.errors import InputError
from clfx.graph import RenderGraph
from clfx.io import read_frame
from clfx.passes import configure_render_graph
from clfx.pipeline import FrameProcessor
from clfx.settings import DepthOfField, GraphicsSettings
from tests.conftest import shared_file
from tests.reference import bloom_dof as ref


def test_dof_runs_before_bloom_and_postprocess_reads_its_result(runtime):
    s = GraphicsSettings(bloom_enabled=True)
    s.depth_of_field = DepthOfField.portrait()
    text = FrameProcessor(runtime, s).compiled(64, 36, None).plan_text()
    dof, bloom, post = (text.index(n) for n in ("DepthOfFieldPass", "BloomPass", "PostProcessPass"))
    assert dof < bloom < post
    assert "reads:  scene_color@2" in text.split("BloomPass")[1].split("\n")[1]
    assert "scene_color@2" in text.split("PostProcessPass")[1].split("\n")[1]


def test_dof_needs_depth_unless_tilt_shift():
    s = GraphicsSettings()
    s.depth_of_field.enabled = True
    with pytest.raises(InputError, match="depth of field needs a depth channel.*--tilt-shift"):
        configure_render_graph(RenderGraph(), s, inputs=("scene_color",))
    s.depth_of_field.tilt_shift_enabled = True
    configure_render_graph(RenderGraph(), s, inputs=("scene_color",))


def test_physical_dof_takes_the_lens_from_the_camera_sidecar(runtime):
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = Camera.from_json(shared_file("blender-small", "camera.json"))
    assert cam.focal_length_mm == pytest.approx(35.0)
    frame = read_frame([str(exr)], camera=cam, require=("color", "depth"))
    s = GraphicsSettings()
    s.depth_of_field = DepthOfField(enabled=True, physical=True, focus_distance=4.0, f_stop=1.4, max_blur_radius=20)
    res = FrameProcessor(runtime, s).process(frame.graph_inputs(), camera=cam, capture=("coc",))
    want = ref.coc_physical(frame.depth, 4.0, cam.f_stop or 1.4, cam.focal_length_mm, cam.sensor_height_mm, 48, 20)
    np.testing.assert_allclose(res.intermediates["coc"], want, rtol=1e-5, atol=1e-5)
    assert np.abs(res.intermediates["coc"]).max() > 0.1  # a 64 px tall frame: a fraction of a pixel at f/1.4


def test_cli_demo_bloom_and_dof_with_aovs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "demo", "-o", str(tmp_path / "d.png"), "--size", "64x36",
                        "--bloom", "--dof", "--focus-distance", "4", "--aov", "coc", "--aov", "bloom_mip2",
                        "--aov", "bloom"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for name in ("d.png", "d.coc.exr", "d.bloom_mip2.exr", "d.bloom.exr"):  # OUT.AOV.exr, as process names them
        assert (tmp_path / name).exists(), name
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "demo", "-o", str(tmp_path / "e.png"), "--size", "64x36",
                        "--bloom", "--aov", "bloom_mip9"], capture_output=True, text=True)
    assert r.returncode == 2 and "bloom_mip4" in r.stderr  # the message lists the levels that exist

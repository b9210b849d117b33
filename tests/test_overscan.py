"""Overscan: an input whose data window is larger than its display window is processed whole - the screen-space
passes see beyond the frame - and written as its display window (or whole, with --keep-overscan)."""
from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.camera import Camera
from clfx.graph import RenderGraph
from clfx.io import read_frame, read_image_file, write_image
from clfx.passes.demo_scene import DemoScenePass, demo_camera
from tests.test_batch import clfx

W, H = 128, 96  # the display window
MARGINS = (16, 12, 16, 12)  # left, top, right, bottom: multiples of 4, so the noise tiles line up
CHANNELS = ("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z")


def _gbuffer(runtime, cam: Camera) -> np.ndarray:
    g = RenderGraph()
    g.add_pass(DemoScenePass(camera=cam))
    for n in ("scene_color", "depth", "normals"):
        g.add_output(n)
    out = g.compile(runtime, cam.width, cam.height).execute()
    return np.concatenate([out["scene_color"], out["depth"][..., None], out["normals"][..., :3]], axis=-1)


@pytest.fixture(scope="module")
def frames(runtime, tmp_path_factory):
    """An overscanned EXR (data window 160x120 around a 128x96 display window) and its display window alone."""
    tmp = tmp_path_factory.mktemp("overscan")
    display = demo_camera(W, H)
    px = _gbuffer(runtime, display.overscanned(MARGINS))
    left, top, right, bottom = MARGINS
    windows = ((-left, -top, W + left + right, H + top + bottom), (0, 0, W, H))
    write_image(tmp / "os.exr", px, "float", channel_names=CHANNELS, windows=windows)
    write_image(tmp / "display.exr", px[top:top + H, left:left + W], "float", channel_names=CHANNELS)
    return tmp


def test_an_overscan_is_read_whole_with_its_camera(frames):
    f = read_image_file(frames / "os.exr", overscan=True)
    assert (f.width, f.height, f.margins) == (160, 120, MARGINS)
    assert read_image_file(frames / "os.exr").margins == (0, 0, 0, 0)  # the display window, as before
    cam = Camera.from_fov(W, H, 50.0)
    fr = read_frame([str(frames / "os.exr")], camera=cam, overscan=True)
    assert fr.color.shape == (120, 160, 4) and fr.margins == MARGINS
    assert (fr.camera.width, fr.camera.height, fr.camera.cx, fr.camera.cy) == (160, 120, cam.cx + 16, cam.cy + 12)
    assert fr.camera.fx == cam.fx and fr.display(fr.color).shape == (H, W, 4)
    plain = read_frame([str(frames / "display.exr")], camera=cam)
    np.testing.assert_array_equal(fr.display(fr.color), plain.color)


def _read(path):
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    px = inp.read_image(format="float")
    inp.close()
    return spec, px


def test_the_passes_see_the_overscan_and_the_display_window_is_written(frames):
    common = ("--fov", "50", "--ssao", "--ssao-radius", "0.3", "--linear", "--no-dither")
    for name, src, extra in (("a", "os.exr", ()), ("b", "display.exr", ()), ("c", "os.exr", ("--no-overscan",)),
                             ("d", "os.exr", ("--keep-overscan",))):
        r = clfx("process", frames / src, "-o", frames / f"{name}.exr", *common, *extra)
        assert r.returncode == 0, r.stderr
    (sa, a), (sb, b), (sc, c), (sd, d) = (_read(frames / f"{n}.exr") for n in "abcd")
    assert (sa.width, sa.height, sa.x, sa.y) == (W, H, 0, 0)
    # --no-overscan: the display window alone, as the cropped file (an EXR keeps the input's windows, the
    # overscan empty, as before)
    assert (sc.width, sc.height, sc.x, sc.y) == (160, 120, -16, -12) and not c[:12].any()
    np.testing.assert_array_equal(c[12:12 + H, 16:16 + W], b)
    # the interior, farther from the frame's edges than the AO distance and the blur reach, is the same
    inner = (slice(32, H - 32), slice(32, W - 32))  # (AO distance 0.3 m: at most 21 px here, then the blur)
    assert np.abs(a[inner] - b[inner]).max() <= 2e-3
    # at the edges the passes see what is beyond the frame: occluders there darken, where the cropped file
    # had nothing to see
    band = np.zeros((H, W), bool)
    band[:6], band[-6:], band[:, :6], band[:, -6:] = True, True, True, True
    edge = np.abs(a[..., :3] - b[..., :3]).mean(axis=-1)[band]
    assert edge.mean() > 20 * max(np.abs(a[inner] - b[inner]).mean(), 1e-5) and edge.max() > 0.01
    # --keep-overscan: the whole data window, both windows in the header, the display window as the default's
    assert (sd.width, sd.height, sd.x, sd.y, sd.full_width, sd.full_height) == (160, 120, -16, -12, W, H)
    np.testing.assert_array_equal(d[12:12 + H, 16:16 + W], a)


def test_inputs_with_other_overscans_are_refused(frames, tmp_path):
    px = _read(frames / "display.exr")[1]
    write_image(tmp_path / "n.exr", np.pad(px, ((4, 4), (4, 4), (0, 0))), "float", channel_names=CHANNELS,
                windows=((-4, -4, W + 8, H + 8), (0, 0, W, H)))
    r = clfx("process", f"color={frames / 'os.exr'}", f"depth={tmp_path / 'n.exr'}", "-o", tmp_path / "o.png",
             "--fov", "50", "--ssao")
    assert r.returncode == 1 and "input windows differ" in r.stderr and "--no-overscan" in r.stderr, r.stderr


def test_lens_distortion_reads_the_overscan_through_clfx_process(frames):
    """Barrel distortion's corners read beyond the display window: from the overscan there, black without it."""
    common = ("--lens-distortion", "--lens-k1", "-0.1", "--linear", "--no-dither")  # the corners: 11, 8 px out
    for name, src in (("lens_os", "os.exr"), ("lens_display", "display.exr")):
        r = clfx("process", frames / src, "-o", frames / f"{name}.exr", *common)
        assert r.returncode == 0, r.stderr
    (sa, a), (_, b) = _read(frames / "lens_os.exr"), _read(frames / "lens_display.exr")
    assert (sa.width, sa.height) == (W, H)
    assert b[0, 0, 3] == 0 and a[0, 0, 3] > 0.5  # the corner: black from the display window alone
    inner = (slice(30, H - 30), slice(40, W - 40))  # near the centre both read inside the display window
    assert np.abs(a[inner] - b[inner]).max() <= 2e-3  # (half-float EXRs: 1e-3 apart at 1)

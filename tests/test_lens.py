"""LensDistortionPass against tests/reference/lens.py (float64), plus invariants: identity, round trip,
dispersion, the classic model as Brown-Conrady's radial part, culling, and refused coefficients."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clfx.errors import SettingsError
from clfx.graph import RenderGraph
from clfx.passes.lens import LensDistortionPass
from clfx.settings import GraphicsSettings
from tests.helpers import pythonpath, run_passes
from tests.reference import lens as ref


def _image(w=61, h=37, seed=3):
    """Smooth colour (so that sub-pixel position differences stay small) plus a fine checker in blue."""
    y, x = np.mgrid[0:h, 0:w] + 0.5
    img = np.ones((h, w, 4), np.float32)
    img[..., 0] = 0.5 + 0.4 * np.sin(x / 5.0) * np.cos(y / 7.0)
    img[..., 1] = 0.5 + 0.4 * np.cos((x + y) / 6.0)
    img[..., 2] = ((np.floor(x / 4) + np.floor(y / 4)) % 2).astype(np.float32)
    img[..., 3] = 0.25 + 0.5 * (x / w)
    return img


def _settings(**lens):
    s = GraphicsSettings()
    s.lens.enabled = True
    for k, v in lens.items():
        setattr(s.lens, k, v)
    return s


def _run(runtime, img, s):
    out, _ = run_passes(runtime, [LensDistortionPass(s)], {"scene_color": img}, outputs=("scene_color",))
    return out["scene_color"]


BROWN = {"k1": -0.18, "k2": 0.05, "k3": -0.01, "p1": 0.004, "p2": -0.006}


@pytest.mark.parametrize("direction", ["distort", "undistort"])
@pytest.mark.parametrize("filt", ["bilinear", "bicubic"])
def test_lens_matches_reference(runtime, direction, filt):
    """Tolerance: 2e-3 (float32 positions against float64; the checker's edges move under a sub-pixel shift)
    on 99.5 % of values, 1e-4 in the mean."""
    img = _image()
    s = _settings(direction=direction, filter=filt, **BROWN)
    got = _run(runtime, img, s)
    want = ref.lens_distortion(img, s.lens.coefficients(), undistort=direction == "undistort",
                               bicubic=filt == "bicubic")
    err = np.abs(got - want)
    assert np.mean(err > 2e-3) <= 0.005 and err.mean() <= 1e-4, (err.max(), err.mean())
    assert np.abs(got - img).max() > 0.1  # the model moved the picture


def test_zero_coefficients_leave_the_frame_unchanged(runtime):
    img = _image()
    for filt in ("bilinear", "bicubic"):
        for direction in ("distort", "undistort"):
            got = _run(runtime, img, _settings(direction=direction, filter=filt))
            assert np.abs(got - img).max() <= 1e-5


def test_distort_then_undistort_is_the_identity_inside(runtime):
    """Distorting and undistorting a smooth picture gives it back where neither step reads outside the frame."""
    img = _image(81, 49)
    img[..., 2] = 0.5  # smooth channels only: a resampled checker loses its edges
    s = _settings(k1=-0.1, k2=0.02, p1=0.003)
    s.lens.direction = "distort"
    once = _run(runtime, img, s)
    s.lens.direction = "undistort"
    back = _run(runtime, once, s)
    inner = (slice(8, -8), slice(12, -12))
    assert np.abs(back[inner] - img[inner]).max() < 5e-3


def test_dispersion_moves_red_out_and_blue_in(runtime):
    img = _image()
    s = _settings(k1=-0.1, dispersion=0.05)
    got = _run(runtime, img, s)
    want = ref.lens_distortion(img, s.lens.coefficients(), dispersion=0.05)
    assert np.mean(np.abs(got - want) > 2e-3) <= 0.005
    plain = _run(runtime, img, _settings(k1=-0.1))
    np.testing.assert_allclose(got[..., 1], plain[..., 1], atol=1e-6)  # green as without dispersion
    assert np.abs(got[..., 0] - plain[..., 0]).max() > 0.05 and np.abs(got[..., 2] - plain[..., 2]).max() > 0.05


def test_classic_model_is_the_radial_part_of_brown_conrady(runtime):
    img = _image()
    classic = _run(runtime, img, _settings(model="classic", distortion=-0.12, quartic=0.03, k1=0.5, p1=0.1))
    brown = _run(runtime, img, _settings(k1=-0.12, k2=0.03))
    np.testing.assert_allclose(classic, brown, atol=1e-6)


def test_the_pass_is_culled_when_off(runtime):
    g = RenderGraph()
    g.add_input("scene_color", channels=4)
    g.add_pass(LensDistortionPass(GraphicsSettings()))
    g.add_output("scene_color")
    plan = g.compile(runtime, 8, 8)
    assert "LensDistortionPass" not in [p.name for p in plan.plan.passes]


def test_out_of_range_coefficients_are_refused(tmp_path):
    s = GraphicsSettings()
    with pytest.raises(SettingsError, match="lens.k1|k1"):
        s.lens.k1 = 3.0
    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-c", "import sys; from clfx.cli import main; sys.exit(main())", "demo",
                        "--lens-distortion", "--lens-k1", "5", "-o", str(tmp_path / "never.png")],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=pythonpath(root)))
    assert r.returncode == 2 and "k1 = 5.0 is outside its range [-2, 2]" in r.stderr, r.stderr
    assert not (tmp_path / "never.png").exists()


def test_demo_with_lens_distortion_bends_the_frame(runtime, tmp_path):
    from clfx.pipeline import FrameProcessor

    plain = GraphicsSettings()
    plain.ssao_enabled = True
    bent = GraphicsSettings()
    bent.ssao_enabled = True
    bent.lens.enabled, bent.lens.k1 = True, -0.2
    a = FrameProcessor(runtime, plain, dither_bits=0).demo(64, 36)
    b = FrameProcessor(runtime, bent, dither_bits=0).demo(64, 36)
    assert "LensDistortionPass" in b.pass_times_ms and "LightingCompositePass" in b.pass_times_ms
    assert np.abs(a.image - b.image).max() > 0.05
    np.testing.assert_allclose(a.image[18, 32], b.image[18, 32], atol=2e-3)  # the centre stays


# ------------------------------------------------------------------------------------------------ ST maps
def _identity_map(w, h):
    y, x = np.mgrid[0:h, 0:w] + 0.5
    return np.stack([x / w, 1.0 - y / h], axis=-1).astype(np.float32)


def _stmap_of(runtime, s, w, h, direction=None):
    from clfx.passes.lens import LensStmapPass

    g = RenderGraph()
    g.add_pass(LensStmapPass(s, direction))
    g.add_output("stmap")
    return g.compile(runtime, w, h).execute()["stmap"]


def _apply_map(runtime, img, st, s=None):
    s = s or _settings()
    out, _ = run_passes(runtime, [LensDistortionPass(s, stmap=st)], {"scene_color": img}, outputs=("scene_color",))
    return out["scene_color"]


def test_an_identity_st_map_leaves_the_frame_unchanged(runtime):
    img = _image()
    for filt in ("bilinear", "bicubic"):
        got = _apply_map(runtime, img, _identity_map(61, 37), _settings(filter=filt))
        assert np.abs(got - img).max() <= 1e-5


@pytest.mark.parametrize("direction", ["distort", "undistort"])
def test_the_st_map_of_a_model_is_its_source_positions_and_applies_as_the_model(runtime, direction):
    """The map against the NumPy model (1e-5 of the frame), and applied equal to the model within 1e-3."""
    w, h = 61, 37
    s = _settings(direction=direction, **BROWN)
    st = _stmap_of(runtime, s, w, h)
    y, x = np.mgrid[0:h, 0:w] + 0.5
    radius = np.hypot(w, h) / 2
    qx, qy = (x - w / 2) / radius, (y - h / 2) / radius
    mx, my = (ref.brown if direction == "undistort" else ref.brown_inverse)(qx, qy, *s.lens.coefficients())
    want = np.stack([(w / 2 + mx * radius) / w, 1 - (h / 2 + my * radius) / h], axis=-1)
    assert np.abs(st[..., :2] - want).max() <= 1e-5
    img = _image(w, h)
    assert np.abs(_apply_map(runtime, img, st[..., :2].copy(), s) - _run(runtime, img, s)).max() <= 1e-3


def test_clfx_stmap_writes_both_directions_and_they_undo_each_other(tmp_path, runtime):
    from clfx.passes.lens import load_stmap

    root = Path(__file__).resolve().parents[1]
    fwd, inv = tmp_path / "distort.exr", tmp_path / "undistort.exr"
    r = subprocess.run([sys.executable, "-c", "import sys; from clfx.cli import main; sys.exit(main())", "stmap",
                        "--size", "61x37", "--lens-k1", "-0.18", "--lens-k2", "0.05", "--lens-p1", "0.004", "-o",
                        str(fwd), "--inverse", str(inv)], capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=pythonpath(root)))
    assert r.returncode == 0, r.stderr
    img = _image()
    img[..., 2] = 0.5
    s = _settings(k1=-0.18, k2=0.05, p1=0.004)
    a = _apply_map(runtime, img, load_stmap(str(fwd)), s)
    assert np.abs(a - _run(runtime, img, s)).max() <= 1e-3  # the file keeps float32 positions
    back = _apply_map(runtime, a, load_stmap(str(inv)), s)
    assert np.abs(back[6:-6, 8:-8] - img[6:-6, 8:-8]).max() < 5e-3


def test_bad_st_maps_are_refused_before_anything_is_written(tmp_path):
    import OpenImageIO as oiio

    root = Path(__file__).resolve().parents[1]
    small = _identity_map(32, 18)
    nan = _identity_map(64, 36)
    nan[5, 7, 0] = np.nan
    for name, st in (("small.exr", small), ("nan.exr", nan)):
        rgba = np.concatenate([st, np.zeros_like(st)], axis=-1)
        out = oiio.ImageOutput.create(str(tmp_path / name))
        out.open(str(tmp_path / name), oiio.ImageSpec(st.shape[1], st.shape[0], 4, oiio.FLOAT))
        out.write_image(rgba)
        out.close()
    for name, words in (("small.exr", "the ST map is 32x18; the frame is 64x36"), ("nan.exr", "not finite")):
        target = tmp_path / f"out_{name}.png"
        r = subprocess.run([sys.executable, "-c", "import sys; from clfx.cli import main; sys.exit(main())", "demo",
                            "--size", "64x36", "--stmap", str(tmp_path / name), "-o", str(target)],
                           capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=pythonpath(root)))
        assert r.returncode == 1 and words in r.stderr, (r.returncode, r.stderr)  # bad input: exit 1
        assert not target.exists()


def test_with_an_overscan_the_model_is_the_display_windows_and_reads_the_margins(runtime):
    """A data window 80x50 whose display window is 64x40 at (8, 5): barrel distortion of the display window reads
    the margins at its corners (which stay black without them), centred and normalised on the display window."""
    big = _image(80, 50)
    left, top, right, bottom = 8, 5, 8, 5
    s = _settings(k1=-0.12)  # the display corners read about 5 px left of and 3 px above the display window
    out, _ = run_passes(runtime, [LensDistortionPass(s, margins=(left, top, right, bottom))], {"scene_color": big},
                        outputs=("scene_color",))
    got = out["scene_color"][top:-bottom, left:-right]
    want = ref.lens_distortion(big, s.lens.coefficients(), window=(left, top, 64, 40))[top:-bottom, left:-right]
    err = np.abs(got - want)
    assert np.mean(err > 2e-3) <= 0.005 and err.mean() <= 1e-4
    alone = _run(runtime, np.ascontiguousarray(big[top:-bottom, left:-right]), s)  # no overscan: black corners
    assert alone[0, 0, 3] == 0 and got[0, 0, 3] > 0.2
    # an ST map (the display window's) applied over the data window: the same picture, margins untouched
    st = _stmap_of(runtime, s, 64, 40)[..., :2].copy()
    out, _ = run_passes(runtime, [LensDistortionPass(_settings(), stmap=st, margins=(left, top, right, bottom))],
                        {"scene_color": big}, outputs=("scene_color",))
    assert np.abs(out["scene_color"][top:-bottom, left:-right] - got).max() <= 1e-3
    np.testing.assert_array_equal(out["scene_color"][:top], big[:top])


def test_the_overscan_a_model_needs_is_reported_and_suffices(runtime):
    from clfx.passes.lens import overscan_needed

    s = _settings(k1=-0.12)
    need = overscan_needed(_stmap_of(runtime, s, 64, 40))
    assert need[0] == need[2] and need[1] == need[3] and 3 <= need[0] <= 8 and 2 <= need[1] <= 6, need
    assert overscan_needed(_identity_map(64, 40)) == (0, 0, 0, 0)
    left, top, right, bottom = need
    big = _image(64 + left + right, 40 + top + bottom)
    out, _ = run_passes(runtime, [LensDistortionPass(s, margins=need)], {"scene_color": big}, outputs=("scene_color",))
    assert out["scene_color"][top:-bottom, left:-right, 3].min() > 0.2  # no black: every read inside the data

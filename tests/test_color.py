"""OpenColorIO colour management: input-space matrices, baked display/views, LUT files, metadata, errors.

Accuracy is measured against OCIO's own CPU processor on the built-in configs (tools/ocio_accuracy.py prints
the full table); the kernels are checked against the independent NumPy reference tests/reference/lut.py.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx import color
from clfx.errors import InputError, UsageError
from clfx.graph import RenderGraph
from clfx.passes import ColorSpacePass, PostProcessPass
from clfx.passes.postprocess import color_bake
from clfx.settings import GraphicsSettings, TonemapAlgorithm
from tests.reference import lut as ref_lut
from tests.reference.postprocess import postprocess as ref_postprocess
from tools.ocio_accuracy import ACES13, ACES20, grid, ocio_view, run_postprocess, view_settings

ROOT = Path(__file__).resolve().parent.parent


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "clfx.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


# ---------------------------------------------------------------------------------------------------
# the kernel does what its formula says
# ---------------------------------------------------------------------------------------------------
def test_postprocess_lut_path_matches_numpy_reference(runtime):
    """The whole PostProcess with a baked view (log2 shaper, 3D tetrahedral) and grading vs the NumPy reference."""
    rng = np.random.default_rng(3)
    img = np.ones((9, 23, 4), np.float32)
    img[..., :3] = rng.uniform(0, 1, (9, 23, 3)) ** 3 * 40.0
    img[0, :5, :3] = [[0, 0, 0], [1e-5, 0, 0], [0, 300, 0], [2000, 1, 0], [0.18, 0.18, 0.18]]
    s = view_settings(ACES20, "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)", 17)
    s.color_grading.saturation, s.color_grading.contrast, s.color_grading.exposure = 1.2, 0.9, 0.5
    s.color_grading.dither = False
    g = RenderGraph()
    g.add_input("scene_color")
    g.add_pass(PostProcessPass(s, dither_bits=0))
    g.add_output("output")
    out = g.compile(runtime, 23, 9).execute({"scene_color": img})["output"]
    want = ref_postprocess(img, exposure=0.5, saturation=1.2, contrast=0.9, bake=color_bake(s))
    assert np.abs(out - want).max() < 2e-5


def test_lut_with_matrix_1d_and_3d_matches_reference(runtime, tmp_path):
    """A bake with every stage (matrix + offset, 1D tables, 3D lattice) vs the reference, through PostProcess."""
    rng = np.random.default_rng(4)
    b = color.LutBake(matrix=np.array([[0.5, 0.1, 0.0], [0.0, 0.45, 0.05], [0.02, 0.0, 0.4]]),
                      offset=np.array([0.1, 0.05, 0.0]), lut1d=np.sort(rng.uniform(0, 1, (11, 3)), axis=0),
                      lut3d=rng.uniform(0, 1, (5, 5, 5, 3)))
    img = np.ones((16, 16, 4), np.float32)
    img[..., :3] = rng.uniform(-0.5, 2.5, (16, 16, 3))
    s = GraphicsSettings()
    s.color_grading.dither = False
    from clfx.passes import postprocess as pp

    orig = pp.color_bake
    pp.color_bake = lambda _s: b
    try:
        g = RenderGraph()
        g.add_input("scene_color")
        g.add_pass(PostProcessPass(s, dither_bits=0))
        g.add_output("output")
        out = g.compile(runtime, 16, 16).execute({"scene_color": img})["output"]
    finally:
        pp.color_bake = orig
    want = np.clip(ref_lut.apply(b, img[..., :3]), 0, 1)
    assert np.abs(out[..., :3] - want).max() < 1e-5
    # and the host implementation agrees with the independent reference
    assert np.abs(color.apply_bake(b, img[..., :3]) - ref_lut.apply(b, img[..., :3])).max() < 1e-12


def test_tetrahedral_is_exact_on_nodes_and_on_affine_lattices():
    """Invariants: a lattice of an affine map is reproduced exactly anywhere; nodes give their values."""
    n = 7
    a = np.array([[0.3, -0.2, 0.5], [0.1, 0.9, 0.0], [-0.4, 0.2, 0.7]])
    nodes = color.lattice(n)
    lut = (nodes @ a.T + 0.25).reshape(n, n, n, 3)
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 1, (500, 3))
    assert np.abs(color.tetrahedral(lut, s) - (s @ a.T + 0.25)).max() < 1e-12
    assert np.abs(color.tetrahedral(lut, nodes) - lut.reshape(-1, 3)).max() < 1e-12


# ---------------------------------------------------------------------------------------------------
# against OCIO's CPU processor on the built-in configs
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("config,display,view", [
    (ACES20, "sRGB - Display", "Un-tone-mapped"),
    (ACES20, "Rec.1886 Rec.709 - Display", "Un-tone-mapped"),
    (ACES20, "sRGB - Display", "Video (colorimetric)"),
    (ACES13, "sRGB - Display", "Un-tone-mapped"),
])
def test_non_tonemapping_views_within_1e3_of_ocio(runtime, config, display, view):
    rgb = grid(16)
    got = run_postprocess(runtime, view_settings(config, display, view, 65), rgb)
    d = np.abs(got - ocio_view(config, display, view, rgb))
    assert d.max() <= 1e-3, d.max()


# measured on PoCL with the 24-level grid at 65^3 (README, Colour management): max 0.0088 / 0.047 / 0.0145 /
# 0.019, mean <= 0.0005. The bounds below hold those numbers with a margin; a worse bake fails them.
@pytest.mark.parametrize("config,display,view,max_err,grey_err", [
    (ACES13, "sRGB - Display", "ACES 1.0 - SDR Video", 0.012, 1e-3),
    (ACES13, "Rec.1886 Rec.709 - Display", "ACES 1.0 - SDR Video", 0.06, 2e-3),
    (ACES20, "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)", 0.02, 1e-3),
    (ACES20, "Rec.1886 Rec.709 - Display", "ACES 2.0 - SDR 100 nits (Rec.709)", 0.025, 2e-3),
])
def test_aces_views_against_ocio(runtime, config, display, view, max_err, grey_err):
    rgb = grid(24)
    got = run_postprocess(runtime, view_settings(config, display, view, 65), rgb)
    d = np.abs(got - ocio_view(config, display, view, rgb)).max(axis=1)
    assert d.max() <= max_err and d.mean() <= 6e-4, (d.max(), d.mean())
    greys = np.all(rgb == rgb[:, :1], axis=1)
    assert d[greys].max() <= grey_err  # the tone curve itself (Rec.1886's 1/2.4 power is steep near black)


def test_look_changes_the_result_like_ocio(runtime):
    rgb = grid(10)
    look = "ACES 1.3 Reference Gamut Compression"
    s = view_settings(ACES20, "sRGB - Display", "Un-tone-mapped", 65, look=look)
    got = run_postprocess(runtime, s, rgb)
    want = ocio_view(ACES20, "sRGB - Display", "Un-tone-mapped", rgb, look=look)
    plain = ocio_view(ACES20, "sRGB - Display", "Un-tone-mapped", rgb)
    assert np.abs(want - plain).max() > 0.01  # the look does something on this grid
    assert np.abs(got - want).max() < np.abs(got - plain).max()


def test_input_matrices_equal_ocio(runtime):
    rng = np.random.default_rng(5)
    img = np.ones((8, 8, 4), np.float32)
    img[..., :3] = rng.uniform(0, 4, (8, 8, 3))
    img[..., 3] = rng.uniform(0.2, 1, (8, 8))
    for src in ("ACEScg", "ACES2065-1", "Linear P3-D65", "Linear Rec.2020"):
        s = GraphicsSettings()
        s.color_management.input_colorspace = src
        from tests.helpers import run_passes

        out, _ = run_passes(runtime, [ColorSpacePass(s, "scene_color")], {"scene_color": img},
                            outputs=("scene_color",))
        cfg = color.load_config(None)
        proc = cfg.getProcessor(color.resolve_space(cfg, src), color.resolve_space(cfg, "rec709"))
        want = color._apply(proc, img[..., :3].reshape(-1, 3)).reshape(8, 8, 3)
        assert np.abs(out["scene_color"][..., :3] - want).max() < 1e-5 * 4
        assert np.array_equal(out["scene_color"][..., 3], img[..., 3])


def test_working_space_acescg_gives_the_same_view_as_rec709(runtime):
    """Invariant: the same scene through the same view, worked on in Rec.709 or ACEScg, looks the same."""
    rgb = grid(10, hi=4.0)
    a = run_postprocess(runtime, view_settings(ACES20, "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)", 65),
                        rgb)
    s = view_settings(ACES20, "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)", 65)
    s.color_management.working_space = "acescg"
    m = color.space_matrix("rec709", "acescg")
    b = run_postprocess(runtime, s, (rgb @ m.T).astype(np.float32))
    assert np.abs(a - b).max() < 0.03 and np.abs(a - b).mean() < 1.5e-3  # two bakes, each within ~0.015


# ---------------------------------------------------------------------------------------------------
# LUT files
# ---------------------------------------------------------------------------------------------------
def _write_cube_3d(path: Path, n: int, fn, domain=(0.0, 1.0)):
    lines = ['TITLE "clfx test"', f"LUT_3D_SIZE {n}", f"DOMAIN_MIN {domain[0]} {domain[0]} {domain[0]}",
             f"DOMAIN_MAX {domain[1]} {domain[1]} {domain[1]}"]
    s = np.linspace(0, 1, n)
    for b in s:
        for g in s:
            for r in s:
                lines.append("%.7f %.7f %.7f" % tuple(fn(np.array([r, g, b]))))
    path.write_text("\n".join(lines) + "\n")


def _ocio_file(path, rgb):
    import PyOpenColorIO as ocio

    cfg = ocio.Config.CreateRaw()
    p = cfg.getProcessor(ocio.FileTransform(str(path), interpolation=ocio.INTERP_TETRAHEDRAL))
    return color._apply(p, rgb)


def _lut_round_trip(runtime, path, lo, hi, seed, tetrahedral=True):
    """The Lut tonemapper on random colours in [lo, hi] against OCIO's CPU processor of the same file."""
    s = GraphicsSettings()
    s.color_grading.tonemap_algorithm = TonemapAlgorithm.Lut
    s.color_grading.lut_file = str(path)
    rgb = np.random.default_rng(seed).uniform(lo, hi, (2000, 3)).astype(np.float32)
    got = run_postprocess(runtime, s, rgb)
    if tetrahedral:
        want = _ocio_file(path, rgb)
    else:
        import PyOpenColorIO as ocio

        want = color._apply(ocio.Config.CreateRaw().getProcessor(ocio.FileTransform(str(path))), rgb)
    assert np.abs(got - np.clip(want, 0, 1)).max() < 1e-5
    return s


def test_cube_3d_round_trip(runtime, tmp_path):
    cube = tmp_path / "look.cube"
    _write_cube_3d(cube, 9, lambda c: np.array([c[0] ** 0.5, c[1] ** 2, 0.5 * c[2] + 0.25 * c[0]]), (0.0, 2.0))
    s = _lut_round_trip(runtime, cube, -0.2, 2.4, 6)
    assert color_bake(s).lut3d.shape == (9, 9, 9, 3)  # the file's own lattice, not a resample


def test_cube_1d_with_domain_round_trip(runtime, tmp_path):
    cube = tmp_path / "curve.cube"
    t = np.linspace(0, 1, 33)
    cube.write_text("LUT_1D_SIZE 33\nDOMAIN_MIN 0 0 0\nDOMAIN_MAX 4 4 4\n" +
                    "".join("%.7f %.7f %.7f\n" % (v ** 0.45, v, v * v) for v in t))
    _lut_round_trip(runtime, cube, 0, 5, 7, tetrahedral=False)


def test_spi1d_file_reads_through_ocio(runtime, tmp_path):
    f = tmp_path / "curve.spi1d"
    vals = np.linspace(0, 1, 17) ** 2
    f.write_text("Version 1\nFrom 0.0 2.0\nLength 17\nComponents 1\n{\n" + "".join(f"{v:.7f}\n" for v in vals) + "}\n")
    _lut_round_trip(runtime, f, 0, 2, 8, tetrahedral=False)


def test_malformed_lut_names_file_and_line(tmp_path):
    bad = tmp_path / "bad.cube"
    bad.write_text("LUT_3D_SIZE 2\n0 0 0\n1 x 0\n")
    with pytest.raises(InputError, match=r"bad\.cube line 3"):
        color.bake_file(bad)
    with pytest.raises(InputError, match="no such file"):
        color.bake_file(tmp_path / "missing.cube")


# ---------------------------------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------------------------------
def test_unknown_display_view_look_have_did_you_mean():
    cfg = color.load_config(ACES20)
    with pytest.raises(UsageError, match="did you mean 'sRGB - Display'"):
        color.resolve_view(cfg, "sRGB Display", None, None)
    with pytest.raises(UsageError, match="did you mean 'Un-tone-mapped'"):
        color.resolve_view(cfg, None, "Untonemapped", None)
    with pytest.raises(UsageError, match="did you mean 'ACES 1.3 Reference Gamut Compression'"):
        color.resolve_view(cfg, None, None, "ACES 1.3 Gamut Compression")
    with pytest.raises(UsageError, match="did you mean 'ACEScg'"):
        color.space_matrix("ACEScgg", "rec709")


def test_missing_config_and_non_linear_or_singular_input(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        color.load_config(str(tmp_path / "nope.ocio"))
    with pytest.raises(UsageError, match="not a 3x3 matrix"):
        color.space_matrix("ACEScct", "rec709")
    cfg = tmp_path / "singular.ocio"
    cfg.write_text("""ocio_profile_version: 2
roles:
  default: lin
  scene_linear: lin
displays:
  d:
    - !<View> {name: v, colorspace: lin}
colorspaces:
  - !<ColorSpace>
    name: lin
  - !<ColorSpace>
    name: flat
    from_scene_reference: !<MatrixTransform> {matrix: [1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1]}
""")
    with pytest.raises(UsageError, match="not invertible"):
        color.space_matrix("lin", "flat", str(cfg))


def test_settings_errors():
    from clfx.errors import SettingsError

    s = GraphicsSettings()
    s.color_grading.tonemap_algorithm = TonemapAlgorithm.Lut
    with pytest.raises(SettingsError, match="lut_file"):
        s.validate()
    s.color_grading.lut_file = "x.cube"
    s.color_management.view = "Raw"
    with pytest.raises(SettingsError, match="not both"):
        s.validate()
    with pytest.raises(SettingsError, match="must not be empty"):
        s.color_management.working_space = " "


# ---------------------------------------------------------------------------------------------------
# metadata and the command line
# ---------------------------------------------------------------------------------------------------
def _attrs(path):
    inp = oiio.ImageInput.open(str(path))
    try:
        return {a.name: a.value for a in inp.spec().extra_attribs}
    finally:
        inp.close()


def _gbuffer(path, chromaticities=None, colorspace=None):
    rng = np.random.default_rng(9)
    a = np.ones((12, 16, 4), np.float32)
    a[..., :3] = rng.uniform(0, 3, (12, 16, 3))
    spec = oiio.ImageSpec(16, 12, 4, oiio.FLOAT)
    spec.channelnames = ("R", "G", "B", "A")
    if chromaticities is not None:
        spec.attribute("chromaticities", oiio.TypeDesc("float[8]"), tuple(chromaticities))
    if colorspace is not None:
        spec.attribute("colorspace", colorspace)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(a)
    out.close()
    return a


def _pixels(path):
    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)


def test_cli_view_records_metadata_and_input_space_from_chromaticities(tmp_path):
    src = tmp_path / "ap1.exr"
    _gbuffer(src, chromaticities=color.CHROMATICITIES["lin_ap1_scene"])
    before = src.read_bytes()
    r = _cli("process", str(src), "-o", str(tmp_path / "a.png"), "--view", "ACES 2.0 - SDR 100 nits (Rec.709)",
             "--no-dither")
    assert r.returncode == 0, r.stderr
    m = _attrs(tmp_path / "a.png")
    assert m["clfx:view"] == "ACES 2.0 - SDR 100 nits (Rec.709)" and m["clfx:display"] == "sRGB - Display"
    assert m["clfx:input_colorspace"] == "lin_ap1_scene" and m["clfx:ocio_config"] == "ocio://cg-config-latest"
    # the header's declaration equals saying it on the command line, and differs from ignoring it
    r = _cli("process", str(src), "-o", str(tmp_path / "b.png"), "--view", "ACES 2.0 - SDR 100 nits (Rec.709)",
             "--no-dither", "--input-colorspace", "ACEScg")
    assert r.returncode == 0, r.stderr
    r = _cli("process", str(src), "-o", str(tmp_path / "c.png"), "--view", "ACES 2.0 - SDR 100 nits (Rec.709)",
             "--no-dither", "--input-colorspace", "rec709")
    assert r.returncode == 0, r.stderr
    assert np.array_equal(_pixels(tmp_path / "a.png"), _pixels(tmp_path / "b.png"))
    assert np.abs(_pixels(tmp_path / "a.png") - _pixels(tmp_path / "c.png")).max() > 0.02
    assert src.read_bytes() == before  # the input is never touched


def test_cli_linear_exr_records_its_colour_space(tmp_path):
    src = tmp_path / "in.exr"
    _gbuffer(src)
    r = _cli("process", str(src), "-o", str(tmp_path / "lin.exr"), "--linear", "--working-space", "acescg",
             "--input-colorspace", "rec709")
    assert r.returncode == 0, r.stderr
    m = _attrs(tmp_path / "lin.exr")
    assert m["colorspace"] == "ACEScg"
    assert np.allclose(m["chromaticities"], color.CHROMATICITIES["lin_ap1_scene"], atol=1e-6)


def test_cli_colour_errors_are_one_line(tmp_path):
    src = tmp_path / "in.exr"
    _gbuffer(src)
    out = tmp_path / "o.png"
    cases = [(["--view", "ACES 2.0"], 2, "did you mean"), (["--display", "sRGB"], 2, "did you mean"),
             (["--ocio-config", str(tmp_path / "none.ocio"), "--view", "Raw"], 1, "no such file"),
             # a config named on purpose and missing fails even when no display or view would use it
             (["--ocio-config", str(tmp_path / "none.ocio")], 1, "no such file"),
             (["--ocio-config", "ocio://nonexistent"], 1, "OCIO config ocio://nonexistent"),
             (["--input-colorspace", "ACEScct"], 2, "not a 3x3 matrix"),
             (["--look", "ACES 1.3 Reference Gamut"], 2, "did you mean"),
             (["--tonemap", "Lut", "--lut", str(tmp_path / "none.cube")], 1, "no such file")]
    for args, code, text in cases:
        r = _cli("process", str(src), "-o", str(out), *args)
        assert r.returncode == code, (args, r.stderr)
        errs = [ln for ln in r.stderr.splitlines() if "error" in ln]
        assert len(errs) == 1 and text in errs[0], (args, r.stderr)
        assert not out.exists()


def test_cli_ocio_list_and_io_colorspace(tmp_path):
    r = _cli("ocio", "--list", "--ocio-config", ACES13)
    assert r.returncode == 0 and "ACES 1.0 - SDR Video" in r.stdout and "ACEScg" in r.stdout
    src = tmp_path / "in.exr"
    _gbuffer(src)
    (tmp_path / "clfx.toml").write_text('[io]\ncolorspace = "ACEScg"\n')
    r = _cli("process", str(src), "-o", str(tmp_path / "o.png"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _attrs(tmp_path / "o.png")["clfx:input_colorspace"] == "ACEScg"


def test_spi3d_round_trip(runtime, tmp_path):
    n = 5
    f = tmp_path / "look.spi3d"
    rows = [f"{r} {g} {b} {(r / (n - 1)) ** 2:.7f} {g / (n - 1):.7f} {0.5 * b / (n - 1) + 0.1:.7f}"
            for r in range(n) for g in range(n) for b in range(n)]
    f.write_text(f"SPILUT 1.0\n3 3\n{n} {n} {n}\n" + "\n".join(rows) + "\n")
    _lut_round_trip(runtime, f, 0, 1, 10)


def test_files_are_read_before_planning_and_once_per_change(runtime, tmp_path, monkeypatch):
    """A LUT file the settings name is read when the frame processor prepares the chain, once while it stays
    the same (three frames: one read); the passes receive what was read, so planning never opens it; an edited
    file is read again when the chain is next prepared."""
    import clfx.passes.postprocess as pp
    from clfx.pipeline import FrameProcessor
    from clfx.settings import GraphicsSettings, TonemapAlgorithm

    cube = tmp_path / "look.cube"
    _write_cube_3d(cube, 5, lambda c: np.array([c[0] ** 0.5, c[1], c[2]]), (0.0, 1.0))
    reads = []
    real = pp.color_bake
    monkeypatch.setattr(pp, "color_bake", lambda s: reads.append(1) or real(s))
    s = GraphicsSettings()
    s.color_grading.tonemap_algorithm, s.color_grading.lut_file = TonemapAlgorithm.Lut, str(cube)
    proc = FrameProcessor(runtime, s, dither_bits=0)
    for _ in range(3):
        proc.demo(48, 27)
    assert len(reads) == 1
    graph = proc.make_plan(48, 27, None)  # planning again: the files come from what was read
    assert graph is not None and len(reads) == 1
    import os
    import time
    _write_cube_3d(cube, 5, lambda c: np.array([c[0], c[1] ** 0.5, c[2]]), (0.0, 1.0))
    os.utime(cube, ns=(time.time_ns() + 10**9, time.time_ns() + 10**9))
    assert proc.chain_files().bake is not None and len(reads) == 2

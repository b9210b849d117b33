"""Cryptomatte: the sample files of the Cryptomatte project (V-Ray, Arnold from Houdini, a sidecar manifest,
special characters), read from the shared test data; the kernel's matte against an independent NumPy decode
(its own MurmurHash3) for every manifest name; name selection; header cameras as each renderer writes them;
data windows kept; crafted failures, each one line naming the layer."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx import cryptomatte as cm
from clfx.camera import Camera
from clfx.errors import InputError, UsageError
from clfx.graph import RenderGraph
from clfx.io import read_frame, read_image_file, write_image
from clfx.passes.cryptomatte import CryptomattePass
from tests.conftest import _DEVICES, shared_file
from tests.reference import cryptomatte as ref

SAMPLES = ("cornellBox_CryptoWildcard.0001.exr", "multichannel.exr", "sidecar_manifest.exr", "special_chars.exr")
LAYERS = {"cornellBox_CryptoWildcard.0001.exr": {"uCryptoWildcard": 7}, "sidecar_manifest.exr": {"crypto_asset": 8},
          "multichannel.exr": {"crypto_asset": 2, "crypto_material": 4, "crypto_object": 407},
          "special_chars.exr": {"special_chars": 4}}
VRAY = "cornellBox_CryptoWildcard.0001.exr"


def _sample(name: str) -> str:
    return str(shared_file("cryptomatte", name))


def _layers(name: str) -> list[cm.CryptoLayer]:
    f = read_image_file(_sample(name))
    return cm.layers_from_header(f.attrs, f.channel_names(), f.path)


def _ranks(name: str, layer: str) -> np.ndarray:
    return read_frame([_sample(name)], matte=("*",), matte_layer=layer, require=()).cryptomatte


def _kernel_matte(runtime, ranks: np.ndarray, ids) -> np.ndarray:
    n, h, w, _c = ranks.shape
    g = RenderGraph()
    g.add_input("cryptomatte", channels=4, planes=n)
    g.add_pass(CryptomattePass(ids, n))
    g.add_output("selection_mask")
    out = g.compile(runtime, w, h).execute({"cryptomatte": ranks.reshape(n * h, w, 4)})["selection_mask"]
    return np.asarray(out).reshape(h, w)


def clfx(*args, cwd=None):
    env = dict(os.environ)
    if _DEVICES:
        env["CLFX_DEVICE"] = _DEVICES[0][0].selector
    return subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


# ------------------------------------------------------------------------------------------- layers
@pytest.mark.parametrize("name", SAMPLES)
def test_every_sample_lists_its_layers_and_names(name):
    layers = _layers(name)
    assert {lay.name: len(lay.manifest or {}) for lay in layers} == LAYERS[name]
    assert all(lay.problem is None and len(lay.ranks) == 3 for lay in layers)
    text = clfx("info", _sample(name)).stdout
    for lay in layers:
        assert f"cryptomatte layer {lay.name}: 3 ranks" in text
        for n, bits in list(lay.manifest.items())[:20]:
            assert f"      {n}  {bits:08x}" in text


@pytest.mark.parametrize("name", SAMPLES)
def test_the_manifests_hold_the_hashes_of_their_names(name):
    """Every manifest entry is the specification's id of its name (our reference's own MurmurHash3)."""
    for lay in _layers(name):
        assert {n: ref.name_id(n) for n in lay.manifest} == lay.manifest


@pytest.mark.parametrize("name", SAMPLES)
def test_the_kernel_matte_of_every_name_is_the_reference_decode(runtime, name):
    worst, mattes = 0.0, 0
    for lay in _layers(name):
        ranks = _ranks(name, lay.name)
        covered = np.zeros(ranks.shape[1:3])
        for n, bits in lay.manifest.items():
            got = _kernel_matte(runtime, ranks, [bits])
            want = ref.matte(ranks, [n])
            worst = max(worst, float(np.abs(got - want).max()))
            covered += want
            mattes += 1
        # and the selection of several names at once is their sum
        some = list(lay.manifest)[:3]
        np.testing.assert_allclose(_kernel_matte(runtime, ranks, [lay.manifest[n] for n in some]),
                                   ref.matte(ranks, some), atol=1e-6)
        assert covered.max() <= 1.0 + 1e-3 and covered.sum() > 0
    assert mattes == sum(LAYERS[name].values()) and worst <= 1e-6, worst


@pytest.mark.parametrize("name", SAMPLES)
def test_process_with_bloom_works_on_every_sample(tmp_path, name):
    r = clfx("process", _sample(name), "-o", tmp_path / "out.png", "--bloom")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.png").stat().st_size > 100


# ------------------------------------------------------------------------------------------- selection
def test_names_patterns_escapes_and_did_you_mean():
    (lay,) = _layers(VRAY)
    assert set(cm.select(lay, ["sphere_?_2"])) == {"sphere_?_2"}  # an exact name, though it holds a ?
    assert set(cm.select(lay, ["has_*_asterisk"])) == {"has_*_asterisk"}  # exact wins over the pattern
    assert set(cm.select(lay, [r"has_\*_asterisk*"])) == {"has_*_asterisk"}  # an escaped *: the literal character
    assert set(cm.select(lay, ["has_?_asterisk"])) == {"has_*_asterisk", "has_n_asterisk"}
    assert set(cm.select(lay, ["rect_*"])) == {"rect_[_top", "rect_][_bot"}  # [ ] are plain characters
    assert set(cm.select(lay, ["Rect_*, sphere*"])) == {"Rect_[]_right", "Rect_]_left", "sphere_?_2"}
    with pytest.raises(cm.CryptomatteError, match=r"'spere_\?_2' matches no name of the manifest \(did you mean "
                                                   r"'sphere_\?_2'\?\)"):
        cm.select(lay, ["spere_?_2"])
    (special,) = _layers("special_chars.exr")
    assert set(cm.select(special, ["name, with, comma"])) == {"name, with, comma"}  # the whole text is a name
    assert set(cm.select(special, [r"name\, with\, comma, равнина"])) == {"name, with, comma", "равнина"}
    assert set(cm.select(special, ['name containing a "quote"  '])) == {'name containing a "quote"  '}


def test_matte_from_toml_and_the_python_api(tmp_path):
    from clfx.config import load_config

    (tmp_path / "clfx.toml").write_text('[graphics]\nmatte = ["ball_asset"]\nmatte_layer = "crypto_asset"\n')
    s = load_config(cwd=tmp_path, env={}).settings
    assert s.matte == ("ball_asset",) and s.matte_layer == "crypto_asset"
    f = read_frame([_sample("multichannel.exr")], matte=s.matte, matte_layer=s.matte_layer)
    assert f.matte == {"ball_asset": 0x79B62F5E} and "cryptomatte" in f.graph_inputs()
    with pytest.raises(cm.CryptomatteError, match="no Cryptomatte layer 'crypto_assets' \\(did you mean "
                                                   "'crypto_asset'\\?\\)"):
        read_frame([_sample("multichannel.exr")], matte=("x",), matte_layer="crypto_assets")


@pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")
def test_the_outline_of_one_name_is_drawn_where_its_coverage_is(tmp_path):
    """--matte NAME --outline on the V-Ray frame: the outline lies in a ring around the name's matte (from the
    reference decode) and nowhere else; --aov selection_mask writes the matte."""
    args = [_sample(VRAY), "--color", "diffuse", "--matte", "sphere_?_2", "--no-dither"]
    r = clfx("process", *args, "-o", tmp_path / "plain.exr", "--linear")
    r2 = clfx("process", *args, "-o", tmp_path / "lined.png", "--outline", "--outline-width", "3",
              "--aov", "selection_mask", "--aov-files", "separate")
    r3 = clfx("process", *args, "-o", tmp_path / "plain.png")
    assert r.returncode == r2.returncode == r3.returncode == 0, r.stderr + r2.stderr + r3.stderr
    ranks = _ranks(VRAY, "uCryptoWildcard")
    want = ref.matte(ranks, ["sphere_?_2"])
    mask = oiio.ImageBuf(str(tmp_path / "lined.selection_mask.exr")).get_pixels(oiio.FLOAT)[..., 0]
    assert np.abs(mask - want).max() < 1e-3  # stored as half
    lined = oiio.ImageBuf(str(tmp_path / "lined.png")).get_pixels(oiio.FLOAT)
    plain = oiio.ImageBuf(str(tmp_path / "plain.png")).get_pixels(oiio.FLOAT)
    drawn = np.abs(lined - plain).max(axis=-1) > 0.02
    inside = want > 0.5
    ring = _dilate(inside, 4) & ~inside
    assert drawn.sum() > 100 and not (drawn & ~ring).any() and not (drawn & inside).any()
    assert (drawn & ring).sum() / ring.sum() > 0.5


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


# ------------------------------------------------------------------------------------------- header cameras
def test_the_vray_camera_is_read_by_vray_conventions():
    """V-Ray's worldtocamera is right-handed with y down and z forward: the camera stands at (0, -20, 5) in
    V-Ray's Z-up world (Maya's (0, 5, 20)), looks along +Y at the box, world +Z is up on screen, and its field of
    view is cameraFov, 54.43 degrees across the 960 px display window."""
    f = read_image_file(_sample(VRAY))
    cam = Camera.from_header(f.attrs, 960, 540, "vray")
    assert cam.header_convention.startswith("V-Ray: worldToCamera, right-handed, x right, y down, z forward")
    w2v = cam.world_to_view
    centre = -w2v[:3, :3].T @ w2v[:3, 3]
    np.testing.assert_allclose(centre, [0.0, -20.0, 5.0], atol=1e-6)
    np.testing.assert_allclose(w2v[:3, :3].T @ [0, 0, -1], [0, 1, 0], atol=1e-6)  # looks along +Y
    np.testing.assert_allclose(w2v[:3, :3].T @ [0, 1, 0], [0, 0, 1], atol=1e-6)  # screen up is world +Z
    assert cam.fx == pytest.approx(480.0 / np.tan(np.radians(54.432220458984375 / 2)))
    # the normals element agrees: the floor faces up on screen, the back wall faces the camera
    frame = read_frame([_sample(VRAY)], camera_from_header=True, require=("color", "normals"))
    n = frame.normals
    assert n[530, 480, 1] > 0.9 and n[270, 480, 2] > 0.99 and n[270, 175, 0] > 0.9  # floor, back wall, left wall
    assert "V-Ray camera" in frame.sources["normals"]


def test_arnold_cameras_from_houdini_are_read_by_arnold_conventions():
    f = read_image_file(_sample("multichannel.exr"))
    cam = Camera.from_header(f.attrs, 128, 128, "arnold")
    assert cam.header_convention.startswith("Arnold: worldToCamera, left-handed")
    assert cam.fx == pytest.approx(64.0 / np.tan(np.radians(45.00004196166992 / 2)))
    w2v = cam.world_to_view
    centre = -w2v[:3, :3].T @ w2v[:3, 3]
    look = w2v[:3, :3].T @ [0, 0, -1]
    assert np.dot(look, -centre / np.linalg.norm(centre)) > 0.99  # it looks at the origin, where the objects are


def _crafted(path, attrs: dict, channels=("R", "G", "B", "A"), data=None, dtype="float"):
    h, w = 8, 8
    px = np.zeros((h, w, len(channels)), np.float32) if data is None else data
    spec = oiio.ImageSpec(w, h, len(channels), dtype)
    spec.channelnames = tuple(channels)
    for k, v in attrs.items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(px)
    out.close()
    return str(path)


def test_a_header_camera_that_cannot_be_read_warns_unless_a_pass_needs_it(tmp_path):
    mirror = (2.0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1)  # a scale: no rotation in any convention
    path = _crafted(tmp_path / "a.exr", {"arnold/version": "Arnold 7", "CameraFov": 40.0})
    spec_attrs = {"arnold/version": "Arnold 7", "CameraFov": 40.0}
    buf = oiio.ImageBuf(path)
    buf.specmod().attribute("worldToCamera", oiio.TypeDesc("matrix"), mirror)
    for k, v in spec_attrs.items():
        buf.specmod().attribute(k, v)
    buf.write(path)
    r = clfx("process", path, "-o", tmp_path / "o.png", "--bloom")
    assert r.returncode == 0, r.stderr
    warnings = [ln for ln in r.stderr.splitlines() if "its camera is not used" in ln]
    assert len(warnings) == 1 and "worldToCamera" in warnings[0]
    depth = _crafted(tmp_path / "d.exr", {}, channels=("Z",), data=np.full((8, 8, 1), 2.0, np.float32))
    r = clfx("process", f"color={path}", f"depth={depth}", "-o", tmp_path / "o2.png", "--ssao",
             "--reconstruct-normals")
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()[-1:]) == 1
    last = r.stderr.strip().splitlines()[-1]
    assert "worldToCamera" in last and "--camera cam.json, --fov DEGREES" in last


# ------------------------------------------------------------------------------------------- windows
@pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")
def test_an_exr_output_keeps_the_data_window_of_the_input(tmp_path):
    r = clfx("process", _sample(VRAY), "-o", tmp_path / "o.exr", "--bloom")
    assert r.returncode == 0, r.stderr
    spec = oiio.ImageInput.open(str(tmp_path / "o.exr")).spec()
    assert (spec.x, spec.y, spec.width, spec.height) == (167, 0, 626, 540)
    assert (spec.full_x, spec.full_y, spec.full_width, spec.full_height) == (0, 0, 960, 540)
    # overscan: a data window larger than the display window is processed whole and written as the display
    # window; --keep-overscan writes all of it (both windows in the header); --no-overscan reads the display
    # window alone and keeps the input's windows, the outside empty, as before
    w, h = 16, 10
    src = oiio.ImageSpec(w + 8, h + 4, 4, "float")
    src.x, src.y, src.full_x, src.full_y, src.full_width, src.full_height = -4, -2, 0, 0, w, h
    px = np.full((h + 4, w + 8, 4), 0.5, np.float32)
    out = oiio.ImageOutput.create(str(tmp_path / "over.exr"))
    assert out.open(str(tmp_path / "over.exr"), src)
    out.write_image(px)
    out.close()
    runs = {"": (0, 0, w, h), "--keep-overscan": (-4, -2, w + 8, h + 4), "--no-overscan": (-4, -2, w + 8, h + 4)}
    for flag, window in runs.items():
        r = clfx("process", tmp_path / "over.exr", "-o", tmp_path / "over_out.exr", "--linear", *([flag] if flag else []))
        assert r.returncode == 0, r.stderr
        back = oiio.ImageInput.open(str(tmp_path / "over_out.exr"))
        s = back.spec()
        assert (s.x, s.y, s.width, s.height, s.full_width, s.full_height) == (*window, w, h), flag
        got = back.read_image(0, 0, 0, 4, "float")
        back.close()
        inside = got[2:2 + h, 4:4 + w] if window != (0, 0, w, h) else got
        assert np.all(inside[..., 3] == 0.5), flag
        if flag == "--keep-overscan":
            assert np.all(got[..., 3] == 0.5)  # the overscan processed too
        elif flag == "--no-overscan":
            assert got[0, 0, 3] == 0 and got[-1, -1, 3] == 0
    # the display-window pixels of the V-Ray frame outside its data window are empty (alpha 0)
    f = read_frame([_sample(VRAY)])
    assert np.all(f.color[:, :167, 3] == 0) and np.all(f.color[:, 167 + 626:, 3] == 0)


# ------------------------------------------------------------------------------------------- failures
def _crypto_file(path, **changes):
    """A 8x8 file with one layer 'ob' of one rank holding the id of 'cube' at coverage 1 (changes: attributes to
    set or drop, or 'nan' to put a NaN id in a pixel, 'ranks': False for no rank channels)."""
    bits = ref.name_id("cube")
    px = np.zeros((8, 8, 8), np.float32)
    px[..., 0:3] = 0.2
    px[..., 3] = 1.0
    px[..., 4] = np.array([bits], np.uint32).view(np.float32)[0]
    px[..., 5] = 1.0
    if changes.pop("nan", False):
        px[3, 3, 4] = np.nan
    attrs = {"cryptomatte/abc1234/name": "ob", "cryptomatte/abc1234/hash": "MurmurHash3_32",
             "cryptomatte/abc1234/conversion": "uint32_to_float32",
             "cryptomatte/abc1234/manifest": f'{{"cube":"{bits:08x}"}}'}
    ranks = changes.pop("ranks", True)
    for k, v in changes.items():
        key = f"cryptomatte/abc1234/{k}"
        if v is None:
            attrs.pop(key)
        else:
            attrs[key] = v
    chans = ("R", "G", "B", "A") + (("ob00.R", "ob00.G", "ob00.B", "ob00.A") if ranks else ("x.R", "x.G", "x.B", "x.A"))
    return _crafted(path, attrs, chans, px)


@pytest.mark.parametrize("changes, words", [
    ({"manifest": None}, "no manifest"),
    ({"hash": "md5"}, "hash 'md5' is not MurmurHash3_32"),
    ({"conversion": "uint32_to_float16"}, "conversion 'uint32_to_float16' is not uint32_to_float32"),
    ({"ranks": False}, "no rank channels (ob00.R/G/B/A...)"),
    ({"nan": True}, "rank channel ob00.R holds non-finite ids"),
    ({"manifest": "{not json"}, "manifest: not valid JSON"),
])
def test_crafted_failures_are_one_line_naming_the_layer(tmp_path, changes, words):
    path = _crypto_file(tmp_path / "bad.exr", **changes)
    with pytest.raises(InputError) as exc:
        read_frame([path], matte=("cube",))
    assert words in str(exc.value) and "Cryptomatte layer 'ob'" in str(exc.value) and "\n" not in str(exc.value)
    r = clfx("process", path, "-o", tmp_path / "o.png", "--matte", "cube", "--outline")
    assert r.returncode == 1 and r.stderr.strip().splitlines()[-1].startswith("clfx: error: "), r.stderr
    assert words in r.stderr and not (tmp_path / "o.png").exists()


def test_a_good_crafted_file_and_half_ids_are_refused(tmp_path):
    good = read_frame([_crypto_file(tmp_path / "good.exr")], matte=("cub?",))
    assert good.matte == {"cube": ref.name_id("cube")} and good.cryptomatte.shape == (1, 8, 8, 4)
    half = _crypto_file(tmp_path / "half.exr")
    buf = oiio.ImageBuf(half)
    buf.write(str(tmp_path / "half16.exr"), "half")
    with pytest.raises(cm.CryptomatteError, match="not stored as 32-bit float"):
        read_frame([str(tmp_path / "half16.exr")], matte=("cube",))
    # --matte with a mask: the matte is the selection mask, so one of them
    write_image(tmp_path / "m.png", np.ones((8, 8, 1), np.float32), 8)
    with pytest.raises(UsageError, match="give --matte or a mask"):
        read_frame([str(tmp_path / "good.exr"), f"mask={tmp_path / 'm.png'}"], matte=("cube",))

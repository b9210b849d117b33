"""Frame I/O: round trips, Blender multipart EXR, data windows, channel errors, NaN policy, hostile files."""
from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.camera import Camera
from clfx.errors import InputError
from clfx.io import read_frame, read_image_file, write_image
from tests.conftest import SHARED_DATA, shared_file


def _write_exr(path, arrays: dict[str, np.ndarray], fmt=oiio.FLOAT, window=None):
    names = list(arrays)
    data = np.stack([arrays[n] for n in names], axis=-1).astype(np.float32)
    h, w = data.shape[:2]
    spec = oiio.ImageSpec(w, h, len(names), fmt)
    spec.channelnames = tuple(names)
    if window:
        spec.x, spec.y, spec.full_width, spec.full_height = window
        spec.full_x = spec.full_y = 0
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(data)
    out.close()


@pytest.mark.parametrize("ext,bits,tol", [(".exr", "float", 0), (".exr", "half", 1e-3), (".png", 8, 0.5 / 255),
                                          (".png", 16, 0.5 / 65535), (".tif", 16, 0.5 / 65535)])
def test_write_read_round_trip(tmp_path, ext, bits, tol):
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 1, (23, 37, 4)).astype(np.float32)
    # the values as each file stores them: EXR associated, PNG/TIFF unassociated (no conversion either way)
    path = write_image(tmp_path / f"out{ext}", img, bits, alpha="associated" if ext == ".exr" else "unassociated")
    back = read_image_file(path).parts[0]
    got = np.stack([back.channels[c] for c in "RGBA"], axis=-1)
    np.testing.assert_allclose(got, img, atol=tol + 1e-7, rtol=0)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_png_colour_is_decoded_from_srgb(tmp_path):
    img = np.full((4, 5, 4), 0.5, dtype=np.float32)
    path = write_image(tmp_path / "c.png", img, 8, alpha="unassociated")  # stored as given: 128 everywhere
    f = read_frame(str(path))
    v = round(0.5 * 255) / 255
    # sRGB-decoded, then premultiplied by the file's (unassociated) alpha
    np.testing.assert_allclose(f.color[..., 0], ((v + 0.055) / 1.055) ** 2.4 * v, atol=1e-6)
    np.testing.assert_allclose(f.color[..., 3], v, atol=1e-7)


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "frame.png"
    good = np.full((4, 4, 4), 0.25, np.float32)
    write_image(path, good, 8)
    before = path.read_bytes()
    real = oiio.ImageOutput

    class Broken:
        @staticmethod
        def create(name):
            out = real.create(name)

            class W:
                def open(self, *a):
                    return out.open(*a)

                def write_image(self, data):
                    out.write_image(data[:1])  # partial data, then a failure
                    return False

                def close(self):
                    out.close()

                def geterror(self):
                    return "disk full (simulated)"
            return W()

    monkeypatch.setattr("clfx.io.oiio.ImageOutput", Broken)
    with pytest.raises(InputError, match="disk full"):
        write_image(path, np.zeros((4, 4, 4), np.float32), 8)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["frame.png"]


def test_blender_multipart_with_camera():
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam_path = shared_file("blender-small", "camera.json")
    cam = Camera.from_json(cam_path, 64, 48)
    meta = json.loads(cam_path.read_text())
    assert cam.fx == pytest.approx(meta["intrinsics_px"]["fx"]) and cam.cy == pytest.approx(24.0)
    f = read_frame(str(exr), camera=cam, require=("color", "depth", "normals"))
    assert f.sources["color"].endswith("ViewLayer.Combined.A") and "world space" in f.sources["normals"]
    # world normals rotated into view space: compare with the raw world normals through world_to_camera
    raw = read_image_file(exr)
    part = next(p for p in raw.parts if "ViewLayer.Normal.X" in p.channels)
    nw = np.stack([part.channels[f"ViewLayer.Normal.{c}"] for c in "XYZ"], axis=-1)
    r = np.asarray(meta["world_to_camera"])[:3, :3]
    np.testing.assert_allclose(f.normals, nw @ r.T, atol=1e-6)
    # floor pixels (world normal +Z) face the camera in view space (+Z towards the camera)
    floor = np.isclose(nw[..., 2], 1.0, atol=1e-3)
    assert floor.sum() > 100 and np.all(f.normals[floor][:, 2] > 0.1)
    # depth: camera-axis distance; floor depth matches the analytic plane z = 0 through the camera model
    j, i = 40, 32
    ray = np.array([(i + 0.5 - cam.cx) / cam.fx, -(j + 0.5 - cam.cy) / cam.fy, -1.0])
    c2w = np.asarray(meta["camera_to_world"])
    d_world = c2w[:3, :3] @ ray
    t = -c2w[2, 3] / d_world[2]
    assert f.depth[j, i] == pytest.approx(t, rel=1e-4)
    assert np.all(f.depth[0, 32:] >= 1e9)  # top right is sky (Blender writes 1e10); the side wall is top left


def test_world_normals_without_camera():
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    with pytest.raises(InputError, match="need the camera's world-to-camera matrix"):
        read_frame(str(exr), require=("color", "normals"))
    f = read_frame(str(exr))  # no pass needs normals: skipped with a warning
    assert f.normals is None and f.depth is not None


def test_data_window_placed_in_display_window(tmp_path):
    p = tmp_path / "dw.exr"
    ones = np.ones((3, 4))
    _write_exr(p, {"R": ones * 2, "G": ones, "B": ones, "A": ones, "Z": ones * 5}, window=(2, 1, 7, 6))
    f = read_frame(str(p))
    assert (f.width, f.height) == (7, 6)
    assert np.all(f.color[1:4, 2:6, 0] == 2.0) and f.color[0, 0, 0] == 0 and f.color[5, 6, 3] == 0
    assert np.all(f.depth[1:4, 2:6] == 5.0) and np.isinf(f.depth[0, 0])


def test_real_data_window_file():
    f = read_frame(str(shared_file("exr-real", "rgbaz.exr")))
    assert (f.width, f.height) == (40, 40) and f.depth is not None
    # the 38x38 data window sits at (0, 0) of the 40x40 display window: the last 2 rows/columns are empty
    assert np.all(f.color[38:, :, 3] == 0) and np.all(f.color[:, 38:, 3] == 0)
    assert np.all(np.isinf(f.depth[38:, :])) and np.isfinite(f.depth[:38, :38]).all()


def test_missing_channel_and_size_mismatch(tmp_path):
    p = tmp_path / "c.exr"
    _write_exr(p, {"R": np.ones((4, 4)), "G": np.ones((4, 4)), "B": np.ones((4, 4))})
    with pytest.raises(InputError, match=r"no depth channel found \(e.g. depth=z.exr or --depth NAME\); "
                                         r"channels available: .*c.exr: R, G, B"):
        read_frame(str(p), require=("color", "depth"))
    # the missing role's message says the way out
    with pytest.raises(InputError, match=r"no normals channel found \(.*--reconstruct-normals to derive them"):
        read_frame(str(p), require=("color", "normals"))
    with pytest.raises(InputError, match=r"no channel 'beauty' found for color"):
        read_frame(str(p), color="beauty")
    z = tmp_path / "z.exr"
    _write_exr(z, {"Z": np.ones((5, 4))})
    with pytest.raises(InputError, match=r"input sizes differ: .*c.exr is 4x4 but .*z.exr is 4x5"):
        read_frame([str(p), str(z)])


def test_roles_from_several_files(tmp_path):
    c, z, n = tmp_path / "c.exr", tmp_path / "z.exr", tmp_path / "n.exr"
    _write_exr(c, {"R": np.ones((4, 4)), "G": np.ones((4, 4)), "B": np.ones((4, 4))})
    _write_exr(z, {"Y": np.full((4, 4), 3.0)})
    _write_exr(n, {"R": np.zeros((4, 4)), "G": np.zeros((4, 4)), "B": np.ones((4, 4))})
    f = read_frame([str(c), f"depth={z}", f"normals={n}"])
    assert np.all(f.depth == 3.0) and np.all(f.normals[..., 2] == 1.0)


def test_nonfinite_colour_policy():
    bad = shared_file("exr-damaged", "bad.exr")
    with pytest.raises(InputError, match=r"2 pixel\(s\) with NaN or Inf"):
        read_frame(str(bad))
    f = read_frame(str(bad), nonfinite="repair")
    assert np.all(np.isfinite(f.color)) and f.color.max() == 65504.0


DAMAGED = sorted(p.name for p in (SHARED_DATA / "exr-damaged").glob("*") if p.name != "bad.exr") \
    if (SHARED_DATA / "exr-damaged").is_dir() else []


@pytest.mark.parametrize("name", DAMAGED)
def test_hostile_files_fail_cleanly(name):
    with pytest.raises(InputError) as exc:
        read_frame(str(SHARED_DATA / "exr-damaged" / name))
    assert name in str(exc.value)
    assert "\n" not in str(exc.value)  # OpenImageIO's multi-line messages are joined into one line


def test_camera_validation(tmp_path):
    p = tmp_path / "cam.json"
    p.write_text(json.dumps({"resolution": [64, 48], "fov_vertical_deg": 40,
                             "world_to_camera": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}))
    with pytest.raises(InputError, match="not a proper rotation"):
        Camera.from_json(p)
    p.write_text(json.dumps({"resolution": [64, 48]}))
    with pytest.raises(InputError, match="no intrinsics"):
        Camera.from_json(p)
    p.write_text(json.dumps({"resolution": [64, 48], "focal_length_mm": 35, "sensor_width_mm": 36}))
    cam = Camera.from_json(p, 128, 96)
    assert cam.fx == pytest.approx(35 / 36 * 128)
    with pytest.raises(InputError, match="different aspect ratio"):
        Camera.from_json(p, 100, 100)
    assert Camera.from_fov(100, 50, 60).fov_y_deg == pytest.approx(60)

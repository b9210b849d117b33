"""Property tests (hypothesis) of everything that parses user input: image files (random bytes, and valid
EXR/PNG/TIFF files with bytes flipped or cut), camera sidecars, header cameras, config files, settings, frame
ranges and memory sizes. Every failure must be clfx's InputError or SettingsError (UsageError) with a one-line
message; no other exception may escape."""
from __future__ import annotations

import json
import os
import string

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clfx.camera import Camera
from clfx.config import load_config, parse_memory_size
from clfx.errors import ClfxError, InputError, SettingsError, UsageError
from clfx.io import read_frame, write_image
from clfx.sequence import parse_frames
from clfx.settings import GraphicsSettings, iter_fields

#: examples per property (CLFX_FUZZ_EXAMPLES=2000 for a long local run; CI uses the default)
FUZZ = settings(max_examples=int(os.environ.get("CLFX_FUZZ_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _clean_failure(fn, allowed=(InputError, UsageError)):
    """Run fn: it may succeed; if it fails, with an allowed clfx error whose message is one line."""
    try:
        return fn()
    except allowed as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, repr(msg)
        return exc
    except ClfxError as exc:  # another clfx error class is a wrong classification
        raise AssertionError(f"{type(exc).__name__} where {allowed} was expected: {exc}") from exc


# -- image files ------------------------------------------------------------------------------------------------
def _valid_file(tmp_path, ext: str) -> bytes:
    rng = np.random.default_rng(0)
    p = tmp_path / f"valid{ext}"
    write_image(p, rng.uniform(0, 1, (6, 9, 4)).astype(np.float32), "half" if ext == ".exr" else 8)
    return p.read_bytes()


@FUZZ
@given(data=st.binary(max_size=2048), ext=st.sampled_from([".exr", ".png", ".tif", ".jpg", ".hdr"]))
def test_random_bytes_never_escape_as_another_exception(tmp_path, data, ext):
    p = tmp_path / f"f{ext}"
    p.write_bytes(data)
    _clean_failure(lambda: read_frame(str(p)))


@FUZZ
@given(ext=st.sampled_from([".exr", ".png", ".tif"]), cut=st.floats(0.0, 1.0),
       flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=8))
def test_damaged_valid_files_fail_cleanly_or_read(tmp_path, ext, cut, flips):
    data = bytearray(_valid_file(tmp_path, ext))
    for where, xor in flips:
        data[int(where * (len(data) - 1))] ^= xor
    data = data[: max(1, int(cut * len(data)))] if cut < 1.0 else data
    p = tmp_path / f"damaged{ext}"
    p.write_bytes(bytes(data))
    res = _clean_failure(lambda: read_frame(str(p), nonfinite="repair"))
    if not isinstance(res, Exception):
        assert res.color.shape[2] == 4 and np.isfinite(res.color).all()


# -- camera sidecars and header cameras -----------------------------------------------------------------------
JSON = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=8),
                    lambda kids: st.lists(kids, max_size=5) | st.dictionaries(st.text(max_size=12), kids, max_size=6),
                    max_leaves=30)
CAMERA_KEYS = ["resolution", "fov_vertical_deg", "fov_horizontal_deg", "intrinsics_px", "fx", "fy", "cx", "cy",
               "focal_length_mm", "sensor_width_mm", "sensor_height_mm", "sensor_fit", "world_to_camera",
               "camera_to_world", "convention", "projection_opengl", "shift_x", "principal_point", "clip_start",
               "f_stop", "focus_distance", "dof", "camera_angle_x", "transform_matrix"]
NUMBERS = st.floats(-1e6, 1e6) | st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, 1e300]) | st.integers(-10, 10000)
MATRIX = st.lists(st.lists(NUMBERS, min_size=0, max_size=5), min_size=0, max_size=5)
CAMERA = st.dictionaries(st.sampled_from(CAMERA_KEYS), NUMBERS | MATRIX | JSON | st.lists(NUMBERS, max_size=4),
                         max_size=8)


@FUZZ
@given(doc=CAMERA | JSON)
def test_camera_json_of_any_shape_fails_cleanly(tmp_path, doc):
    p = tmp_path / "cam.json"
    p.write_text(json.dumps(doc))
    res = _clean_failure(lambda: Camera.from_json(p, 64, 48))
    if isinstance(res, Camera):
        assert np.isfinite([res.fx, res.fy, res.cx, res.cy]).all() and res.fx > 0 and res.fy > 0


@FUZZ
@given(data=st.binary(max_size=512))
def test_camera_file_bytes_fail_cleanly(tmp_path, data):
    p = tmp_path / "cam.json"
    p.write_bytes(data)
    _clean_failure(lambda: Camera.from_json(p, 64, 48))


@FUZZ
@given(attrs=st.dictionaries(st.sampled_from(["worldToCamera", "worldToNDC", "worldtoscreen", "cameraFov",
                                              "cameraTransform", "cameraNearClip", "camerafov"]),
                             NUMBERS | st.lists(NUMBERS, max_size=17) | st.text(max_size=6), max_size=4))
def test_header_cameras_fail_cleanly(attrs):
    res = _clean_failure(lambda: Camera.from_header(attrs, 64, 48, "fuzz header"))
    assert res is None or isinstance(res, (Camera, Exception))


# -- configuration, settings, frame ranges, sizes --------------------------------------------------------------
TOML_TEXT = st.text(alphabet=string.printable, max_size=300)
TOML_DOCS = st.lists(st.sampled_from([
    "[graphics]", "[io]", "[graphics.color_grading]", "[graphics.depth_of_field]", "[other]", "bloom_intensity = 2",
    "bloom_intensity = 'x'", "ssao_radius = -1", "tonemap_algorithm = 'AgX'", "tonemap_algorithm = 'Nope'",
    "io_threads = 0", "io_threads = 'many'", "max_memory = '1x'", "max_memory = 4", "exposure = inf", "exposure = nan",
    "graphics = 3", "io = [1]", "nonfinite = 'repair'", "devices = [1, 2]", "aov = 'ssao'", "x = [[[[", "skip_missing = 2",
]), max_size=8).map("\n".join)


@FUZZ
@given(text=TOML_TEXT | TOML_DOCS)
def test_config_files_fail_cleanly(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    _clean_failure(lambda: load_config(str(p), cwd=tmp_path, env={}), allowed=(SettingsError,))


@FUZZ
@given(data=st.binary(max_size=256))
def test_config_bytes_fail_cleanly(tmp_path, data):
    p = tmp_path / "c.toml"
    p.write_bytes(data)
    _clean_failure(lambda: load_config(str(p), cwd=tmp_path, env={}), allowed=(SettingsError,))


SETTING_NAMES = [dotted for dotted, _f, _o in iter_fields()]


@FUZZ
@given(key=st.sampled_from(SETTING_NAMES) | st.text(max_size=20), value=JSON | NUMBERS)
def test_any_setting_value_fails_cleanly(key, value):
    s = GraphicsSettings()
    _clean_failure(lambda: (s.set_path(key, value), s.validate()), allowed=(SettingsError,))


@FUZZ
@given(env=st.dictionaries(st.sampled_from(["CLFX_BLOOM_INTENSITY", "CLFX_SSAO_ENABLED", "CLFX_IO_IO_THREADS",
                                            "CLFX_COLOR_GRADING__EXPOSURE", "CLFX_NOPE", "CLFX_IO_MAX_MEMORY"]),
                           st.text(alphabet=string.printable, max_size=10), max_size=3))
def test_environment_layers_fail_cleanly(tmp_path, env):
    _clean_failure(lambda: load_config(None, cwd=tmp_path, env=env), allowed=(SettingsError,))


@FUZZ
@given(spec=st.text(alphabet="0123456789-x,:@# ", max_size=24) | st.text(max_size=12))
def test_frame_ranges_parse_or_fail_cleanly(spec):
    res = _clean_failure(lambda: parse_frames(spec), allowed=(SettingsError,))
    if isinstance(res, list):
        assert res and len(res) == len(set(res))


@FUZZ
@given(value=st.text(max_size=12) | NUMBERS | st.booleans())
def test_memory_sizes_parse_or_fail_cleanly(value):
    res = _clean_failure(lambda: parse_memory_size(value), allowed=(SettingsError,))
    if isinstance(res, int):
        assert res >= 1 << 20


def test_a_known_good_camera_still_reads(tmp_path):
    """The fuzzers above must not pass just because everything fails."""
    p = tmp_path / "cam.json"
    p.write_text(json.dumps({"resolution": [64, 48], "fov_vertical_deg": 40}))
    assert isinstance(_clean_failure(lambda: Camera.from_json(p)), Camera)

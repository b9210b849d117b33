"""The frame processor: sequences, resume, skip-missing, atomic writes, several devices, presets, header
cameras, config layers, AOVs, JSON lines and exit codes."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from clfx.camera import Camera
from clfx.errors import InputError, SettingsError
from clfx.graph import RenderGraph
from clfx.io import write_image
from clfx.passes.demo_scene import DemoScenePass, demo_camera
from clfx.presets import convert_depth
from clfx.sequence import Pattern, has_frame_token, parse_frames
from clfx.settings import tomllib
from tests.conftest import shared_file

W, H = 48, 27


@pytest.fixture(scope="module")
def gbuffer():
    from clfx.device import Runtime

    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("scene_color", "depth", "normals"):
        g.add_output(n)
    return g.compile(Runtime.create("cpu"), W, H).execute()


def _write_frame(path, gb, frame):
    """One single-part EXR: R G B A (colour scaled a little per frame), Z, normals.X/Y/Z (view space)."""
    c = gb["scene_color"].copy()
    c[..., :3] *= 1.0 + 0.01 * frame
    d = np.where(gb["depth"] >= 1e9, 1e10, gb["depth"])
    px = np.concatenate([c, d[..., None], gb["normals"][..., :3]], axis=-1)
    write_image(path, px, "float", channel_names=("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z"))


@pytest.fixture
def sequence(tmp_path, gbuffer):
    src = tmp_path / "in"
    src.mkdir()
    for f in range(1, 6):
        _write_frame(src / f"shot.{f:04d}.exr", gbuffer, f)
    (tmp_path / "out").mkdir()
    return tmp_path


def clfx(*args, cwd=None, env=None):
    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=e)


# ------------------------------------------------------------------------------------------- parsing
def test_frame_ranges_and_patterns(tmp_path):
    assert parse_frames("1001-1010x3") == [1001, 1004, 1007, 1010]
    assert parse_frames("3,4,10-12") == [3, 4, 10, 11, 12]
    assert parse_frames("7") == [7]
    assert parse_frames("5-1") == [5, 4, 3, 2, 1]
    with pytest.raises(SettingsError, match="not a frame range"):
        parse_frames("a-b")
    assert Pattern("x/in.%04d.exr").path(7) == "x/in.0007.exr"
    assert Pattern("x/in.####.exr").path(7) == "x/in.0007.exr"  # nuke/blender: one digit per #
    assert Pattern("x/in.#.exr", "oiio").path(7) == "x/in.0007.exr"  # oiiotool: # = 4 digits
    assert Pattern("x/in.#.exr").path(7) == "x/in.7.exr"
    assert Pattern("x/in.@@@.exr").path(7) == "x/in.007.exr"
    assert has_frame_token("a.%04d.exr") and not has_frame_token("a.exr")
    with pytest.raises(SettingsError, match="exactly one frame token"):
        Pattern("a.%04d.%04d.exr")


# --------------------------------------------------------------------------------------- sequences
def test_sequence_run_json_lines_and_outputs(sequence):
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", sequence / "out/shot.%04d.png", "--frames", "1-5x2",
             "--fov", "50", "--ssao", "--json")
    assert r.returncode == 0, r.stderr
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert sorted(x["frame"] for x in lines) == [1, 3, 5]  # lines come as frames finish
    for x in lines:
        assert x["status"] == "ok" and Path(x["output"]).is_file()
        assert {"decode_ms", "process_ms", "encode_ms", "timings_ms", "device"} <= set(x)
        assert "SsaoPass" in x["timings_ms"]
    assert not (sequence / "out/shot.0002.png").exists()
    assert "\r" not in r.stderr  # no progress bar when stderr is not a terminal


def test_skip_existing_resumes_and_leaves_finished_frames(sequence):
    out = sequence / "out"
    first = clfx("process", sequence / "in/shot.%04d.exr", "-o", out / "shot.%04d.png", "--frames", "1-2")
    assert first.returncode == 0, first.stderr
    stamp = {f: (out / f"shot.{f:04d}.png").stat().st_mtime_ns for f in (1, 2)}
    time.sleep(0.02)
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", out / "shot.%04d.png", "--frames", "1-5",
             "--skip-existing", "--json")
    assert r.returncode == 0, r.stderr
    status = {json.loads(x)["frame"]: json.loads(x)["status"] for x in r.stdout.splitlines()}
    assert status == {1: "exists", 2: "exists", 3: "ok", 4: "ok", 5: "ok"}
    assert all((out / f"shot.{f:04d}.png").stat().st_mtime_ns == stamp[f] for f in (1, 2))


def test_missing_frames_fail_or_are_skipped_with_exit_3(sequence):
    (sequence / "in/shot.0003.exr").unlink()
    args = ["process", sequence / "in/shot.%04d.exr", "-o", sequence / "out/s.%04d.png", "--frames", "1-5", "--json"]
    r = clfx(*args)
    assert r.returncode == 1
    assert any(json.loads(x)["status"] == "failed" and json.loads(x)["frame"] == 3 for x in r.stdout.splitlines())
    r = clfx(*args, "--skip-missing")
    assert r.returncode == 3, r.stderr
    status = {json.loads(x)["frame"]: json.loads(x)["status"] for x in r.stdout.splitlines()}
    assert status == {1: "ok", 2: "ok", 3: "skipped", 4: "ok", 5: "ok"}
    assert "no such file" in next(json.loads(x)["error"] for x in r.stdout.splitlines() if json.loads(x)["frame"] == 3)


def test_usage_errors_for_tokens_and_frames(sequence):
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", sequence / "out/x.png", "--frames", "1-3")
    assert r.returncode == 2 and "no frame token" in r.stderr  # usage errors, as the README's exit codes say
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", sequence / "out/x.%04d.png")
    assert r.returncode == 2 and "give --frames" in r.stderr


def test_killed_run_leaves_no_partial_file_under_a_final_name(sequence, gbuffer):
    """SIGKILL a run while it writes; every file under a final name is a complete image, and a rerun with
    --skip-existing finishes the rest."""
    for f in range(6, 30):
        _write_frame(sequence / f"in/shot.{f:04d}.exr", gbuffer, f)
    out = sequence / "out"
    args = [sys.executable, "-m", "clfx.cli", "-q", "process", str(sequence / "in/shot.%04d.exr"), "-o",
            str(out / "shot.%04d.exr"), "--frames", "1-29", "--bits", "float", "--json", "--aov", "ssao", "--ssao",
            "--fov", "50"]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.readline()  # the first frame is done: the run is in the middle of the sequence
    p.send_signal(signal.SIGKILL)
    p.wait()
    finals = sorted(out.glob("shot.*.exr"))
    beauties = [f for f in finals if ".aovs." not in f.name]
    assert 1 <= len(beauties) < 29
    for f in finals:
        buf = oiio.ImageBuf(str(f))
        assert buf.spec().width == W and buf.spec().height == H and not buf.has_error, f
        assert buf.get_pixels(oiio.FLOAT).shape[:2] == (H, W)
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", out / "shot.%04d.exr", "--frames", "1-29", "--bits",
             "float", "--skip-existing", "--aov", "ssao", "--ssao", "--fov", "50")
    assert r.returncode == 0, r.stderr
    assert len([f for f in out.glob("shot.*.exr") if ".aovs." not in f.name]) == 29


def test_two_devices_give_the_same_frames_as_one(sequence):
    common = [sequence / "in/shot.%04d.exr", "--frames", "1-5", "--fov", "50", "--ssao", "--bloom", "--film-grain",
              "0.2", "--bits", "float"]
    one = clfx("process", common[0], "-o", sequence / "out/one.%04d.exr", *common[1:], "--devices", "cpu")
    two = clfx("process", common[0], "-o", sequence / "out/two.%04d.exr", *common[1:], "--devices", "cpu,cpu",
               "--json")
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    assert len({json.loads(x)["device"] for x in two.stdout.splitlines()}) == 2  # both contexts took frames
    for f in range(1, 6):
        a = oiio.ImageBuf(str(sequence / f"out/one.{f:04d}.exr")).get_pixels(oiio.FLOAT)
        b = oiio.ImageBuf(str(sequence / f"out/two.{f:04d}.exr")).get_pixels(oiio.FLOAT)
        np.testing.assert_array_equal(a, b)


def test_aov_layers_contact_sheet_and_linear_output(sequence):
    out = sequence / "out"
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", out / "lin.%04d.exr", "--frames", "1-2", "--fov", "50",
             "--ssao", "--bloom", "--dof", "--aov", "ssao,bloom", "--aov", "coc", "--contact-sheet",
             out / "sheet.png", "--linear")
    assert r.returncode == 0, r.stderr
    spec = oiio.ImageInput.open(str(out / "lin.0001.aovs.exr")).spec()
    assert set(spec.channelnames) >= {"ssao.Y", "bloom.R", "bloom.A", "coc.Y"}
    assert (spec.width, spec.height) == (W, H)
    lin = oiio.ImageBuf(str(out / "lin.0001.exr")).get_pixels(oiio.FLOAT)
    assert lin[..., :3].max() > 1.5  # scene-linear: the emissive sphere is not tonemapped
    assert (out / "sheet.png").is_file() and oiio.ImageBuf(str(out / "sheet.png")).spec().width >= 4 * W
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", out / "sep.%04d.png", "--frames", "1", "--fov", "50",
             "--ssao", "--aov", "ssao", "--aov-files", "separate")
    assert r.returncode == 0 and (out / "sep.0001.ssao.exr").is_file()
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", out / "x.%04d.png", "--frames", "1", "--aov", "bogus")
    assert r.returncode == 2 and "--aov bogus: neither a G-buffer input nor written by this chain" in r.stderr
    assert not (out / "x.0001.png").exists()  # refused before the frame is read


def test_metadata_records_version_settings_device_and_kernel_hash(sequence):
    out = sequence / "out/m.0001.exr"
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", sequence / "out/m.%04d.exr", "--frames", "1")
    assert r.returncode == 0, r.stderr
    spec = oiio.ImageInput.open(str(out)).spec()
    assert spec.getattribute("Software").startswith("clfx ")
    logged = re.search(r"clfx: device (.+) \(by [^)]*\)", r.stderr).group(1)  # the default: a GPU, Intel's CPU, PoCL
    assert len(spec.getattribute("clfx:kernels")) == 16 and spec.getattribute("clfx:device").startswith(logged)
    assert json.loads(spec.getattribute("clfx:settings"))["bloom_intensity"] == 0.3


# ----------------------------------------------------------------------------- presets and cameras
def test_blender_preset_with_camera_sidecar(tmp_path):
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = shared_file("blender-small", "camera.json")
    r = clfx("-v", "process", exr, "-o", tmp_path / "b.exr", "--preset", "blender", "--camera", cam, "--ssao",
             "--aov", "ssao", "--bits", "float")
    assert r.returncode == 0, r.stderr
    assert "world space" in r.stderr  # the Normal pass was converted with the camera
    ao = oiio.ImageBuf(str(tmp_path / "b.aovs.exr")).get_pixels(oiio.FLOAT)[..., 0]
    depth = oiio.ImageBuf(str(exr), 1, 0).get_pixels(oiio.FLOAT)[..., 0]
    np.testing.assert_array_equal(ao[depth >= 1e9], 1.0)  # background (1e10) is sky: no occlusion
    assert ao[depth < 1e9].min() < 0.9
    r = clfx("process", exr, "-o", tmp_path / "c.png", "--preset", "blender", "--ssao")
    assert r.returncode == 1 and "--camera" in r.stderr  # Blender files carry no camera: say how to give one


def _header_for(cam: Camera) -> dict:
    """What a RenderMan-convention writer stores: row-vector worldToCamera (left-handed) and worldToNDC."""
    flip = np.diag([1.0, 1.0, -1.0, 1.0])
    w2c = flip @ cam.world_to_view  # left-handed camera, column vectors
    k = np.array([[cam.fx / cam.width, 0, cam.cx / cam.width, 0], [0, -cam.fy / cam.height, cam.cy / cam.height, 0],
                  [0, 0, 1, 0], [0, 0, 1, 0]])
    return {"worldToCamera": w2c.T.reshape(-1).tolist(), "worldToNDC": (k @ w2c).T.reshape(-1).tolist()}


def test_header_camera_conventions_and_rejections():
    cam = Camera.look_at(64, 36, 40.0, eye=(1.0, 2.0, 5.0), target=(0.0, 0.5, -3.0))
    got = Camera.from_header(_header_for(cam), 64, 36)
    assert (got.fx, got.fy, got.cx, got.cy) == pytest.approx((cam.fx, cam.fy, cam.cx, cam.cy), rel=1e-9)
    np.testing.assert_allclose(got.world_to_view, cam.world_to_view, atol=1e-9)
    # Arnold style: worldToCamera + CameraFov (horizontal degrees)
    arn = {"worldToCamera": _header_for(cam)["worldToCamera"], "CameraFov": 90.0}
    assert Camera.from_header(arn, 64, 36).fx == pytest.approx(32.0)
    # V-Ray style: cameraTransform (camera-to-world, row vectors) + cameraFov
    vr = {"cameraTransform": np.linalg.inv(cam.world_to_view).T.reshape(-1).tolist(), "cameraFov": 60.0}
    np.testing.assert_allclose(Camera.from_header(vr, 64, 36).world_to_view, cam.world_to_view, atol=1e-9)
    assert Camera.from_header({"Software": "x"}, 64, 36) is None
    bad = _header_for(cam)
    bad["worldToNDC"] = bad["worldToCamera"]
    with pytest.raises(InputError, match="worldToNDC equals worldToCamera"):
        Camera.from_header(bad, 64, 36)
    skew = _header_for(cam)
    m = np.array(skew["worldToCamera"]).reshape(4, 4)
    m[0, 0] *= 2.0  # a scaled axis: not a rotation
    skew["worldToCamera"] = m.reshape(-1).tolist()
    with pytest.raises(InputError, match="proper rotation"):
        Camera.from_header(skew, 64, 36)
    with pytest.raises(InputError, match="no worldToNDC or CameraFov"):
        Camera.from_header({"worldToCamera": _header_for(cam)["worldToCamera"]}, 64, 36)


def test_header_camera_is_read_from_an_exr(tmp_path, gbuffer):
    cam = demo_camera(W, H)
    path = tmp_path / "arnold.exr"
    px = np.concatenate([gbuffer["scene_color"], gbuffer["depth"][..., None]], axis=-1)
    spec_attrs = _header_for(cam)
    buf = oiio.ImageBuf(oiio.ImageSpec(W, H, 5, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), px)
    buf.specmod().channelnames = ("R", "G", "B", "A", "Z")
    for k, v in spec_attrs.items():
        buf.specmod().attribute(k, oiio.TypeDesc("matrix"), v)
    buf.write(str(path))
    from clfx.io import read_frame

    f = read_frame([str(path)], camera_from_header=True)
    assert f.camera is not None and f.camera.fx == pytest.approx(cam.fx, rel=1e-5)


def test_depth_meanings():
    d = np.array([[2.0, 0.0], [0.5, np.inf]], np.float32)
    np.testing.assert_allclose(convert_depth(d, "inverse", None), [[0.5, np.inf], [2.0, np.inf]])
    cam = Camera(2, 2, 1.0, 1.0, 1.0, 1.0)
    dist = np.full((2, 2), 3.0, np.float32)
    ray = np.sqrt(0.5 ** 2 + 0.5 ** 2 + 1)
    np.testing.assert_allclose(convert_depth(dist, "distance", cam), 3.0 / ray, rtol=1e-6)
    with pytest.raises(InputError, match="needs the camera"):
        convert_depth(dist, "distance", None)


# ----------------------------------------------------------------------------------------------- config
def test_config_precedence_cli_env_local_user(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    (home / "clfx.toml").write_text("[graphics]\nbloom_intensity = 0.9\nssao_radius = 2.0\n[io]\nhash_style = 'oiio'\n")
    work = tmp_path / "work"
    work.mkdir()
    (work / "clfx.toml").write_text("[graphics]\nbloom_intensity = 0.7\n")
    env = {"CLFX_CONFIG_HOME": str(home), "CLFX_SSAO_RADIUS": "1.5"}
    r = clfx("config", "--dump", cwd=work, env=env)
    assert r.returncode == 0, r.stderr
    doc = tomllib.loads(r.stdout)
    assert doc["graphics"]["bloom_intensity"] == 0.7  # ./clfx.toml over the user config
    assert doc["graphics"]["ssao_radius"] == 1.5  # the environment over both
    assert doc["io"]["hash_style"] == "oiio"  # the user config where nothing else sets it
    r = clfx("config", "--dump", "--ssao-radius", "0.25", cwd=work, env=env)
    assert tomllib.loads(r.stdout)["graphics"]["ssao_radius"] == 0.25  # flags over everything
    r = clfx("config", "--sources", cwd=work, env=env)
    assert str(home / "clfx.toml") in r.stdout and "env CLFX_SSAO_RADIUS" in r.stdout
    r = clfx("config", "--dump", cwd=work, env={**env, "CLFX_SSAO_RADIUS": "-3"})
    assert r.returncode == 2 and "ssao_radius" in r.stderr
    (work / "clfx.toml").write_text("[io]\nhash_styel = 'oiio'\n")
    r = clfx("config", "--dump", cwd=work, env=env)
    assert r.returncode == 2 and "unknown [io] options" in r.stderr


def test_a_frames_own_error_class_gives_the_exit_code(sequence):
    bad = sequence / "bad_fx.cl"
    bad.write_text("// clfx-effect: bad\nfloat4 bad(const clfx_fx* fx, float4 c) { return c +* 1; }\n")
    r = clfx("process", sequence / "in/shot.0001.exr", "-o", sequence / "out/e.png", "--effect", bad)
    assert r.returncode == 5 and "bad_fx.cl:2:" in r.stderr  # kernel build failure: a device error, exit 5
    r = clfx("process", sequence / "in/shot.%04d.exr", "-o", sequence / "out/e.%04d.png", "--frames", "1-2",
             "--effect", bad, "--json")
    assert r.returncode == 5
    assert all(json.loads(x)["status"] == "failed" for x in r.stdout.splitlines())


def test_progress_bar_on_a_terminal(sequence):
    """With stderr on a terminal (a pty here) the run shows tqdm's bar: frames done, rate, ETA."""
    import pty

    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "clfx.cli", "process", str(sequence / "in/shot.%04d.exr"), "-o",
                          str(sequence / "out/p.%04d.png"), "--frames", "1-5"], stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    p.wait()
    os.close(master)
    text = b"".join(chunks).decode(errors="replace")
    assert p.returncode == 0, text
    assert "5/5" in text and "frame/s" in text and "\r" in text

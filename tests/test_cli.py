"""The clfx command line, run as a real process: outputs, exit codes and messages."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from clfx.io import read_image_file, write_image
from tests.conftest import _DEVICES, shared_file

pytestmark = pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")


def clfx(*args, cwd=None):
    env = dict(os.environ)
    env["CLFX_DEVICE"] = _DEVICES[0][0].selector
    return subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def test_demo_writes_a_nontrivial_png(tmp_path):
    out = tmp_path / "demo.png"
    r = clfx("demo", "-o", out, "--size", "160x90", "--tonemap", "AgX", "--exposure", "0.5")
    assert r.returncode == 0, r.stderr
    img = read_image_file(out).parts[0]
    rgb = np.stack([img.channels[c] for c in "RGB"], axis=-1)
    assert rgb.shape == (90, 160, 3)
    assert rgb.std() > 0.1 and len(np.unique((rgb * 255).round())) > 100  # a real picture, not a flat fill
    assert rgb[..., 0][:, :20].mean() > rgb[..., 1][:, :20].mean()  # the red wall is on the left
    assert "device" in r.stderr and r.stdout == ""


def test_process_written_files(tmp_path):
    rng = np.random.default_rng(1)
    write_image(tmp_path / "beauty.exr", rng.uniform(0, 4, (12, 20, 4)).astype(np.float32), "float")
    r = clfx("process", tmp_path / "beauty.exr", "-o", tmp_path / "out.png", "--tonemap", "Reinhard")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.png").exists()
    r = clfx("process", tmp_path / "beauty.exr", "-o", tmp_path / "out.exr", "--bits", "float", "--no-dither")
    assert r.returncode == 0, r.stderr


def test_process_blender_file_with_camera(tmp_path):
    exr = shared_file("blender-small", "gbuffer_64x48.exr")
    cam = shared_file("blender-small", "camera.json")
    r = clfx("process", exr, "--camera", cam, "-o", tmp_path / "b.png")
    assert r.returncode == 0, r.stderr
    assert "world space" in r.stderr


@pytest.mark.parametrize("args,code,message", [
    (["demo", "--device", "no-such-gpu", "-o", "x.png"], 4, "no OpenCL device matches 'no-such-gpu'"),
    (["demo", "--ssao-radius", "-1", "-o", "x.png"], 2, "ssao_radius = -1.0 is outside its range"),
    (["demo", "--set", "bloom_intensty=1", "-o", "x.png"], 2, "did you mean 'bloom_intensity'"),
    (["demo", "--size", "big", "-o", "x.png"], 2, "--size must look like 1280x720"),
    (["demo", "-o", "x.bmp"], 2, "unsupported output format .bmp"),
    (["demo", "-o", "."], 2, ".: is a folder; give an output file inside it"),
    (["process", "colr=good.exr", "-o", "x.png"], 2, "'colr' is not an input role (did you mean 'color'?)"),
    (["process", "missing.exr", "-o", "x.png"], 1, "missing.exr: no such file"),
    (["demo", "--nope"], 2, "No such option"),
])
def test_errors_have_exit_codes_and_one_line(tmp_path, args, code, message):
    r = clfx(*args, cwd=tmp_path)
    assert r.returncode == code, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "x.png").exists()


def test_unknown_device_lists_the_devices_one_a_line(tmp_path):
    r = clfx("demo", "--device", "no-such-gpu", "-o", "x.png", cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    err = [i for i, ln in enumerate(lines) if ln.startswith("clfx: error: no OpenCL device matches")]
    assert r.returncode == 4 and len(err) == 1
    below = lines[err[0] + 1:]
    assert any(ln.startswith("  platform ") for ln in below) and any(ln.startswith("    [") for ln in below)


def test_nonfinite_input_fails_without_output(tmp_path):
    bad = shared_file("exr-damaged", "bad.exr")
    r = clfx("process", bad, "-o", tmp_path / "x.png")
    assert r.returncode == 1 and "NaN or Inf" in r.stderr and not (tmp_path / "x.png").exists()
    r = clfx("process", bad, "--nonfinite", "repair", "-o", tmp_path / "x.png")
    assert r.returncode == 0 and (tmp_path / "x.png").exists()


def test_graph_devices_info_settings(tmp_path):
    r = clfx("graph", "--size", "64x32")
    assert r.returncode == 0 and "PostProcessPass" in r.stdout and "transient memory" in r.stdout
    r = clfx("graph", "--dot", "--size", "64x32")
    assert r.returncode == 0 and r.stdout.startswith("digraph clfx {")
    r = clfx("devices")
    assert r.returncode == 0 and "max allocation=" in r.stdout
    r = clfx("info", shared_file("blender-small", "gbuffer_64x48.exr"))
    assert r.returncode == 0 and "ViewLayer.Depth.Z" in r.stdout and "display window: 64x48" in r.stdout
    r = clfx("info", shared_file("exr-damaged", "bomb.exr"))
    assert r.returncode == 1 and "probably a corrupt or malicious header" in r.stderr
    r = clfx("settings", "--toml", "--bloom", "--exposure", "1.5")
    assert r.returncode == 0 and "bloom_enabled = true" in r.stdout and "exposure = 1.5" in r.stdout
    cfg = tmp_path / "clfx.toml"
    cfg.write_text(r.stdout)
    r = clfx("settings", "--toml", "--config", cfg)
    assert "exposure = 1.5" in r.stdout


def test_quiet_and_verbose_work_after_the_subcommand(tmp_path):
    r = clfx("demo", "--size", "32x18", "-o", tmp_path / "q.png", "-q")
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == ""  # -q: only warnings and errors
    r = clfx("demo", "--size", "32x18", "-o", tmp_path / "v.png", "-vv")
    assert r.returncode == 0, r.stderr
    assert "compiled plan" in r.stderr  # -vv: debug lines


def test_no_subcommand_has_an_option_named_like_the_verbosity_flags():
    """clfx moves -q/-v/-vv/--quiet/--verbose before the subcommand (clfx.cli.hoist_verbosity): no subcommand
    may use those names for anything else."""
    import click

    from clfx.cli import cli, hoist_verbosity

    def walk(cmd):
        yield cmd
        for sub in getattr(cmd, "commands", {}).values():
            yield from walk(sub)

    names = {"-q", "--quiet", "-v", "--verbose"}
    for cmd in walk(cli):
        if cmd is cli:
            continue
        for p in cmd.params:
            if isinstance(p, click.Option):
                assert not names & set(p.opts + p.secondary_opts), (cmd.name, p.opts)
    assert hoist_verbosity(["process", "a.exr", "-q", "-o", "b.png", "--", "-v"]) == \
        ["-q", "process", "a.exr", "-o", "b.png", "--", "-v"]


def test_run_summary_counts_and_rate():
    from types import SimpleNamespace

    from clfx.cli import run_summary

    def report(statuses, seconds):
        results = [SimpleNamespace(status=s) for s in statuses]
        ok = statuses.count("ok")
        return SimpleNamespace(results=results, seconds=seconds, fps=ok / seconds if seconds else 0.0,
                               count=lambda st: statuses.count(st))

    assert run_summary(report(["ok"], 0.5)) == "1 frame: 1 written, 0 already there, 0 skipped, 0 failed in 0.50 s (2.00 fps)"
    assert run_summary(report(["failed"] * 3, 0.0)) == "3 frames: 0 written, 0 already there, 0 skipped, 3 failed in 0.00 s"


def test_a_single_failed_frame_ends_with_its_error_and_no_summary(tmp_path):
    r = clfx("process", "missing.exr", "-o", "x.png", cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and lines[-1].startswith("clfx: error: missing.exr: no such file")
    assert not any(" frames: " in ln or " frame: " in ln for ln in lines)


def test_process_help_is_grouped_by_what_a_user_is_doing():
    r = clfx("process", "--help")
    assert r.returncode == 0
    sections = [line.rstrip(":") for line in r.stdout.splitlines() if line and not line.startswith(" ")
                and line.endswith(":")]
    for title in ("Renderer", "Inputs: channels and conventions", "Camera (SSAO, SSGI and SSR need one)", "Outputs",
                  "Sequences", "Devices and threads", "Cluster (needs clfx[cluster])", "Passes: SSAO", "Passes: Bloom",
                  "Passes: Depth of field", "Colour: grading", "Colour: management and OCIO", "Configuration"):
        assert title in sections, (title, sections)
    assert sections.index("Inputs: channels and conventions") < sections.index("Passes: SSAO") < sections.index(
        "Colour: grading")
    top = clfx("--help").stdout
    assert "Process frames:" in top and "Look before running:" in top and "Other commands" not in top


def test_a_bad_process_flag_of_farm_names_clfx_process(tmp_path):
    r = clfx("farm", "--", "a.%04d.exr", "-o", "o.%04d.png", "--frames", "1-4", "--no-such-flag")
    assert r.returncode == 2 and "Usage: clfx process" in r.stderr and "No such option" in r.stderr, r.stderr


def test_demo_starts_from_the_showcase_under_every_layer(tmp_path):
    """clfx demo shows GTAO, bloom, DoF and SSR unless told otherwise: a flag or a config turns one off, and
    --plain starts from the settings' defaults (the settings used are in the output's metadata)."""
    import json

    import OpenImageIO as oiio

    def used(*args, cwd=tmp_path):
        out = tmp_path / "d.png"
        r = clfx("demo", "--size", "32x18", "-o", out, *args, cwd=cwd)
        assert r.returncode == 0, r.stderr
        return json.loads(oiio.ImageInput.open(str(out)).spec().getattribute("clfx:settings"))

    s = used()
    assert s["ssao_enabled"] and s["bloom_enabled"] and s["ssr_enabled"] and s["depth_of_field"]["enabled"]
    assert not used("--no-ssao")["ssao_enabled"]
    (tmp_path / "clfx.toml").write_text("[graphics]\nbloom_enabled = false\n")
    assert not used()["bloom_enabled"]
    plain = used("--plain")
    assert not (plain["ssao_enabled"] or plain["ssr_enabled"] or plain["depth_of_field"]["enabled"])

"""The typed [io] and [cluster] tables (clfx.config.IoOptions, ClusterOptions): every value is checked when it is
set, from a file or the environment, and a bad one is a SettingsError (exit 2) naming the key, where it came from
and what is allowed - never Python's own words from deep inside a run."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from clfx.config import ClusterOptions, IoOptions, load_config
from clfx.errors import EXIT_USAGE, SettingsError
from tests.helpers import pythonpath

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("toml, words", [
    ("[io]\nbits = 7", ["[io] bits must be one of 8, 16, half, float; got 7"]),
    ("[io]\nio_threads = \"many\"", ["[io] io_threads must be a number; got 'many'"]),
    ("[io]\nio_threads = -5", ["[io] io_threads = -5 is outside its range [1, 64]"]),
    ("[io]\nio_threads = " + "9" * 400, ["[io] io_threads = 999999999999... is outside its range [1, 64]"]),
    ("[io]\nhash_style = \"maya\"", ["[io] hash_style must be one of nuke, blender, oiio"]),
    ("[io]\nmax_memory = \"lots\"", ["[io] max_memory must be a size"]),
    ("[io]\naov = 3", ["[io] aov must be a list of names"]),
    ("[cluster]\nchunk_size = -1", ["[cluster] chunk_size = -1 is outside its range [1, 100000]"]),
    ("[cluster]\nretries = \"x\"", ["[cluster] retries must be a number; got 'x'"]),
    ("[cluster]\nfail_fast = 1", ["[cluster] fail_fast must be true or false"]),
    ("a = " + "[" * 2000 + "]" * 2000, ["nested too deeply"]),
])
def test_bad_values_in_a_file_name_the_key_the_file_and_the_range(tmp_path, toml, words):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    with pytest.raises(SettingsError) as exc:
        load_config(str(cfg), cwd=tmp_path, env={})
    msg = str(exc.value)
    assert str(cfg) in msg and all(w in msg for w in words), msg
    assert exc.value.exit_code == EXIT_USAGE


def test_bad_values_in_the_environment_name_the_variable():
    with pytest.raises(SettingsError, match=r"environment CLFX_IO_BITS: \[io\] bits must be one of 8, 16, half"):
        load_config(env={"CLFX_IO_BITS": "7"})
    with pytest.raises(SettingsError, match=r"environment CLFX_CLUSTER_RETRIES: \[cluster\] retries = 500"):
        load_config(env={"CLFX_CLUSTER_RETRIES": "500"})


def test_good_values_are_typed_and_layered(tmp_path):
    (tmp_path / "clfx.toml").write_text('[io]\nbits = "HALF"\nio_threads = 4\naov = "ssao, bloom"\n'
                                        '[cluster]\nchunk_size = 5\n')
    cfg = load_config(cwd=tmp_path, env={"CLFX_IO_IO_THREADS": "8", "CLFX_CLUSTER_RETRIES": "0"})
    assert cfg.io.bits == "half" and cfg.io.io_threads == 8 and cfg.io.aov == ("ssao", "bloom")
    assert cfg.cluster.chunk_size == 5 and cfg.cluster.retries == 0
    assert cfg.io.camera is None and cfg.io.hash_style == "nuke"
    # a round trip through TOML keeps every value
    again = tmp_path / "again.toml"
    again.write_text(cfg.to_toml())
    back = load_config(str(again), cwd=tmp_path / "none", env={})
    assert back.io == cfg.io and back.cluster == cfg.cluster


def test_defaults_are_defined_once():
    """The defaults of the [io] and [cluster] options live in their classes."""
    assert IoOptions().io_threads == 2 and IoOptions().hash_style == "nuke" and ClusterOptions().retries == 2
    with pytest.raises(SettingsError, match=r"IoOptions has no setting 'io_thread' \(did you mean 'io_threads'\?\)"):
        IoOptions().io_thread = 3


def test_the_cli_exits_2_with_one_line(tmp_path):
    (tmp_path / "clfx.toml").write_text("[io]\nbits = 7\n")
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "demo", "--size", "16x16", "-o", str(tmp_path / "o.png")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": pythonpath(ROOT), "HOME": str(tmp_path)})
    assert r.returncode == 2, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and "clfx.toml: [io] bits must be one of" in errors[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "o.png").exists()


def _clfx(*args, cwd, env=None):
    import os

    e = dict(os.environ, CLFX_CONFIG_HOME=str(cwd / "no-user-config"), **(env or {}))
    return subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=e, timeout=600)


def _bits_of(path) -> str:
    import OpenImageIO as oiio

    return str(oiio.ImageInput.open(str(path)).spec().format)


def test_bits_from_the_file_the_environment_and_the_flag(tmp_path):
    """[io] bits = 16 (a number in TOML) and CLFX_IO_BITS=8 work (they used to end in an AttributeError), and the
    flag is the top layer."""
    (tmp_path / "clfx.toml").write_text("[io]\nbits = 16\n")
    r = _clfx("demo", "-o", "a.png", "--size", "32x18", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _bits_of(tmp_path / "a.png") == "uint16"
    r = _clfx("demo", "-o", "b.png", "--size", "32x18", cwd=tmp_path, env={"CLFX_IO_BITS": "8"})
    assert r.returncode == 0 and _bits_of(tmp_path / "b.png") == "uint8", r.stderr
    r = _clfx("demo", "-o", "c.png", "--size", "32x18", "--bits", "16", cwd=tmp_path, env={"CLFX_IO_BITS": "8"})
    assert r.returncode == 0 and _bits_of(tmp_path / "c.png") == "uint16", r.stderr


def test_one_merge_with_the_flags_on_top(tmp_path):
    from clfx.config import Flags

    (tmp_path / "clfx.toml").write_text("[graphics]\nssao_radius = 0.7\n[io]\nbits = 16\nfov = 30.0\n")
    flags = Flags(quality="low", settings={"ssao_radius": 1.5}, set_values=("bloom_intensity=0.25",),
                  io={"bits": 8, "fov": None}, cluster={"retries": 0})
    cfg = load_config(cwd=tmp_path, env={"CLFX_SSAO_RADIUS": "0.9"}, flags=flags)
    assert cfg.settings.ssao_radius == 1.5 and cfg.settings.bloom_intensity == 0.25
    assert not cfg.settings.ssao_enabled  # --quality low, applied below the setting flags
    assert cfg.io.bits == 8 and cfg.io.fov == 30.0 and cfg.cluster.retries == 0  # an unset flag leaves the layer
    assert cfg.sources == ["defaults", str(tmp_path / "clfx.toml"), "env CLFX_SSAO_RADIUS", "flags"]
    with pytest.raises(SettingsError, match=r"^--fov 0.0 is outside its range \[0.01, 179.99\]$"):
        load_config(cwd=tmp_path, env={}, flags=Flags(io={"fov": 0.0}))


def test_the_old_colour_space_key_works_and_warns_once(tmp_path, caplog):
    import logging

    import clfx.config.layers as config

    config._warned.clear()
    (tmp_path / "clfx.toml").write_text('[io]\ncolorspace = "ACEScg"\n')
    with caplog.at_level(logging.WARNING, logger="clfx.config"):
        first = load_config(cwd=tmp_path, env={})
        second = load_config(cwd=tmp_path, env={"CLFX_IO_COLORSPACE": "ACEScg"})
    assert first.settings.color_management.input_colorspace == "ACEScg" == second.settings.color_management.input_colorspace
    warnings = [r.getMessage() for r in caplog.records if "deprecated" in r.getMessage()]
    assert len(warnings) == 1 and "[graphics.color_management] input_colorspace" in warnings[0], warnings
    # the new key wins wherever it is set
    (tmp_path / "clfx.toml").write_text('[io]\ncolorspace = "ACEScg"\n[graphics.color_management]\n'
                                        'input_colorspace = "lin_rec709_scene"\n')
    assert load_config(cwd=tmp_path, env={}).settings.color_management.input_colorspace == "lin_rec709_scene"
    assert "colorspace" not in config.IO_OPTIONS  # one key: the old one is only read


def test_a_job_from_the_config_leaves_the_config_as_it_was(tmp_path):
    """Job.from_config copies the settings: the colour space a file declares is the job's, not the config's."""
    from clfx.config import Config, IoOptions
    from clfx.job import Job
    from tests.conftest import shared_file

    cfg = Config(load_config(cwd=tmp_path, env={}).settings, IoOptions(preset="blender", fov=40.0,
                                                                        normals_space="view"))
    before = cfg.settings.to_dict()
    job = Job.from_config(cfg, [str(shared_file("blender-small", "gbuffer_64x48.exr"))], str(tmp_path / "o.png"))
    assert cfg.settings.to_dict() == before and job.settings is not cfg.settings
    assert job.read_options["normals_space"] == "view" and job.read_options["color"] is None
    assert job.camera_builder is not None and job.metadata["clfx:kernels"]


@pytest.mark.parametrize("source", ["flag", "toml", "env"])
def test_a_setting_reaches_the_kernel_argument_from_each_layer(runtime, tmp_path, source):
    """ssao_radius traced from the command line (--ssao-radius, through the flags layer), a clfx.toml or
    CLFX_SSAO_RADIUS, through load_config, Job.from_config and the FrameProcessor's plan, to the ``radius``
    argument of the SSAO kernel (ssao_bitmask, the default method)."""
    import numpy as np

    from clfx.batch import BatchRunner
    from clfx.cli.options import flags_of
    from clfx.cli.process import process
    from clfx.job import Job
    from clfx.pipeline import FrameProcessor
    from tests.conftest import shared_file

    exr, cam = str(shared_file("blender-small", "gbuffer_64x48.exr")), str(shared_file("blender-small", "camera.json"))
    argv = [exr, "-o", str(tmp_path / "o.png"), "--preset", "blender", "--camera", cam, "--ssao"]
    env: dict[str, str] = {}
    if source == "flag":
        argv += ["--ssao-radius", "0.8"]
    elif source == "toml":
        (tmp_path / "clfx.toml").write_text("[graphics]\nssao_radius = 0.8\n")
    else:
        env["CLFX_SSAO_RADIUS"] = "0.8"
    params = process.make_context("clfx process", argv).params
    for run_only in ("inputs", "output", "frames_spec", "frame", "chunk_spec", "contact_sheet", "json_lines"):
        params.pop(run_only)
    cfg = load_config(params.pop("config_path"), cwd=tmp_path, env=env, flags=flags_of(params))
    job = Job.from_config(cfg, [exr], str(tmp_path / "o.png"))
    data, camera, _ms = BatchRunner(job).decode(0)
    inputs = data.graph_inputs()
    plan = FrameProcessor(runtime, job.settings).compiled(64, 48, tuple(sorted(inputs)), camera).plan
    (step,) = [s for s in plan.steps if s.kernel_name == "ssao_bitmask"]
    radius = dict((n, a) for n, a in step.args if n)["radius"]
    assert np.float32(radius.value if hasattr(radius, "value") else radius) == np.float32(0.8)  # an F32 argument


def test_an_ocio_config_alone_brings_its_default_view(tmp_path):
    """--ocio-config with no display, view or tonemap: the config's default display/view replaces the tonemap
    (as OCIO applications do); naming a tonemap or a view keeps what was named."""
    from clfx.config import Flags

    cfg = load_config(cwd=tmp_path, env={}, flags=Flags(settings={"color_management.config": "ocio://cg-config-latest"}))
    cm = cfg.settings.color_management
    assert cm.uses_view and cm.display == "sRGB - Display" and cm.view is None
    chosen = load_config(cwd=tmp_path, env={}, flags=Flags(settings={"color_management.config": "ocio://cg-config-latest",
                                                                     "color_grading.tonemap_algorithm": "AgX"}))
    assert not chosen.settings.color_management.uses_view
    (tmp_path / "clfx.toml").write_text('[graphics.color_grading]\ntonemap_algorithm = "Aces"\n')
    from_file = load_config(cwd=tmp_path, env={"CLFX_COLOR_MANAGEMENT__CONFIG": "ocio://cg-config-latest"})
    assert not from_file.settings.color_management.uses_view
    named = load_config(cwd=tmp_path / "nowhere", env={}, flags=Flags(
        settings={"color_management.config": "ocio://cg-config-latest", "color_management.view": "Un-tone-mapped"}))
    assert named.settings.color_management.display is None and named.settings.color_management.view == "Un-tone-mapped"
    assert load_config(cwd=tmp_path / "nowhere", env={}).settings.color_management.uses_view is False


def test_a_run_validates_its_settings_once(tmp_path, monkeypatch):
    """GraphicsSettings.validate() runs once per run - when the configuration is merged - for ``clfx demo`` and
    for ``clfx process`` over a 3-frame sequence: planning, each frame and the trial chains that explain a missing
    input do not check the settings again (a frame processor checks only values changed since: check_once)."""
    from clfx.cli import main
    from clfx.config.graphics import GraphicsSettings
    from tests.test_temporal import _shot

    calls = []
    real = GraphicsSettings.validate
    monkeypatch.setattr(GraphicsSettings, "validate", lambda self: calls.append(1) or real(self))
    shot = _shot(tmp_path, frames=3, cut=0)
    for argv in (["demo", "-o", str(tmp_path / "demo.png"), "--size", "64x36"],
                 ["process", str(shot / "demo.%04d.exr"), "--camera", str(shot / "demo.%04d.json"), "--ssao",
                  "--bloom", "-o", str(tmp_path / "out.%04d.png"), "--frames", "1-3"]):
        calls.clear()
        with pytest.raises(SystemExit) as done:
            main(argv)
        assert done.value.code in (0, None), argv
        assert len(calls) == 1, (argv[0], len(calls))
    s = GraphicsSettings()
    s.ssr_fade_start, s.ssr_fade_end = 0.5, 0.6
    calls.clear()
    s.check_once()
    s.check_once()  # unchanged: not again
    s.ssr_fade_end = 0.7
    s.check_once()  # changed since: checked
    assert len(calls) == 2


def test_a_setting_reaches_its_kernel_through_few_files():
    """``--ssao-radius`` from the flag to the kernel argument: the Python files whose functions hold the value
    (tools/setting_walk.py traces them) are the command, the flags layer, the merge, the field check, the kernel
    argument's type, the pass that names it, the planner and the executor - 8, each once in that order; the job,
    the batch runner, the frame processor and the chain's builder pass the settings object on without reading
    it (before clfx/config/ the value went settings.py -> config.py -> settings.py, and was checked 12 times)."""
    from tools.setting_walk import walk

    seen = list(walk("--ssao-radius", "0.77"))
    assert len(seen) <= 8, seen
    assert seen[0].startswith("clfx/cli/") and seen[-1] == "clfx/device/executor.py", seen
    assert "clfx/passes/ssao.py" in seen and "clfx/job.py" not in seen and "clfx/pipeline.py" not in seen, seen

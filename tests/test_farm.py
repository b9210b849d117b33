"""Farm-manager jobs (clfx farm --format openjd|opencue): an Open Job Description bundle run by the real
``openjd run`` gives the pixels of a local ``clfx process`` of the same shot (auto-exposure, temporal
accumulation and SSAO, across a cut), a killed task re-run redoes only its missing frames, the OpenCue job is
PyOutline's own serialisation, and bad input is refused before anything is written."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as Et
from pathlib import Path

import numpy as np
import pytest

from tests.test_cli import _DEVICES, clfx

pytest.importorskip("openjd.model", reason="the farm tests need clfx[farm] (in clfx[test])")
pytest.importorskip("outline", reason="the farm tests need clfx[farm]'s opencue-pyoutline (in clfx[test])")

ROOT = Path(__file__).resolve().parents[1]
FRAMES = 24
SHOT_FLAGS = ("--auto-exposure", "--temporal", "--ssao", "--bits", "float", "--linear")


def _tool(name: str) -> str:
    """An executable of this Python's environment (openjd, clfx), else the one on PATH."""
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else (shutil.which(name) or name)


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    folder = tmp_path_factory.mktemp("farm")
    r = subprocess.run([sys.executable, "-m", "tools.make_demo_sequence", str(folder / "shot"), "--frames", str(FRAMES),
                        "--size", "48x27", "--cut-frame", "17", "--pan", "0.04"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return folder


def _args(shot: Path, out: str) -> list[str]:
    return [str(shot / "shot/demo.%04d.exr"), "--camera", str(shot / "shot/demo.%04d.json"), "-o",
            str(shot / out / "o.%04d.exr"), "--frames", f"1-{FRAMES}", *SHOT_FLAGS]


def _exr(path: Path) -> np.ndarray:
    from clfx.io import read_image_file

    part = read_image_file(str(path)).parts[0]
    return np.stack([part.channels[c] for c in sorted(part.channels)], -1)


def _openjd(*args, cwd=None):
    """The real openjd CLI; its sessions' commands inherit this environment, and CLFX_DEVICE in it picks the
    worker's device: the test device, as tests.test_cli.clfx gives the local run."""
    env = dict(os.environ, CLFX_DEVICE=_DEVICES[0][0].selector)
    return subprocess.run([_tool("openjd"), *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=900)


def test_an_openjd_bundle_run_by_openjd_gives_the_local_pixels_and_resumes(shot, tmp_path):
    r = clfx("process", *_args(shot, "local"))
    assert r.returncode == 0, r.stderr
    bundle = tmp_path / "bundle"
    r = clfx("farm", "--format", "openjd", "--bundle", bundle, "--chunk-size", "8", "--", *_args(shot, "farm"))
    assert r.returncode == 0, r.stderr
    assert {p.name for p in bundle.iterdir()} == {"template.yaml", "parameter_values.yaml", "asset_references.yaml",
                                                   "job_parameters.json", "clfx.toml"}
    template = json.loads((bundle / "template.yaml").read_text())  # JSON is YAML
    assert [s["name"] for s in template["steps"]] == ["Analyze", "Render"]
    render = template["steps"][1]
    assert render["dependencies"] == [{"dependsOn": "Analyze"}] and "TASK_CHUNKING" in template["extensions"]
    chunk = render["parameterSpace"]["taskParameterDefinitions"][0]
    assert chunk["type"] == "CHUNK[INT]" and chunk["chunks"]["defaultTaskCount"] == "{{Param.ChunkSize}}"
    args = render["script"]["actions"]["onRun"]["args"]
    assert "--skip-existing" in args and "{{Param.JobDir}}/clfx.toml" in args and "--ssao" not in args
    assert "ssao_enabled = true" in (bundle / "clfx.toml").read_text()  # the configuration is beside, not inlined
    c = _openjd("check", bundle / "template.yaml")
    assert c.returncode == 0 and "passes validation" in c.stdout, c.stdout + c.stderr
    params = ["-p", f"file://{bundle / 'job_parameters.json'}", "-p", f"Clfx={_tool('clfx')}"]
    r = _openjd("run", bundle / "template.yaml", *params, "--step", "Render", "--run-dependencies", cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert r.stdout.count("frames: 8 written") == 3  # three chunks of eight, after the analysis
    local, farm = shot / "local", shot / "farm"
    for f in range(1, FRAMES + 1):
        np.testing.assert_array_equal(_exr(farm / f"o.{f:04d}.exr"), _exr(local / f"o.{f:04d}.exr"), err_msg=str(f))
    assert json.loads((farm / "o.analysis.json").read_text()) == json.loads((local / "o.analysis.json").read_text())
    # a task killed after frame 11: frames 12.. of its chunk (9-16) are gone; run again it redoes only those
    kept = {f: (farm / f"o.{f:04d}.exr").stat().st_mtime_ns for f in range(9, 12)}
    for f in range(12, 17):
        (farm / f"o.{f:04d}.exr").unlink()
    r = _openjd("run", bundle / "template.yaml", *params, "--step", "Render", "--no-run-dependencies",
                "--task-param", "Frame=9-16", cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "8 frames: 5 written, 3 already there" in r.stdout
    assert all((farm / f"o.{f:04d}.exr").stat().st_mtime_ns == t for f, t in kept.items())
    for f in range(9, 17):
        np.testing.assert_array_equal(_exr(farm / f"o.{f:04d}.exr"), _exr(local / f"o.{f:04d}.exr"), err_msg=str(f))


def test_an_opencue_job_is_pyoutlines_serialisation_with_its_dependency_and_chunks(shot, tmp_path):
    spec = tmp_path / "cue" / "job.xml"
    r = clfx("farm", "--format", "opencue", "--spec", spec, "--chunk-size", "8", "--show", "test", "--shot", "s010",
             "--", *_args(shot, "cue_out"))
    assert r.returncode == 0, r.stderr
    root = Et.fromstring(spec.read_text().split("?>", 1)[1].split(">", 1)[1])  # past the XML and DOCTYPE headers
    assert root.findtext("show") == "test" and root.findtext("shot") == "s010"
    layers = {lay.get("name"): lay for lay in root.iter("layer")}
    assert list(layers) == ["analyze", "render"]
    render = layers["render"]
    assert render.findtext("range") == f"1-{FRAMES}" and render.findtext("chunk") == "8"
    cmd = render.findtext("cmd")
    assert "--frames #FRAME_START#-#FRAME_END#" in cmd and "--skip-existing" in cmd and "--shot-analysis" in cmd
    assert f"--config {tmp_path / 'cue' / 'clfx.toml'}" in cmd and (tmp_path / "cue" / "clfx.toml").exists()
    dep = root.find("depends/depend")
    assert dep.get("type") == "LAYER_ON_LAYER" and dep.findtext("deplayer") == "render" \
        and dep.findtext("onlayer") == "analyze"
    assert layers["analyze"].findtext("range") == "1" and "clfx analyze" in layers["analyze"].findtext("cmd")


def test_a_run_without_shot_features_has_no_analysis_step_and_a_given_analysis_is_used(shot, tmp_path):
    plain = [a for a in _args(shot, "p") if a not in ("--auto-exposure", "--temporal")]
    r = clfx("farm", "--format", "openjd", "--bundle", tmp_path / "b1", "--", *plain)
    assert r.returncode == 0, r.stderr
    c = _openjd("check", tmp_path / "b1" / "template.yaml")
    assert c.returncode == 0 and "passes validation" in c.stdout, c.stdout + c.stderr
    steps = json.loads((tmp_path / "b1" / "template.yaml").read_text())["steps"]
    assert [s["name"] for s in steps] == ["Render"] and "--shot-analysis" not in steps[0]["script"]["actions"]["onRun"]["args"]
    analysis = shot / "local" / "o.analysis.json"
    if not analysis.exists():
        pytest.skip("needs the local run of the first test")
    r = clfx("farm", "--format", "openjd", "--bundle", tmp_path / "b2", "--", *_args(shot, "q"), "--shot-analysis",
             analysis)
    assert r.returncode == 0, r.stderr
    assert _openjd("check", tmp_path / "b2" / "template.yaml").returncode == 0
    steps = json.loads((tmp_path / "b2" / "template.yaml").read_text())["steps"]
    args = steps[0]["script"]["actions"]["onRun"]["args"]
    assert [s["name"] for s in steps] == ["Render"] and str(analysis) in " ".join(args).replace(
        "{{Param.InputDir}}", str(shot / "shot"))


@pytest.mark.parametrize("change, code, words", [
    ({"--frames": "1-30"}, 1, "the input has no frame 25"),
    ({"-o": "out/o.exr"}, 2, "needs a frame token"),
    ({"--contact-sheet": "sheet.png"}, 2, "--contact-sheet"),
])
def test_bad_farm_jobs_are_refused_before_anything_is_written(shot, tmp_path, change, code, words):
    args = _args(shot, "never")
    for flag, value in change.items():
        if flag in args:
            args[args.index(flag) + 1] = str(tmp_path / value) if flag == "-o" else value
        else:
            args += [flag, str(tmp_path / value)]
    bundle = tmp_path / "bundle"
    r = clfx("farm", "--format", "openjd", "--bundle", bundle, "--", *args)
    assert r.returncode == code and words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not bundle.exists()
    r = clfx("farm", "--format", "openjd", "--", *_args(shot, "x"))
    assert r.returncode == 2 and "--bundle" in r.stderr

"""tools/blender_effects.py without Blender: a stand-in interpreter writes what Blender's script writes (each
node's output as EXR: here the input passed through, and the coordinate ramp as Lens Distortion's mapping) and
prints its times, so the clfx side (the frame, the fit of the lens mapping, the scores, the alternated ratios) and
the failure path are checked; docs/effects.md's numbers come from a real ``bpy``."""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

from tests.helpers import pythonpath

ROOT = Path(__file__).resolve().parent.parent

STAND_IN = r'''
import json, shutil, sys
folder = sys.argv[3]  # after "-c SCRIPT": folder, w, h, threads, runs, samples, distortion
with open(folder + "/rounds", "a") as f:
    f.write("round\n")
modes = {"vecblur": "color", "lens": "color", "lens_coords": "coords", "glare_streaks": "color",
         "glare_simple_star": "color", "glare_ghosts": "color", "glare_fog_glow": "color"}
for mode, src in modes.items():
    shutil.copy(f"{folder}/{src}.exr", f"{folder}/blender_{mode}.exr")
times = {"version": "stub", "none": 10.0, **{m: 110.0 for m in modes}}
print("CLFX_BLENDER " + json.dumps(times))
'''


def _run(args):
    env = dict(os.environ, PYTHONPATH=pythonpath(ROOT))
    return subprocess.run([sys.executable, "-m", "tools.blender_effects", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_comparison_runs_against_a_stand_in_blender(tmp_path):
    exe = tmp_path / "fake-blender-python"
    exe.write_text(f"#!{sys.executable}\n" + STAND_IN)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    out = tmp_path / "effects.json"
    r = _run(["--size", "64x36", "--runs", "1", "--rounds", "2", "--blender-python", str(exe), "--json", str(out),
              "--images", str(tmp_path)])
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(out.read_text())
    assert max(abs(k) for k in doc["fitted_k"]) < 1e-4 and doc["fit_residual_px"] < 1e-3  # the identity mapping
    rows = {row["pass"]: row for row in doc["rows"]}
    assert list(rows) == ["motion blur", "lens (fitted)", "lens (ST map)", "glare streaks", "glare simple_star",
                          "glare ghosts", "glare fog_glow"]
    for row in rows.values():
        assert row["blender_ms"] == 100.0 and row["clfx_device_ms"] > 0  # the stand-in's time minus its empty tree
        assert abs(row["blender_over_clfx"] - 100.0 / row["clfx_device_ms"]) < 1e-9
    # against the unchanged frame: the identity ST map and the fitted identity lens give it back, an effect not
    assert rows["lens (ST map)"]["ldr_flip"] < 1e-3 and rows["lens (fitted)"]["ldr_flip"] < 0.01
    assert rows["motion blur"]["ldr_flip"] > 1e-3
    assert (tmp_path / "motion_blur_vs_blender.png").exists() and (tmp_path / "glare_fog_glow_vs_blender.png").exists()


def test_a_blender_that_does_not_run_is_one_line_and_exit_2(tmp_path):
    exe = tmp_path / "fake-blender-python"
    exe.write_text("#!/bin/sh\necho 'ModuleNotFoundError: No module named bpy' >&2\nexit 1\n")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    r = _run(["--size", "16x16", "--runs", "1", "--rounds", "1", "--blender-python", str(exe)])
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("blender_effects:")]
    assert len(lines) == 1 and "No module named bpy" in lines[0]

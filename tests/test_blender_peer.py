"""tools/blender_peer.py without Blender: a stand-in interpreter prints what Blender's script prints, so the clfx
side (the frame, the passes timed, the ratios) and the failure path are checked; the README's numbers come from
a real ``bpy`` (Blender 5 as a module, ``pip install bpy`` in its own environment)."""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

from tests.helpers import pythonpath

ROOT = Path(__file__).resolve().parent.parent


def _stub(tmp_path: Path, body: str) -> Path:
    exe = tmp_path / "fake-blender-python"
    exe.write_text("#!/bin/sh\n" + body)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def _run(args, tmp_path):
    env = dict(os.environ, PYTHONPATH=pythonpath(ROOT))
    return subprocess.run([sys.executable, "-m", "tools.blender_peer", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


def test_ratios_are_blender_time_over_clfx_device_time(tmp_path):
    # the stand-in checks it was handed the frame Blender would read, then reports fixed times (ms)
    calls = tmp_path / "calls"
    exe = _stub(tmp_path, 'test -s "$3/color.exr" && test -s "$3/depth.exr" || exit 3\n'
                          f'echo round >> {calls}\n'
                          'echo \'CLFX_BLENDER {"version": "stub", "none": 10.0, "bloom": 110.0, "dof": 1010.0}\'\n')
    out = tmp_path / "peer.json"
    r = _run(["--sizes", "48x32", "--runs", "2", "--rounds", "2", "--dof-quality", "Low", "--blender-python", str(exe),
              "--json", str(out)], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert calls.read_text().split() == ["round", "round"]  # Blender once a round, clfx after it, alternating
    assert "2 alternating rounds of 2 runs" in r.stdout
    rows = json.loads(out.read_text())["rows"]
    assert all(row["rounds"] == 2 for row in rows)
    assert [row["pass"] for row in rows] == ["bloom", "DoF Low", "DoF Low half-res"]
    for row in rows:
        want = 100.0 if row["pass"] == "bloom" else 1000.0  # the stand-in's time minus its empty tree
        assert row["blender_ms"] == want and row["clfx_device_ms"] > 0
        assert abs(row["blender_over_clfx"] - want / row["clfx_device_ms"]) < 1e-9
    assert "Blender/clfx" in r.stdout


def test_a_blender_that_does_not_run_is_one_line_and_exit_2(tmp_path):
    exe = _stub(tmp_path, "echo 'ModuleNotFoundError: No module named bpy' >&2\nexit 1\n")
    r = _run(["--sizes", "16x16", "--runs", "1", "--blender-python", str(exe)], tmp_path)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("clfx blender_peer:")]
    assert len(lines) == 1 and "No module named bpy" in lines[0]

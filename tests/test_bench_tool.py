"""The speed tools: tools/bench.py keeps the run count it is given (it used to raise --runs to 20 without saying
so); bench_versus alternates its two trees; device_parity; dof_crop's edge measure."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import _DEVICES
from tests.helpers import pythonpath

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")


def test_chain_bench_runs_what_runs_says(tmp_path):
    env = dict(os.environ, PYTHONPATH=pythonpath(ROOT))
    r = subprocess.run([sys.executable, "-m", "tools.bench", "--chain", "--sizes", "32x18", "--runs", "2", "--device",
                        _DEVICES[0][0].selector, "--out-dir", str(tmp_path), "--json", str(tmp_path / "b.json")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "b.json").read_text())
    assert doc["runs"] == 2 and "(2 runs;" in r.stdout


def test_bench_versus_times_both_trees_alternately(tmp_path):
    """tools/bench_versus.py against HEAD itself (a tiny frame, one round each): both trees ran, and the table
    has a ratio for every pass."""
    if not (ROOT / ".git").exists():
        pytest.skip("bench_versus checks the base commit out with git: not a git checkout")
    env = dict(os.environ, PYTHONPATH=pythonpath(ROOT))
    r = subprocess.run([sys.executable, "-m", "tools.bench_versus", "--base", "HEAD", "--sizes", "32x18", "--rounds",
                        "2", "--runs", "2", "--device", _DEVICES[0][0].selector, "--json", str(tmp_path / "v.json")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "v.json").read_text())
    assert len(doc["rounds"]["base"]) == len(doc["rounds"]["head"]) == 2
    order = [ln.split()[2] for ln in r.stdout.splitlines() if ln.startswith("round ")]
    assert order == ["base:", "head:", "head:", "base:"]  # alternated
    chain = [ln for ln in r.stdout.splitlines() if ln.split()[:2] == ["32x18", "chain"]]
    assert len(chain) == 1 and chain[0].rstrip().endswith("x")


def test_device_parity_of_a_device_with_itself_is_exact():
    env = dict(os.environ, PYTHONPATH=pythonpath(ROOT))
    sel = _DEVICES[0][0].selector
    r = subprocess.run([sys.executable, "-m", "tools.device_parity", sel, sel, "--size", "48x27"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "largest difference 0 levels" in r.stdout and "0.00% differ at all" in r.stdout, r.stdout


def test_dof_crop_measures_a_hard_edge_and_a_soft_one():
    import numpy as np

    from tools.dof_crop import EDGE, largest_step

    y0, y1, x0, x1 = EDGE
    hard = np.zeros((720, 1280, 3), np.float32)
    hard[:, : (x0 + x1) // 2] = 0.8
    soft = hard.copy()
    soft[:, x0:x1] = np.linspace(0.8, 0.0, x1 - x0)[None, :, None]  # a ramp over the whole window
    assert largest_step(hard) == pytest.approx(204.0) and largest_step(soft) < 2.0

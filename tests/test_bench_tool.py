"""tools/bench.py keeps the run count it is given (it used to raise --runs to 20 without saying so)."""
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

"""A short soak in CI (tools/soak.py, in a fresh process): resident memory per frame stays under a fifth of a
frame's float RGBA bytes after warm-up, and open descriptors do not grow; and the measurement sees a leak that
is there."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import _DEVICES
from tests.helpers import pythonpath

pytestmark = pytest.mark.skipif(not _DEVICES, reason="no OpenCL test device")
ROOT = Path(__file__).resolve().parent.parent


def _soak(tmp_path, *args) -> tuple[int, dict]:
    out = tmp_path / "soak.json"
    r = subprocess.run([sys.executable, "-m", "tools.soak", "--device", _DEVICES[0][0].selector, "--json", str(out),
                        *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PYTHONPATH=pythonpath(ROOT)))
    assert out.exists(), r.stderr
    return r.returncode, json.loads(out.read_text())


def test_memory_and_descriptors_stay_flat_over_a_sequence(tmp_path):
    code, rep = _soak(tmp_path, "--frames", 240, "--size", "128x72")
    assert code == 0, rep
    assert rep["rss_slope_kib_per_frame"] <= rep["frame_bytes"] / 5 / 1024
    assert rep["fds_last"] <= rep["fds_after_warmup"]


def test_the_soak_measurement_sees_a_leak(tmp_path):
    code, rep = _soak(tmp_path, "--frames", 120, "--size", "64x36", "--leak-kib", 256)
    assert code == 1 and rep["rss_slope_kib_per_frame"] > 200, rep  # 256 KiB kept a frame

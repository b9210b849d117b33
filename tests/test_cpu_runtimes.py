"""CPU OpenCL implementations beside PoCL: Intel's CPU runtime (``clfx[cpu]``) is registered with the ICD loader by
clfx itself, becomes the default CPU device, says so in one line when it does not load, and gives the same 8-bit
frames as PoCL within 1 LSB (the fourth implementation for parity, beside PoCL, Oclgrind and a GPU)."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pyopencl", reason="needs pyopencl")

from clfx.device.runtime import _devices, _intel_cpu_library  # noqa: E402


def _clfx(*args, env=None):
    # OCL_ICD_FILENAMES too: importing clfx here registered the runtime in this process's environment
    e = {k: v for k, v in os.environ.items() if k not in ("CLFX_DEVICE", "CLFX_INTEL_CPU", "OCL_ICD_FILENAMES")}
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                          env=e, timeout=300)


def _intel():
    found = [(i, d) for i, d in _devices() if i.is_intel_cpu]
    if not found:
        pytest.skip("Intel's CPU OpenCL runtime is not installed (pip install 'clfx[cpu]')")
    return found[0]


def _pocl():
    found = [(i, d) for i, d in _devices() if i.is_pocl and i.type == "cpu"]
    if not found:
        pytest.skip("PoCL is not installed (pip install 'clfx[pocl]')")
    return found[0]


def test_a_runtime_that_does_not_load_is_one_line_and_pocl_is_used(tmp_path):
    _pocl()
    bogus = tmp_path / "libintelocl.so"
    bogus.write_text("not a library")
    r = _clfx("demo", "--size", "32x18", "-o", tmp_path / "d.png", env={"CLFX_INTEL_CPU": str(bogus)})
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if "did not load" in ln]
    assert len(warn) == 1 and str(bogus) in warn[0]
    assert "(by default)" in r.stderr and "Intel(R) OpenCL" not in r.stderr.split("did not load")[1]
    if not _clfx("devices", env={"CLFX_INTEL_CPU": "0"}).stdout.count("type=gpu"):  # a GPU is the default where one is
        assert "Portable Computing Language" in r.stderr


def test_the_intel_runtime_is_registered_listed_and_the_default_cpu_device(tmp_path):
    _intel()
    assert _intel_cpu_library() is not None
    r = _clfx("devices")
    assert r.returncode == 0 and "Intel(R) OpenCL" in r.stdout, r.stdout + r.stderr
    r = _clfx("demo", "--size", "32x18", "-o", tmp_path / "d.png")
    assert r.returncode == 0 and "Intel(R) OpenCL" in r.stderr and "(by default)" in r.stderr, r.stderr
    r = _clfx("devices", env={"CLFX_INTEL_CPU": "0"})  # switched off: not registered
    assert "Intel(R) OpenCL" not in r.stdout


def test_intel_and_pocl_give_the_same_8_bit_frame_within_one_lsb():
    """The whole High chain (SSAO, SSGI, SSR, bloom, DoF, outline) on the demo scene, 8-bit display output."""
    from clfx.device import Runtime
    from clfx.pipeline import FrameProcessor
    from clfx.settings import QUALITY_PRESETS, GraphicsSettings

    (ii, idev), (pi, pdev) = _intel(), _pocl()
    s = GraphicsSettings()
    QUALITY_PRESETS["high"](s)
    s.ssao_enabled = s.ssgi_enabled = s.ssr_enabled = s.bloom_enabled = s.depth_of_field.enabled = True
    s.depth_of_field.focus_distance = 5.0
    frames = []
    for info, dev in ((ii, idev), (pi, pdev)):
        proc = FrameProcessor(Runtime(dev, info), s.copy(), dither_bits=8)
        img = proc.demo(320, 180, frame=3).image
        frames.append(np.round(np.clip(img, 0, 1) * 255).astype(np.int16))
    diff = np.abs(frames[0] - frames[1])
    share = float((diff > 0).mean())
    assert diff.max() <= 1, (int(diff.max()), share)
    assert share < 0.05, share  # most pixels are identical; the rest are float rounding at a code boundary

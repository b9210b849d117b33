"""Device fixtures: tests run on PoCL's CPU device by default, on every listed device with CLFX_TEST_DEVICES.

``CLFX_TEST_DEVICES=all`` runs each device test on every OpenCL device; a comma-separated list of selectors
(``0:0,nvidia``) picks some. Projects that embed clfx can use the same variable in their CI.

Planning tests take no ``runtime`` fixture and need no OpenCL: with ``pyopencl`` unimportable this file still
loads (device tests then skip), which tests/test_layers.py checks.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# built programs are cached on disk (clfx.device.runtime.ProgramCache): tests use a fresh folder of their own,
# never the user's cache (CLI subprocesses inherit it)
os.environ.setdefault("CLFX_CACHE_DIR", tempfile.mkdtemp(prefix="clfx-test-cache-"))

try:
    from clfx.device.runtime import Runtime, _devices, _match, build_problem
except ImportError:  # no pyopencl: only the planning tests can run
    Runtime = None

#: real renderer files (a Blender multipart render with its camera, damaged EXR/PNG/TIFF files): a folder
#: "shared/data" beside the clone, or wherever CLFX_SHARED_DATA points; tests that need it skip without it
SHARED_DATA = Path(os.environ.get("CLFX_SHARED_DATA") or
                   Path(__file__).resolve().parent.parent.parent / "shared" / "data")


def _test_devices():
    if Runtime is None:
        return []
    devices = _devices()
    env = os.environ.get("CLFX_TEST_DEVICES", "").strip()
    if env.lower() == "all":
        return devices
    if env:
        chosen = []
        for sel in env.split(","):
            m = _match(sel, devices)
            if not m:
                raise pytest.UsageError(f"CLFX_TEST_DEVICES: no device matches {sel!r}")
            chosen.extend(x for x in m[:1] if x not in chosen)
        return chosen
    # PoCL's CPU device that can build here (the pip PoCL's LLVM 14 cannot on CPUs it does not know, e.g. AMD
    # Zen 5; Debian's pocl-opencl-icd, which .ci/run installs, can)
    pocl = [x for x in devices if x[0].is_pocl and x[0].type == "cpu" and build_problem(*x) is None]
    return pocl[:1] or [x for x in devices if x[0].type == "cpu" and build_problem(*x) is None][:1]


_DEVICES = _test_devices()


@pytest.fixture(scope="session", params=_DEVICES or [None],
                ids=[f"{i.selector}-{i.name.strip().split()[0]}" for i, _ in _DEVICES] or ["no-device"])
def runtime(request):
    if request.param is None:
        pytest.skip("no OpenCL CPU device (install clfx[pocl]) and CLFX_TEST_DEVICES is unset")
    info, dev = request.param
    return Runtime(dev, info)


@pytest.fixture
def shared_data():
    return SHARED_DATA


def shared_file(*parts: str) -> Path:
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"test data {p} is missing: these tests read real renderer files from {SHARED_DATA} "
                    f"(set CLFX_SHARED_DATA to the folder that holds blender-small/ and exr-damaged/)")
    return p

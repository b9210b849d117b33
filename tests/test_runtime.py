"""Device selection, build errors, allocation checks and image upload/download."""
from __future__ import annotations

import numpy as np
import pytest

from clfx.errors import DeviceError, DeviceNotFoundError, KernelBuildError
from clfx.device.memory import DeviceImage
from clfx.buffers import ImageDesc
from clfx.device.runtime import format_device_list, list_devices, select_device


def test_selectors():
    infos = list_devices()
    if not infos:
        pytest.skip("no OpenCL device")
    first = infos[0]
    assert select_device(first.selector)[0] == first
    typed = next((i for i in infos if i.type in ("gpu", "cpu", "accelerator")), None)  # Oclgrind's type is "other"
    if typed is not None:
        assert select_device(typed.type)[0].type == typed.type
    part = first.name.strip()[:6].lower()
    chosen = select_device(part)[0]  # a substring picks the first device whose label holds it
    assert part in f"{chosen.platform_label} {chosen.name}".lower()
    for info in infos:
        if info.is_pocl:
            assert "PoCL" in info.platform_label  # the two PoCL builds differ by this version string


def test_unknown_device_lists_what_it_saw(monkeypatch):
    monkeypatch.delenv("CLFX_DEVICE", raising=False)
    with pytest.raises(DeviceNotFoundError) as exc:
        select_device("no-such-device-xyz")
    assert "no OpenCL device matches 'no-such-device-xyz'" in str(exc.value)
    assert "\n" not in str(exc.value)  # the error is one line; the devices seen are its detail, one a line
    assert exc.value.exit_code == 4
    for info in list_devices():
        assert any(line.strip().startswith(f"[{info.selector}]") for line in exc.value.detail.splitlines())


def test_all_devices_never_include_a_simulator():
    """``--devices all`` means every real device: Oclgrind (which the test extra installs) must be named."""
    from clfx.device import device_selectors

    infos = list_devices()
    real = [i.selector for i in infos if not i.is_oclgrind]
    if not real:
        pytest.skip("no OpenCL device but a simulator")
    assert device_selectors("all") == tuple(real)
    assert all(not i.is_oclgrind for i in infos if i.selector in device_selectors("all"))


def test_env_selector(monkeypatch):
    infos = list_devices()
    if not infos:
        pytest.skip("no OpenCL device")
    monkeypatch.setenv("CLFX_DEVICE", infos[-1].selector)
    assert select_device()[0] == infos[-1]


def test_device_list_text():
    text = format_device_list(list_devices())
    assert "max allocation=" in text or "no OpenCL platform" in text
    assert "no OpenCL platform found" in format_device_list([])


def test_build_error_names_file_and_shows_log(runtime, tmp_path):
    bad = tmp_path / "broken_effect.cl"
    bad.write_text('#include "clfx_image.h"\n__kernel void k(__global float* a) {\n  a[0] = undefined_thing;\n}\n')
    with pytest.raises(KernelBuildError) as exc:
        runtime.program(bad)
    msg = str(exc.value)
    assert "broken_effect.cl" in msg and "undefined_thing" in msg
    assert exc.value.exit_code == 5


def test_program_cache_and_new_kernel_objects(runtime):
    p1 = runtime.program("copy.cl")
    assert runtime.program("copy.cl") is p1
    k1, k2 = runtime.kernel("copy.cl", "copy_float4"), runtime.kernel("copy.cl", "copy_float4")
    assert k1 is not k2


def test_oversized_allocation_is_refused_before_opencl(runtime):
    with pytest.raises(DeviceError, match="allows at most"):
        runtime.buffer(runtime.info.max_alloc_bytes + 1, "huge frame")


@pytest.mark.parametrize("channels,dtype", [(1, "float32"), (2, "float16"), (4, "float16"), (4, "float32")])
def test_upload_download_round_trip(runtime, channels, dtype):
    rng = np.random.default_rng(0)
    a = rng.normal(0, 100, (23, 37, channels) if channels > 1 else (23, 37)).astype(np.float32)
    img = DeviceImage.from_array(runtime, a, channels=channels, dtype=dtype)
    assert img.desc == ImageDesc(37, 23, channels, dtype)
    np.testing.assert_array_equal(img.download(), a.astype(np.float16 if dtype == "float16" else np.float32))

"""The one place where OpenCL's exceptions become clfx's: :class:`DeviceError` (exit 5) and, for builds,
:class:`KernelBuildError` (exit 5). No ``pyopencl`` exception leaves :mod:`clfx.device`."""
from __future__ import annotations

import contextlib
from typing import Iterator

import pyopencl as cl

from clfx.errors import ClfxError, DeviceError, KernelBuildError


def as_device_error(exc: BaseException, what: str) -> ClfxError:
    """``exc`` (an OpenCL or host-memory error) as a DeviceError that says what was being done."""
    if isinstance(exc, ClfxError):
        return exc
    if isinstance(exc, cl.MemoryError) or isinstance(exc, MemoryError):
        return DeviceError(f"out of memory while {what}: {exc}")
    return DeviceError(f"OpenCL error while {what}: {exc}")


@contextlib.contextmanager
def device_errors(what: str) -> Iterator[None]:
    """Run a block of OpenCL calls; any OpenCL (or host allocation) failure becomes a DeviceError."""
    try:
        yield
    except (cl.Error, MemoryError) as exc:
        raise as_device_error(exc, what) from exc


def build_error(exc: cl.Error, filename: str, device: str, options: tuple[str, ...]) -> KernelBuildError:
    # pyopencl puts "Build on <device>:\n\n<log>" into the message; keep it whole but trim blank tails
    return KernelBuildError(f"kernel build failed: {filename} on {device} with options "
                            f"{' '.join(options) or '(none)'}\n{str(exc).strip()}")

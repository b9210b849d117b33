"""The one place where OpenCL's exceptions become clfx's: :class:`DeviceError` (exit 5) and, for builds,
:class:`KernelBuildError` (exit 5). No ``pyopencl`` exception leaves :mod:`clfx.device`."""
from __future__ import annotations

import contextlib
import re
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


_LINE = re.compile(r'^\s*#\s*line\s+(\d+)(?:\s+"([^"]*)")?')
#: a compiler message about the program text itself ("<kernel>:6:15: error: ..."), as NVIDIA's compiler writes
#: it: it counts the text's own lines and ignores #line directives
_KERNEL_POS = re.compile(r"<kernel>:(\d+):(\d+):")


def source_positions(source: str, filename: str) -> dict[int, tuple[str, int]]:
    """Physical line (1-based) of ``source`` -> (file, line) after its ``#line`` directives: what the compiler
    should have said where it reports positions in the text as given."""
    out: dict[int, tuple[str, int]] = {}
    name, line = filename, 1
    for k, text in enumerate(source.splitlines(), 1):
        m = _LINE.match(text)
        if m:
            out[k] = (name, line)
            line, name = int(m.group(1)), m.group(2) if m.group(2) is not None else name
            continue
        out[k] = (name, line)
        line += 1
    return out


def readable_log(log: str, source: str | None, filename: str) -> str:
    """The build log with positions a compiler gave in the text's own lines (``<kernel>:6:15:``) named as the
    user's file and line (``broken_fx.cl:5:15:``), as PoCL and Intel's compilers name them from ``#line``."""
    if source is None or "<kernel>:" not in log:
        return log
    where = source_positions(source, filename)

    def name(m: re.Match) -> str:
        pos = where.get(int(m.group(1)))
        return f"{pos[0]}:{pos[1]}:{m.group(2)}:" if pos else m.group(0)

    return _KERNEL_POS.sub(name, log)


def build_error(exc: cl.Error, filename: str, device: str, options: tuple[str, ...],
                source: str | None = None) -> KernelBuildError:
    # pyopencl puts "Build on <device>:\n\n<log>" into the message; keep it whole but trim blank tails
    return KernelBuildError(f"kernel build failed: {filename} on {device} with options "
                            f"{' '.join(options) or '(none)'}\n{readable_log(str(exc).strip(), source, filename)}")

"""Limits on what clfx takes in: the host memory a process may still use, and the size of an image a header
declares, checked before a single pixel is read.

A hostile or broken file can declare a huge image in a few hundred bytes: a 20000x20000 display window around
a 1-pixel data window, or a PNG of 144 million black pixels compressed to 400 KB (OpenImageIO's own ratio
check passes both). :class:`ReadLimits` refuses such a file from its header, with one line naming it:

* ``max_pixels`` (``--max-pixels``, ``[io] max_pixels``; default :data:`DEFAULT_MAX_PIXELS`, 0 = no cap) caps
  the display window and every data window, in pixels;
* the memory budget (``--max-memory``, and always what the host has available: :func:`host_memory_budget`)
  caps the bytes the decode would allocate (every subimage's data window as float32, plus the display-window
  copy a smaller or offset data window is placed into). Over it is a :class:`~clfx.errors.DeviceError` (exit
  5), like the graph's own memory check.

No module here imports pyopencl.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from clfx.errors import DeviceError, InputError, UsageError, shown

#: the default cap on an image's pixels: 2^27, e.g. 16384x8192 (16K), far beyond any frame a GPU chain fits
DEFAULT_MAX_PIXELS = 1 << 27


def mib_text(n: float) -> str:
    return f"{n / 2**20:,.1f} MiB"


def _proc_kib_field(path: str, key: str) -> int | None:
    """A ``Key:   N kB`` field of a /proc file, in bytes; None when it cannot be read."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_headroom() -> int | None:
    """Memory a cgroup v2 limit (a container, a farm job) still allows; None without one."""
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit == "max":
            return None
        return max(int(limit) - int(Path("/sys/fs/cgroup/memory.current").read_text().strip()), 0)
    except (OSError, ValueError):
        return None


def host_memory_budget(max_memory: int | None = None) -> tuple[int, str]:
    """(bytes, source) this process may still take from the host: the least of the memory the kernel
    reports available, what an address-space limit (``ulimit -v``) leaves beyond what the process has mapped,
    what a cgroup memory limit leaves, and ``max_memory`` (``--max-memory``) when given."""
    import resource  # (here: a Unix module; Windows has none)

    cands = []
    avail = _proc_kib_field("/proc/meminfo", "MemAvailable")
    if avail is not None:
        cands.append((avail, f"host memory available {mib_text(avail)}"))
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        left = max(soft - (_proc_kib_field("/proc/self/status", "VmSize") or 0), 0)
        cands.append((left, f"address-space limit {mib_text(soft)} (ulimit -v), {mib_text(left)} of it unmapped"))
    cg = _cgroup_headroom()
    if cg is not None:
        cands.append((cg, f"cgroup memory limit leaves {mib_text(cg)}"))
    if max_memory is not None:
        cands.append((int(max_memory), f"--max-memory {mib_text(max_memory)}"))
    if not cands:
        return (1 << 62, "no host limit known")
    return min(cands, key=lambda c: c[0])


@dataclass(frozen=True)
class ReadLimits:
    """What an image file may declare before clfx reads it. ``max_pixels`` 0 means no pixel cap;
    ``max_bytes`` None means the host's budget only."""

    max_pixels: int = DEFAULT_MAX_PIXELS
    max_bytes: int | None = None
    #: host bytes the rest of the run takes per display-window pixel once the frame is decoded (its input
    #: arrays, the graph's buffers on a CPU device, the download and the encode, for every frame in flight);
    #: the batch runner sets it from its plan, so a bomb under the pixel cap is refused before any allocation
    chain_bytes_per_pixel: float = 0.0

    def check(self, path: str | Path, display: tuple[int, int], windows: list[tuple[int, int, int]]) -> None:
        """``display`` (width, height) and each subimage's data window (width, height, channels), from the
        header: an InputError (pixel cap) or DeviceError (memory) before anything is allocated."""
        dw, dh = display
        cap = self.max_pixels
        if cap and dw * dh > cap:
            raise InputError(f"{shown(path)}: the display window is {dw}x{dh} pixels ({dw * dh:,}), over the limit of "
                             f"{cap:,} (--max-pixels); raise --max-pixels (or [io] max_pixels) if the image is real")
        for w, h, _c in windows:
            if cap and w * h > cap:
                raise InputError(f"{shown(path)}: a data window is {w}x{h} pixels ({w * h:,}), over the limit of {cap:,} "
                                 f"(--max-pixels); raise --max-pixels (or [io] max_pixels) if the image is real")
        decode = sum(w * h * c * 4 + ((dw * dh * (c * 4 + 1)) if (w, h) != (dw, dh) else 0) for w, h, c in windows)
        chain = int(dw * dh * self.chain_bytes_per_pixel)
        need = decode + chain
        budget, source = host_memory_budget(self.max_bytes)
        if need > budget:
            parts = f" ({mib_text(decode)} to decode, {mib_text(chain)} for the chain)" if chain else ""
            raise DeviceError(f"{shown(path)}: its {dw}x{dh} image needs {mib_text(need)}{parts} but the memory "
                              f"budget is {mib_text(budget)} ({source})")


def parse_max_pixels(value, what: str = "--max-pixels") -> int:
    """``134217728``, ``"16384x8192"`` or ``0`` (no cap) -> pixels; a UsageError for anything else."""
    text = str(value).strip().lower().replace("_", "").replace(",", "")
    try:
        if isinstance(value, bool):
            raise ValueError(value)
        w, _, h = text.partition("x")
        n = int(w) * int(h) if h else int(text)
        if n < 0:
            raise ValueError(value)
    except ValueError:
        raise UsageError(f"{what} must be a pixel count (134217728), a size (16384x8192) or 0; got {value!r}") from None
    return n

"""Device memory: the buffer pool every graph buffer and constant table comes from, and device images.

All allocations go through :class:`BufferPool` and so through the runtime's allocation checks (the
per-allocation limit, then OpenCL's own failure turned into :class:`clfx.errors.DeviceError`).
"""
from __future__ import annotations

import numpy as np
import pyopencl as cl

from clfx.device.errors import device_errors
from clfx.errors import InputError
from clfx.buffers import ImageDesc, as_channels


class BufferPool:
    """Physical buffers for compiled graphs, handed out by size and reused across compiles.

    The plan's aliasing decides which resources share a buffer; the pool only recycles allocations (best
    fit by size) so that recompiling for new settings does not reallocate device memory.
    :attr:`allocations` counts real allocations.
    """

    def __init__(self, runtime) -> None:
        self.runtime = runtime
        self._free: list[tuple[int, cl.Buffer]] = []
        self.allocations = 0

    def acquire(self, nbytes: int, what: str) -> cl.Buffer:
        fits = [(size, i) for i, (size, _) in enumerate(self._free) if size >= nbytes]
        if fits:
            _, i = min(fits)
            return self._free.pop(i)[1]
        self.allocations += 1
        return self.runtime.buffer(nbytes, what)

    def release(self, buffer: cl.Buffer) -> None:
        self._free.append((int(buffer.size), buffer))

    @property
    def free_bytes(self) -> int:
        return sum(size for size, _ in self._free)


class ConstTables:
    """Constant tables of one compiled graph (:class:`clfx.graph.Const`), one buffer per distinct content.

    :meth:`sync` keeps the tables a plan's steps use and hands the others back to the pool, so a re-bind
    with a new table (another sample count) uploads it and one with the same bytes uploads nothing.
    """

    def __init__(self, runtime, pool: BufferPool) -> None:
        self.runtime = runtime
        self.pool = pool
        self._tables: dict[tuple[str, bytes], cl.Buffer] = {}

    def buffer(self, const) -> cl.Buffer:
        key = (const.data.dtype.str, const.data.tobytes())
        buf = self._tables.get(key)
        if buf is None:
            buf = self.pool.acquire(const.data.nbytes, f"constant table {const.name}")
            with device_errors(f"uploading constant table {const.name}"):
                cl.enqueue_copy(self.runtime.queue, buf, const.data, is_blocking=True)
            self._tables[key] = buf
        return buf

    def sync(self, used: list) -> None:
        keep = {(c.data.dtype.str, c.data.tobytes()) for c in used}
        for key in [k for k in self._tables if k not in keep]:
            self.pool.release(self._tables.pop(key))

    def release(self) -> None:
        self.sync([])


class DeviceImage:
    """An image held in an OpenCL buffer, with its descriptor."""

    def __init__(self, runtime, desc: ImageDesc, buffer: cl.Buffer | None = None, name: str = "image") -> None:
        self.runtime = runtime
        self.desc = desc
        self.name = name
        self.buffer = buffer if buffer is not None else runtime.buffer(desc.nbytes, f"image {name} ({desc})")

    def upload(self, array: np.ndarray, wait: bool = False) -> cl.Event:
        host = np.ascontiguousarray(as_channels(array, self.desc.channels), dtype=self.desc.np_dtype)
        if host.shape != self.desc.shape:
            raise InputError(
                f"{self.name}: array of shape {np.asarray(array).shape} does not fit image {self.desc}"
            )
        with device_errors(f"uploading {self.name}"):
            return cl.enqueue_copy(self.runtime.queue, self.buffer, host, is_blocking=wait)

    def download(self, out: np.ndarray | None = None) -> np.ndarray:
        if out is None:
            out = np.empty(self.desc.shape, dtype=self.desc.np_dtype)
        with device_errors(f"downloading {self.name}"):
            cl.enqueue_copy(self.runtime.queue, out, self.buffer, is_blocking=True)
        return out

    @classmethod
    def from_array(cls, runtime, array: np.ndarray, channels: int | None = None, dtype: str = "float32",
                   name: str = "image") -> "DeviceImage":
        a = np.asarray(array)
        h, w = a.shape[:2]
        c = channels or (1 if a.ndim == 2 else (4 if a.shape[2] == 3 else a.shape[2]))
        img = cls(runtime, ImageDesc(w, h, c, dtype), name=name)
        img.upload(a, wait=True)
        return img

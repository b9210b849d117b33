"""The executor: a :class:`clfx.plan.Plan` bound to one device, ready to run frames.

Binding allocates the plan's physical buffers from a :class:`BufferPool` (after checking the total against
the device), builds each step's program through the runtime's cache, creates one ``cl.Kernel`` per step and
sets its arguments - each checked against the kernel's signature (count, parameter name, address space,
scalar type) with an error naming the pass, the kernel and the parameter. :meth:`CompiledGraph.rebind`
takes a new plan of the same buffer layout (a numeric setting changed) and only re-sets arguments:
no buffer is reallocated and no program rebuilt unless a step's build options changed.

Executing uploads inputs, enqueues the steps and downloads outputs without blocking: the events of every
transfer are kept until the frame completes, so uploads and downloads overlap other work and the wait
happens once, with the GIL released.
"""
from __future__ import annotations

import logging
import os
from typing import Any, Sequence

import numpy as np
import pyopencl as cl

from clfx.device.errors import device_errors
from clfx.device.memory import BufferPool, ConstTables
from clfx.errors import GraphError, InputError, KernelBuildError
from clfx.graph import FRAME, Const, Ring
from clfx.buffers import as_channels
from clfx.plan import Plan, PlannedStep, Slot, Version

log = logging.getLogger(__name__)

class _Bound:
    """One step on the device: the planned step, its kernel, where FRAME goes, and the launch sizes."""

    __slots__ = ("step", "program_key", "kernel", "frame_slots", "global_size", "local_size")

    def __init__(self, step: PlannedStep, program_key: str, kernel: cl.Kernel, frame_slots: list[int],
                 global_size: tuple[int, ...], local_size: tuple[int, ...] | None) -> None:
        self.step, self.program_key, self.kernel = step, program_key, kernel
        self.frame_slots, self.global_size, self.local_size = frame_slots, global_size, local_size


def _type_name(t: str) -> str:
    """A driver's parameter type name without qualifiers or pointer marks (``float4``, ``clfx_effects``)."""
    t = t.replace("*", " ").replace("struct ", " ").replace("unsigned int", "uint").replace("unsigned char", "uchar")
    words = [w for w in t.split() if w not in ("const", "restrict", "volatile", "__global", "global",
                                                 "__constant", "constant")]
    return words[-1] if words else t.strip()


class CompiledGraph:
    """A plan bound to one device (see the module docstring)."""

    def __init__(self, runtime, plan: Plan, pool: BufferPool | None = None) -> None:
        self.runtime = runtime
        self._pool = pool or BufferPool(runtime)
        runtime.check_total(plan.total_bytes, f"the {plan.width}x{plan.height} graph",
                            host_bytes=getattr(plan, "host_bytes", 0))
        self._buffers = [self._pool.acquire(n, f"graph buffer {i}") for i, n in enumerate(plan.sizes)]
        self._dummy = self._pool.acquire(16, "dummy")
        self._rings = {name: self._pool.acquire(n, f"ring {name}") for name, n in getattr(plan, "rings", {}).items()}
        self._rings_zeroed = False
        self._consts = ConstTables(runtime, self._pool)
        self._bound: list[_Bound] = []
        self._events: list[tuple[int, cl.Event]] = []
        self._transfers: list[cl.Event] = []
        self._hold: list[np.ndarray] = []
        self._uploaded: set[str] = set()  # inputs stay resident: a later execute may omit them
        self._zeroed = False  # the buffers were zeroed for the warm-up launches (_warm_up)
        self.plan = plan
        self._bind(plan)

    # -- binding -----------------------------------------------------------------------------------------
    def rebind(self, plan: Plan) -> None:
        """Take ``plan`` (same buffer layout: only numeric arguments or build options differ) in place."""
        if plan.layout_key() != self.plan.layout_key():
            raise GraphError("rebind needs a plan with the same passes, sizes and buffers; compile a new graph")
        self.plan = plan
        self._bind(plan)

    def _bind(self, plan: Plan) -> None:
        local = self.runtime.local_size()
        old = self._bound
        bound: list[_Bound] = []
        fresh: list[_Bound] = []
        programs = self.runtime.build_all([step.program for step in plan.steps])  # in parallel where allowed
        for i, (step, (key, prg)) in enumerate(zip(plan.steps, programs)):
            prev = old[i] if i < len(old) else None
            if prev is not None and prev.program_key == key and prev.step.kernel_name == step.kernel_name:
                kern = prev.kernel
            else:
                try:
                    kern = cl.Kernel(prg, step.kernel_name)
                except cl.Error as exc:
                    raise KernelBuildError(f"pass {step.pass_name}: kernel {step.kernel_name!r} is not in "
                                           f"{step.program.filename}: {exc}") from exc
            frame_slots = self._set_args(step, key, kern)
            lsize = step.local_size
            if lsize is None and len(step.global_size) == 2:
                lsize = local
            gsize = step.global_size if lsize is None else tuple(-(-g // l) * l for g, l in zip(step.global_size, lsize))
            bound.append(_Bound(step, key, kern, frame_slots, gsize, lsize))
            if prev is None or prev.kernel is not kern:
                fresh.append(bound[-1])
        self._bound = bound
        self._zero_rings()
        self._consts.sync([a for s in plan.steps for _, a in s.args if isinstance(a, Const)])
        self._warm_up(fresh)

    def _zero_rings(self) -> None:
        """Rings start zero-filled (once: a re-bind keeps what the frames wrote into them)."""
        if self._rings_zeroed or not self._rings:
            return
        with device_errors("clearing the temporal rings"):
            for buf in self._rings.values():
                cl.enqueue_fill_buffer(self.runtime.queue, buf, np.zeros(1, np.uint8), 0, buf.size)
            self.runtime.queue.finish()
        self._rings_zeroed = True

    def _warm_up(self, fresh: list[_Bound]) -> None:
        """Launch each newly bound kernel once on one work-group, at bind time: drivers that finish compiling at
        a kernel's first launch (PoCL builds its work-group function then; Intel's CPU runtime and GPU drivers
        do some of it) do so here rather than in the first frame. The graph's buffers are zeroed first (once), so
        that these launches read defined data; every frame overwrites what they wrote. ``CLFX_WARM_UP=0`` turns
        it off. Not on Oclgrind: a simulator compiles nothing at a first launch, and its value tracking reports
        the zero-filled reads of these launches as uninitialised (the frames themselves are clean)."""
        if not fresh or os.environ.get("CLFX_WARM_UP", "1").strip() == "0" or self.runtime.info.is_oclgrind:
            return
        q = self.runtime.queue
        with device_errors("warming up the graph's kernels"):
            if not self._zeroed:
                for buf in (*self._buffers, self._dummy):  # (not the rings: a warm-up launch may write them)
                    if buf.size:
                        cl.enqueue_fill_buffer(q, buf, np.zeros(1, np.uint8), 0, buf.size)
                self._zeroed = True
            for b in fresh:
                cl.enqueue_nd_range_kernel(q, b.kernel, b.local_size or (1,) * len(b.global_size), b.local_size)
            q.finish()

    def _set_args(self, step: PlannedStep, key: str, kern: cl.Kernel) -> list[int]:
        where = f"pass {step.pass_name}, kernel {step.kernel_name}"
        sig = self.runtime.signature(key, kern, step.kernel_name)
        n = int(kern.num_args)
        if len(step.args) != n:
            names = f" ({', '.join(s[0] for s in sig)})" if sig else ""
            raise GraphError(f"{where}: {len(step.args)} arguments given but the kernel takes {n}{names}")
        frame_slots = []
        for i, (name, a) in enumerate(step.args):
            if sig is not None:
                self._check_arg(where, i, name, a, sig[i])
            if a is FRAME:
                frame_slots.append(i)
                value: Any = np.uint32(0)
            elif isinstance(a, Slot):
                value = self._dummy if a.index is None else self._buffers[a.index]
            elif isinstance(a, Const):
                value = self._consts.buffer(a)
            elif isinstance(a, Ring):
                value = self._rings[a.name]
            else:
                value = a.value
            try:
                kern.set_arg(i, value)
            except cl.Error as exc:
                raise GraphError(f"{where}, parameter {name or i}: rejected by the driver ({a!r}): {exc}") from exc
        return frame_slots

    @staticmethod
    def _check_arg(where: str, i: int, name: str | None, a: Any, param: tuple[str, str, str]) -> None:
        pname, space, ptype = param
        label = f"{where}, parameter {i} ({pname})"
        if name is not None and name != pname:
            raise GraphError(f"{label}: the pass names this argument {name!r}; the kernel's parameter {i} is "
                             f"{pname!r} (arguments are in the kernel's order)")
        is_buffer = isinstance(a, (Slot, Const, Ring))
        if is_buffer and space not in ("global", "constant"):
            raise GraphError(f"{label}: a buffer ({a!r}) given for a {space} {ptype} parameter")
        if not is_buffer and space != "private":
            raise GraphError(f"{label}: {a!r} given for a {space} {ptype} pointer; it needs a buffer")
        if not is_buffer:
            ctype = "uint" if a is FRAME else a.ctype
            want = _type_name(ptype)
            if want != ctype:
                raise GraphError(f"{label}: the kernel takes {ptype}, the pass gives {ctype} ({a!r})")

    # -- running -----------------------------------------------------------------------------------------
    def input_desc(self, name: str):
        return self.plan.input_desc(name)

    def upload(self, name: str, array: np.ndarray) -> None:
        """Enqueue the upload of input ``name`` (non-blocking: the array is held until the frame completes)."""
        v = self.plan.input_versions.get(name)
        if v is None:
            raise InputError(f"{name!r} is not an input of this graph (inputs: {', '.join(self.plan.input_versions)})")
        d = v.desc
        a = np.asarray(array)
        if a.shape[:2] != (d.height, d.width):
            raise InputError(
                f"input {name!r} is {a.shape[1]}x{a.shape[0]} but the graph was compiled for {d.width}x{d.height}"
            )
        host = np.ascontiguousarray(as_channels(a, d.channels), dtype=d.np_dtype)
        self._hold.append(host)
        with device_errors(f"uploading {name}"):
            self._transfers.append(cl.enqueue_copy(self.runtime.queue, self._buffers[v.physical], host,
                                                   is_blocking=False))
        self._uploaded.add(name)

    def execute(self, inputs: dict[str, np.ndarray] | None = None, frame: int = 0,
                capture: Sequence[str] = (), download: bool = True) -> dict[str, np.ndarray]:
        """Upload ``inputs``, enqueue every step, download the outputs (and ``capture``d intermediates).

        ``capture`` names any resource (``"ssao_raw"``, ``"scene_color@1"``); it is copied right after the
        pass that produces it, so it is correct even when its buffer is aliased later.
        """
        inputs = inputs or {}
        missing = [n for n, v in self.plan.input_versions.items()
                   if v.readers and n not in inputs and n not in self._uploaded]
        if missing:
            raise InputError(f"missing graph inputs: {', '.join(missing)}")
        captures: dict[int, list[tuple[str, Version]]] = {}
        for c in capture:
            v = self.plan.version(c)
            if v is None:
                raise GraphError(f"cannot capture {c!r}: no such resource in the compiled graph")
            captures.setdefault(-1 if v.producer is None else v.producer, []).append((c, v))
        q = self.runtime.queue
        results: dict[str, np.ndarray] = {}
        try:
            for name, arr in inputs.items():
                self.upload(name, arr)
            with device_errors("running the graph"):
                for c, v in captures.pop(-1, []):  # inputs: read before anything runs
                    results[c] = self._enqueue_read(v)
                self._events = []
                last = -1
                for b in self._bound:
                    k = b.step.pass_index
                    if k != last and last in captures:
                        for c, v in captures[last]:
                            results[c] = self._enqueue_read(v)
                    last = k
                    for i in b.frame_slots:
                        b.kernel.set_arg(i, np.uint32(frame & 0xFFFFFFFF))
                    self._events.append((k, cl.enqueue_nd_range_kernel(q, b.kernel, b.global_size, b.local_size)))
                if last in captures:
                    for c, v in captures[last]:
                        results[c] = self._enqueue_read(v)
                if download:
                    for name, v in self.plan.outputs.items():
                        results[name] = self._enqueue_read(v)
                self._wait()
        finally:
            self._transfers = []
            self._hold = []
        return results

    def _wait(self) -> None:
        """Wait once for the frame (the GIL is released), then drop the transfer events."""
        self.runtime.queue.finish()
        self._transfers = []

    def _enqueue_read(self, v: Version) -> np.ndarray:
        out = np.empty(v.desc.shape, dtype=v.desc.np_dtype)
        self._transfers.append(cl.enqueue_copy(self.runtime.queue, out, self._buffers[v.physical], is_blocking=False))
        return out

    def read(self, name: str) -> np.ndarray:
        """Read back an output, input or kept resource after :meth:`execute`."""
        v = self.plan.version(name)
        if v is None:
            raise GraphError(f"no resource {name!r} in the compiled graph")
        if v.kind == "transient":
            raise GraphError(f"{name!r} is an aliased transient; compile with keep=[{name!r}] or use capture=")
        with device_errors(f"reading back {name}"):
            out = self._enqueue_read(v)
            self._wait()
        return out

    def buffer(self, name: str) -> cl.Buffer:
        v = self.plan.version(name)
        if v is None:
            raise GraphError(f"no resource {name!r} in the compiled graph")
        return self._buffers[v.physical]

    def release(self) -> None:
        """Hand this graph's buffers and tables back to its pool (for a recompile with other settings)."""
        for b in self._buffers + [self._dummy] + list(self._rings.values()):
            self._pool.release(b)
        self._rings = {}
        self._consts.release()
        self._buffers = []

    # -- introspection -------------------------------------------------------------------------------------
    def pass_times_ms(self) -> dict[str, float]:
        """Device time per pass of the last execute, from OpenCL profiling events (milliseconds)."""
        times: dict[str, float] = {}
        with device_errors("reading profiling events"):
            for k, ev in self._events:
                name = self.plan.passes[k].name
                times[name] = times.get(name, 0.0) + (ev.profile.end - ev.profile.start) * 1e-6
        return times

    def kernel_times_ms(self) -> list[tuple[str, str, float]]:
        """Device time of every kernel launch of the last execute, in order: (pass, kernel, milliseconds)."""
        out = []
        with device_errors("reading profiling events"):
            for b, (k, ev) in zip(self._bound, self._events):
                out.append((self.plan.passes[k].name, b.kernel.function_name, (ev.profile.end - ev.profile.start) * 1e-6))
        return out

    def kernel_count(self) -> int:
        return len(self._bound)

    def plan_text(self) -> str:
        return self.plan.plan_text(self.runtime.info.short())

    def to_dot(self) -> str:
        return self.plan.to_dot()

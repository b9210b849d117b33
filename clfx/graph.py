"""The render graph: passes declare the resources they read and write; compile orders, culls, allocates.

Three phases, after Frostbite's FrameGraph (O'Donnell, GDC 2017):

* **setup** - :meth:`RenderGraph.add_input`, :meth:`RenderGraph.add_pass`, :meth:`RenderGraph.add_output`.
  A pass lists :class:`Read` and :class:`Resource` (write) declarations by resource name.
* **compile** - :meth:`RenderGraph.compile` validates (a read with no producer, a cycle, a size or format
  mismatch: each a :class:`GraphError` naming the pass and resource), versions writes (writing a name that
  exists makes a new version, so read-modify-write never shares a buffer), orders passes, culls what no
  output needs, computes lifetimes, aliases transients whose lifetimes do not overlap, and creates one
  ``cl.Kernel`` per step with its constant arguments set.
* **execute** - :meth:`CompiledGraph.execute` uploads inputs, enqueues the steps and downloads outputs.

A read resolves to the latest version written by a pass added *before* the reader; if no earlier pass
writes it, to the first version written by a later pass (so single-writer resources may be added in any
order); else to a graph input. Optional reads with no producer fall back to the pass's neutral value.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import pyopencl as cl

from clfx.errors import DeviceError, GraphError, InputError
from clfx.images import BufferPool, ImageDesc, as_channels

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------------------
# declarations
# ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Resource:
    """A resource a pass writes (or a graph input): name, storage and size.

    ``scale`` is relative to the frame (1, 1/2, 1/4...; a side is ``ceil(side * scale)``, at least 1);
    ``size`` is an absolute (width, height) and wins over ``scale``.
    """

    name: str
    channels: int = 4
    dtype: str = "float32"
    scale: float = 1.0
    size: tuple[int, int] | None = None

    def desc(self, width: int, height: int) -> ImageDesc:
        if self.size is not None:
            w, h = self.size
        else:
            w = max(1, int(np.ceil(width * self.scale - 1e-9)))
            h = max(1, int(np.ceil(height * self.scale - 1e-9)))
        return ImageDesc(int(w), int(h), self.channels, self.dtype)


@dataclass(frozen=True)
class Read:
    """A resource a pass reads. ``scale`` (relative to the frame) and ``channels`` constrain what it accepts."""

    name: str
    optional: bool = False
    scale: float | None = None
    channels: tuple[int, ...] | None = None


class _FrameArg:
    """Placeholder in a step's arguments for the frame number (set at every execute)."""

    def __repr__(self) -> str:
        return "FRAME"


FRAME = _FrameArg()


@dataclass
class Step:
    """One kernel launch of a pass: the kernel (file and name, or source text), sizes and arguments.

    ``args`` are in the kernel's order: ``cl.Buffer`` objects (from :meth:`PassContext.buffer`), numpy
    scalars (``np.int32``, ``np.float32``, ``np.uint32``) or :data:`FRAME`.
    """

    kernel_name: str
    global_size: tuple[int, ...]
    args: list[Any]
    kernel_file: str | Path | None = None
    options: tuple[str, ...] = ()
    source: str | None = None
    source_name: str | None = None
    include_dirs: tuple[str, ...] = ()
    local_size: tuple[int, ...] | None = None


class Pass:
    """Base class of every graph pass (built-in or user-defined).

    Subclasses set :attr:`reads` and :attr:`writes` (and :attr:`internals`, transients used only inside
    the pass) and implement :meth:`steps`. A pass whose :attr:`enabled` is False is culled.
    """

    reads: tuple[Read, ...] = ()
    writes: tuple[Resource, ...] = ()
    internals: tuple[Resource, ...] = ()

    def __init__(self, name: str | None = None) -> None:
        self.name = name or type(self).__name__

    @property
    def enabled(self) -> bool:
        return True

    def steps(self, ctx: "PassContext") -> list[Step]:
        raise NotImplementedError

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        """The pass's internal transients for a ``width`` x ``height`` frame (default: :attr:`internals`).

        Override when how many there are depends on the frame size (e.g. a mip chain).
        """
        return tuple(self.internals)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


# ---------------------------------------------------------------------------------------------------
# compile-time records
# ---------------------------------------------------------------------------------------------------
@dataclass
class _Version:
    name: str
    version: int
    desc: ImageDesc
    producer: int | None  # index into the ordered passes, None for graph inputs
    kind: str  # "input", "output", "kept", "transient"
    readers: list[int] = field(default_factory=list)
    physical: int = -1

    @property
    def key(self) -> str:
        return f"{self.name}@{self.version}"

    @property
    def lifetime(self) -> tuple[int, int]:
        first = -1 if self.producer is None else self.producer
        return first, max([first] + self.readers)


class PassContext:
    """What a pass sees while it builds its steps: sizes, formats and buffers of its reads and writes.

    ``buffer(name)``/``desc(name)`` give the version the pass *reads* when it reads ``name``, else the one
    it writes; ``output(name)`` always gives the version it writes (for read-modify-write passes).
    """

    def __init__(self, graph: "CompiledGraph", pass_index: int, reads: dict[str, _Version | None],
                 writes: dict[str, _Version]) -> None:
        self._graph = graph
        self.pass_index = pass_index
        self._reads = reads
        self._writes = writes
        self.runtime = graph.runtime
        self.width = graph.width
        self.height = graph.height

    def _lookup(self, name: str) -> _Version | None:
        if name in self._reads:
            return self._reads[name]
        if name in self._writes:
            return self._writes[name]
        raise GraphError(f"pass {self._graph.passes[self.pass_index].name} did not declare {name!r}")

    def has(self, name: str) -> bool:
        return self._lookup(name) is not None

    def desc(self, name: str) -> ImageDesc | None:
        v = self._lookup(name)
        return None if v is None else v.desc

    def buffer(self, name: str) -> cl.Buffer:
        """The buffer of ``name`` (the read version); a 16-byte dummy for an absent optional read."""
        v = self._lookup(name)
        if v is None:
            return self._graph._dummy
        return self._graph._buffers[v.physical]

    def output(self, name: str) -> cl.Buffer:
        """The buffer of the version of ``name`` this pass writes."""
        if name not in self._writes:
            raise GraphError(f"pass {self._graph.passes[self.pass_index].name} does not write {name!r}")
        return self._graph._buffers[self._writes[name].physical]

    def output_desc(self, name: str) -> ImageDesc:
        return self._writes[name].desc

    def defines(self, name: str, prefix: str) -> tuple[str, ...]:
        """``-DHAS_PREFIX=0/1 -DPREFIX_CH=.. -DPREFIX_HALF=..`` for resource ``name``."""
        d = self.desc(name)
        if d is None:
            return (f"-DHAS_{prefix}=0", f"-D{prefix}_CH=4", f"-D{prefix}_HALF=0")
        return (f"-DHAS_{prefix}=1",) + d.build_defines(prefix)

    def size_args(self, name: str) -> list[np.int32]:
        d = self.desc(name)
        return [np.int32(1), np.int32(1)] if d is None else [np.int32(d.width), np.int32(d.height)]

    def grid(self, name: str | None = None) -> tuple[int, int]:
        d = self.desc(name) if name else None
        return (d.width, d.height) if d else (self.width, self.height)


# ---------------------------------------------------------------------------------------------------
# setup
# ---------------------------------------------------------------------------------------------------
class RenderGraph:
    """Setup phase: inputs, passes (in insertion order) and outputs. See the module docstring."""

    def __init__(self) -> None:
        self.inputs: dict[str, Resource] = {}
        self.passes: list[Pass] = []
        self.outputs: list[str] = []

    def add_input(self, name: str, channels: int = 4, dtype: str = "float32", scale: float = 1.0,
                  size: tuple[int, int] | None = None) -> Resource:
        res = Resource(name, channels, dtype, scale, size)
        res.desc(1, 1)  # validates channels and dtype
        self.inputs[name] = res
        return res

    def add_pass(self, p: Pass, before: str | None = None, after: str | None = None) -> Pass:
        """Add ``p`` at the end, or just before/after the pass named ``before``/``after``."""
        if not isinstance(p, Pass):
            raise GraphError(f"add_pass needs a clfx.graph.Pass, got {type(p).__name__}")
        if any(q.name == p.name for q in self.passes):
            raise GraphError(f"a pass named {p.name!r} is already in the graph; give the new one another name")
        if before is not None and after is not None:
            raise GraphError("add_pass takes before= or after=, not both")
        anchor = before or after
        if anchor is None:
            self.passes.append(p)
        else:
            i = self.index(anchor)
            self.passes.insert(i if before else i + 1, p)
        return p

    def index(self, name: str) -> int:
        for i, q in enumerate(self.passes):
            if q.name == name:
                return i
        raise GraphError(f"no pass named {name!r} in the graph (passes: {', '.join(q.name for q in self.passes)})")

    def get_pass(self, name: str) -> Pass:
        return self.passes[self.index(name)]

    def remove_pass(self, name: str) -> Pass:
        return self.passes.pop(self.index(name))

    def add_output(self, name: str) -> None:
        if name not in self.outputs:
            self.outputs.append(name)

    def compile(self, runtime, width: int, height: int, inputs: dict[str, ImageDesc] | None = None,
                keep: Iterable[str] = (), pool: BufferPool | None = None) -> "CompiledGraph":
        """Validate, order, cull, allocate (with aliasing) and build kernels for a (width, height) frame.

        ``inputs`` overrides the declared descriptors of graph inputs (e.g. half-float files);
        ``keep`` names resources (``"name"`` or ``"name@version"``) that must not be aliased so they can be
        read back after :meth:`CompiledGraph.execute`.
        """
        return CompiledGraph(self, runtime, int(width), int(height), inputs or {}, tuple(keep), pool)


# ---------------------------------------------------------------------------------------------------
# compile + execute
# ---------------------------------------------------------------------------------------------------
class CompiledGraph:
    """A graph compiled for one frame size on one device: only enqueues when executed."""

    def __init__(self, graph: RenderGraph, runtime, width: int, height: int,
                 input_descs: dict[str, ImageDesc], keep: tuple[str, ...], pool: BufferPool | None) -> None:
        if width < 1 or height < 1:
            raise GraphError(f"frame size must be positive, got {width}x{height}")
        self.runtime = runtime
        self.width, self.height = width, height
        self.culled: list[tuple[str, str]] = []
        self._pool = pool or BufferPool(runtime)
        self._plan(graph, input_descs, keep)
        self._allocate()
        self._build()
        self._events: list[tuple[int, cl.Event]] = []
        self._uploaded: set[str] = set()  # inputs stay resident: a later execute may omit them

    # -- planning --------------------------------------------------------------------------------------
    def _plan(self, graph: RenderGraph, input_descs: dict[str, ImageDesc], keep: tuple[str, ...]) -> None:
        active = []
        for p in graph.passes:
            if p.enabled:
                active.append(p)
            else:
                self.culled.append((p.name, "disabled"))
        if not graph.outputs:
            raise GraphError("the graph has no outputs; call add_output(name) for the resources you want")

        # Versions of each name, in insertion order: (pass position, version record).
        history: dict[str, list[tuple[int, _Version]]] = {}
        for name, res in graph.inputs.items():
            desc = input_descs.get(name) or res.desc(self.width, self.height)
            history[name] = [(-1, _Version(name, 0, desc, None, "input"))]
        unknown = set(input_descs) - set(graph.inputs)
        if unknown:
            raise GraphError(f"input descriptors given for undeclared inputs: {', '.join(sorted(unknown))}")
        self._internals = {id(p): p.internal_resources(self.width, self.height) for p in active}
        for pos, p in enumerate(active):
            names = [w.name for w in p.writes] + [r.name for r in self._internals[id(p)]]
            if len(set(names)) != len(names):
                raise GraphError(f"pass {p.name} declares the same resource twice in its writes")
            for w in p.writes:
                hist = history.setdefault(w.name, [])
                # inputs are version 0; writes count up from 1
                version = len(hist) + (0 if w.name in graph.inputs else 1)
                hist.append((pos, _Version(w.name, version, w.desc(self.width, self.height), pos, "transient")))

        # Resolve reads and build dependency edges.
        reads: list[dict[str, _Version | None]] = []
        deps: list[set[int]] = [set() for _ in active]
        for pos, p in enumerate(active):
            bound: dict[str, _Version | None] = {}
            for r in p.reads:
                hist = history.get(r.name, [])
                earlier = [v for (q, v) in hist if q < pos]
                later = [v for (q, v) in hist if q > pos]
                v = earlier[-1] if earlier else (later[0] if later else None)
                if v is None and not r.optional:
                    raise GraphError(
                        f"pass {p.name} reads {r.name!r}, but no enabled pass writes it and it is not a graph input"
                    )
                if v is not None:
                    self._check_read(p, r, v)
                    if v.producer is not None:
                        deps[pos].add(v.producer)
                bound[r.name] = v
            reads.append(bound)

        # Walk back from the outputs: what is needed.
        final: dict[str, _Version] = {}
        for name in graph.outputs:
            hist = history.get(name)
            if not hist:
                raise GraphError(f"output {name!r} is neither written by an enabled pass nor a graph input")
            final[name] = hist[-1][1]
        needed: set[int] = set()
        stack = [v.producer for v in final.values() if v.producer is not None]
        while stack:
            q = stack.pop()
            if q in needed:
                continue
            needed.add(q)
            stack.extend(deps[q])

        # Order the needed passes (Kahn's algorithm, ties by insertion order); a leftover is a cycle.
        order: list[int] = []
        remaining = set(needed)
        while remaining:
            ready = sorted(q for q in remaining if not (deps[q] & remaining))
            if not ready:
                names = ", ".join(active[q].name for q in sorted(remaining))
                raise GraphError(f"the graph has a cycle among passes: {names}")
            order.append(ready[0])
            remaining.discard(ready[0])
        for pos, p in enumerate(active):
            if pos not in needed:
                self.culled.append((p.name, "no output needs it"))

        rank = {q: k for k, q in enumerate(order)}
        self.passes: list[Pass] = [active[q] for q in order]
        self._bindings: list[dict[str, _Version | None]] = []
        versions: dict[str, _Version] = {}
        for name, hist in history.items():
            for _, v in hist:
                if v.producer is None or v.producer in needed:
                    if v.producer is not None:
                        v.producer = rank[v.producer]
                    versions[v.key] = v
        self._write_bindings: list[dict[str, _Version]] = []
        for q in order:
            bound = dict(reads[q])
            for v in bound.values():
                if v is not None:
                    v.readers.append(rank[q])
            written: dict[str, _Version] = {}
            for w in active[q].writes:
                written[w.name] = next(v for v in versions.values() if v.name == w.name and v.producer == rank[q])
            for r in self._internals[id(active[q])]:
                iv = _Version(r.name, 1, r.desc(self.width, self.height), rank[q], "transient")
                iv.readers.append(rank[q])
                versions[f"{active[q].name}:{iv.key}"] = iv
                written[r.name] = iv
            self._bindings.append(bound)
            self._write_bindings.append(written)
        for v in final.values():
            if v.kind != "input":
                v.kind = "output"
        for k in keep:
            v = versions.get(k) or (self._latest(versions, k))
            if v is None:
                raise GraphError(f"cannot keep {k!r}: no such resource in the compiled graph")
            if v.kind == "transient":
                v.kind = "kept"
        self.versions = versions
        self.outputs = dict(final)
        self.input_versions = {v.name: v for v in versions.values() if v.kind == "input"}

    @staticmethod
    def _latest(versions: dict[str, _Version], name: str) -> _Version | None:
        cands = [v for v in versions.values() if v.name == name]
        return max(cands, key=lambda v: v.version) if cands else None

    def _check_read(self, p: Pass, r: Read, v: _Version) -> None:
        if r.scale is not None:
            want = Resource(r.name, scale=r.scale).desc(self.width, self.height)
            if (want.width, want.height) != (v.desc.width, v.desc.height):
                raise GraphError(
                    f"pass {p.name} reads {r.name!r} at {v.desc.width}x{v.desc.height} but needs "
                    f"{want.width}x{want.height} (scale {r.scale:g} of the {self.width}x{self.height} frame)"
                )
        if r.channels is not None and v.desc.channels not in r.channels:
            raise GraphError(
                f"pass {p.name} reads {r.name!r} with {v.desc.channels} channel(s) but accepts "
                f"{'/'.join(map(str, r.channels))}"
            )

    # -- memory ----------------------------------------------------------------------------------------
    def _allocate(self) -> None:
        """Dedicated buffers for inputs, outputs and kept resources; greedy best-fit aliasing of the rest."""
        sizes: list[int] = []
        transients = sorted((v for v in self.versions.values() if v.kind == "transient"),
                            key=lambda v: (v.lifetime[0], v.key))
        for v in self.versions.values():
            if v.kind != "transient":
                v.physical = len(sizes)
                sizes.append(v.desc.nbytes)
        active: list[_Version] = []
        free: list[int] = []
        for v in transients:
            first, _ = v.lifetime
            for a in [a for a in active if a.lifetime[1] < first]:
                active.remove(a)
                free.append(a.physical)
            fits = [pid for pid in free if sizes[pid] >= v.desc.nbytes]
            if fits:
                pid = min(fits, key=lambda i: sizes[i])
                free.remove(pid)
            else:
                pid = len(sizes)
                sizes.append(v.desc.nbytes)
            v.physical = pid
            active.append(v)
        self.transient_bytes_unaliased = sum(v.desc.nbytes for v in transients)
        transient_ids = {v.physical for v in transients}
        self.transient_bytes = sum(sizes[i] for i in transient_ids)
        self.total_bytes = sum(sizes)
        self.runtime.check_total(self.total_bytes, f"the {self.width}x{self.height} graph")
        self._sizes = sizes
        self._buffers = [self._pool.acquire(n, f"graph buffer {i}") for i, n in enumerate(sizes)]
        self._dummy = self._pool.acquire(16, "dummy")

    def release(self) -> None:
        """Hand this plan's buffers back to its pool (for a recompile with other settings)."""
        for b in self._buffers + [self._dummy]:
            self._pool.release(b)
        self._buffers = []

    # -- kernels -----------------------------------------------------------------------------------------
    def _build(self) -> None:
        self._steps: list[tuple[int, Step, cl.Kernel, list[int]]] = []
        local = self.runtime_local_size()
        for k, p in enumerate(self.passes):
            ctx = PassContext(self, k, self._bindings[k], self._write_bindings[k])
            for step in p.steps(ctx):
                if step.source is not None:
                    prg = self.runtime.build_source(step.source, step.source_name or f"<{p.name}>",
                                                    step.options, step.include_dirs)
                else:
                    prg = self.runtime.program(step.kernel_file, step.options, step.include_dirs)
                try:
                    kern = cl.Kernel(prg, step.kernel_name)
                except cl.Error as exc:
                    raise GraphError(f"pass {p.name}: kernel {step.kernel_name!r} not in its program: {exc}") from exc
                frame_slots = []
                for i, a in enumerate(step.args):
                    if a is FRAME:
                        frame_slots.append(i)
                        a = np.uint32(0)
                    try:
                        kern.set_arg(i, a)
                    except cl.Error as exc:
                        raise GraphError(f"pass {p.name}: argument {i} of {step.kernel_name} rejected: {exc}") from exc
                if step.local_size is None and len(step.global_size) == 2:
                    step.local_size = local
                if step.local_size is not None:
                    step.global_size = tuple(
                        -(-g // l) * l for g, l in zip(step.global_size, step.local_size)
                    )
                self._steps.append((k, step, kern, frame_slots))

    def runtime_local_size(self) -> tuple[int, int]:
        limit = int(self.runtime.device.max_work_group_size)
        return (16, 8) if limit >= 128 else (limit, 1)

    # -- execute -----------------------------------------------------------------------------------------
    def input_desc(self, name: str) -> ImageDesc:
        return self.input_versions[name].desc

    def upload(self, name: str, array: np.ndarray) -> None:
        v = self.input_versions.get(name)
        if v is None:
            raise InputError(f"{name!r} is not an input of this graph (inputs: {', '.join(self.input_versions)})")
        d = v.desc
        a = np.asarray(array)
        if a.shape[:2] != (d.height, d.width):
            raise InputError(
                f"input {name!r} is {a.shape[1]}x{a.shape[0]} but the graph was compiled for {d.width}x{d.height}"
            )
        host = np.ascontiguousarray(as_channels(a, d.channels), dtype=d.np_dtype)
        self._hold.append(host)
        cl.enqueue_copy(self.runtime.queue, self._buffers[v.physical], host, is_blocking=False)
        self._uploaded.add(name)

    def execute(self, inputs: dict[str, np.ndarray] | None = None, frame: int = 0,
                capture: Sequence[str] = (), download: bool = True) -> dict[str, np.ndarray]:
        """Upload ``inputs``, enqueue every step, download the outputs (and ``capture``d intermediates).

        ``capture`` names any resource (``"ssao_raw"``, ``"scene_color@1"``); it is copied right after the
        pass that produces it, so it is correct even when its buffer is aliased later.
        """
        self._hold: list[np.ndarray] = []
        inputs = inputs or {}
        missing = [n for n, v in self.input_versions.items()
                   if v.readers and n not in inputs and n not in self._uploaded]
        if missing:
            raise InputError(f"missing graph inputs: {', '.join(missing)}")
        captures: dict[int, list[tuple[str, _Version]]] = {}
        for c in capture:
            v = self.versions.get(c) or self._latest(self.versions, c)
            if v is None:
                raise GraphError(f"cannot capture {c!r}: no such resource in the compiled graph")
            captures.setdefault(-1 if v.producer is None else v.producer, []).append((c, v))
        q = self.runtime.queue
        results: dict[str, np.ndarray] = {}
        try:
            for name, arr in inputs.items():
                self.upload(name, arr)
            for c, v in captures.get(-1, []):
                results[c] = self._enqueue_read(v)
            self._events = []
            last = -1
            for k, step, kern, frame_slots in self._steps:
                if k != last and last in captures:
                    for c, v in captures[last]:
                        results[c] = self._enqueue_read(v)
                last = k
                for i in frame_slots:
                    kern.set_arg(i, np.uint32(frame & 0xFFFFFFFF))
                ev = cl.enqueue_nd_range_kernel(q, kern, step.global_size, step.local_size)
                self._events.append((k, ev))
            if last in captures:
                for c, v in captures[last]:
                    results[c] = self._enqueue_read(v)
            if download:
                for name, v in self.outputs.items():
                    results[name] = self._enqueue_read(v)
            q.finish()
        except cl.MemoryError as exc:
            raise DeviceError(f"out of device memory while running the graph: {exc}") from exc
        except cl.Error as exc:
            raise DeviceError(f"OpenCL error while running the graph: {exc}") from exc
        finally:
            self._hold = []
        return results

    def _enqueue_read(self, v: _Version) -> np.ndarray:
        out = np.empty(v.desc.shape, dtype=v.desc.np_dtype)
        cl.enqueue_copy(self.runtime.queue, out, self._buffers[v.physical], is_blocking=False)
        return out

    def read(self, name: str) -> np.ndarray:
        """Read back an output, input or kept resource after :meth:`execute`."""
        v = self.versions.get(name) or self._latest(self.versions, name)
        if v is None:
            raise GraphError(f"no resource {name!r} in the compiled graph")
        if v.kind == "transient":
            raise GraphError(f"{name!r} is an aliased transient; compile with keep=[{name!r}] or use capture=")
        out = self._enqueue_read(v)
        self.runtime.queue.finish()
        return out

    def buffer(self, name: str) -> cl.Buffer:
        v = self.versions.get(name) or self._latest(self.versions, name)
        if v is None:
            raise GraphError(f"no resource {name!r} in the compiled graph")
        return self._buffers[v.physical]

    # -- introspection -------------------------------------------------------------------------------------
    def pass_times_ms(self) -> dict[str, float]:
        """Device time per pass of the last execute, from OpenCL profiling events (milliseconds)."""
        times: dict[str, float] = {}
        for k, ev in self._events:
            name = self.passes[k].name
            times[name] = times.get(name, 0.0) + (ev.profile.end - ev.profile.start) * 1e-6
        return times

    def kernel_count(self) -> int:
        return len(self._steps)

    def plan_text(self) -> str:
        mib = 2.0**20
        lines = [f"render graph: {self.width}x{self.height} on {self.runtime.info.short()}"]
        for k, p in enumerate(self.passes):
            b, wb = self._bindings[k], self._write_bindings[k]
            rd = []
            for r in p.reads:
                v = b.get(r.name)
                rd.append(f"{r.name}(absent: neutral)" if v is None else v.key)
            wr = [f"{wb[w.name].key} [{wb[w.name].desc}] -> buf{wb[w.name].physical}" for w in p.writes]
            nk = sum(1 for s in self._steps if s[0] == k)
            lines.append(f"  {k + 1}. {p.name} ({nk} kernel{'s' if nk != 1 else ''})")
            lines.append(f"       reads:  {', '.join(rd) or '-'}")
            lines.append(f"       writes: {', '.join(wr) or '-'}")
            for r in self._internals[id(p)]:
                v = wb[r.name]
                lines.append(f"       internal: {r.name} [{v.desc}] -> buf{v.physical}")
        for name, why in self.culled:
            lines.append(f"  culled: {name} ({why})")
        ins = ", ".join(f"{v.key} [{v.desc}]" for v in self.input_versions.values())
        lines.append(f"  inputs: {ins or '-'}")
        lines.append(f"  outputs: {', '.join(f'{v.key} [{v.desc}]' for v in self.outputs.values())}")
        lines.append(
            f"  transient memory: {self.transient_bytes / mib:.2f} MiB with aliasing, "
            f"{self.transient_bytes_unaliased / mib:.2f} MiB without; all buffers {self.total_bytes / mib:.2f} MiB"
        )
        return "\n".join(lines)

    def to_dot(self) -> str:
        """The compiled plan as Graphviz DOT: passes are boxes, resource versions ellipses."""
        out = ["digraph clfx {", "  rankdir=LR;", '  node [fontname="Helvetica"];']
        for key, v in self.versions.items():
            shape = {"input": "invhouse", "output": "house"}.get(v.kind, "ellipse")
            out.append(f'  "{key}" [shape={shape}, label="{key}\\n{v.desc}\\nbuf{v.physical}"];')
        for k, p in enumerate(self.passes):
            pid = f"pass:{p.name}"
            out.append(f'  "{pid}" [shape=box, style=filled, fillcolor="#dde8f5", label="{k + 1}. {p.name}"];')
            b = self._bindings[k]
            for r in p.reads:
                v = b.get(r.name)
                if v is not None:
                    out.append(f'  "{self._key_of(v)}" -> "{pid}";')
            for w in p.writes:
                out.append(f'  "{pid}" -> "{self._key_of(self._write_bindings[k][w.name])}";')
        for name, why in self.culled:
            out.append(f'  "culled:{name}" [shape=box, style=dashed, label="{name}\\n(culled: {why})"];')
        out.append("}")
        return "\n".join(out)

    def _key_of(self, v: _Version) -> str:
        for key, w in self.versions.items():
            if w is v:
                return key
        return v.key

"""Planning a render graph, in pure Python: validate, version, cull, order, bind, alias, describe.

:class:`Plan` turns a :class:`clfx.graph.RenderGraph` and a frame size into everything an executor needs
and nothing device-specific: the ordered passes, every resource version with its lifetime and physical
buffer slot (greedy best-fit aliasing of transients whose lifetimes do not overlap), and each kernel step
with its arguments resolved to slots, constant tables and typed scalars. It imports no OpenCL, so
``clfx graph``, ``clfx graph --dot`` and every planning test run on a machine without a driver.

A read resolves to the latest version written by a pass added *before* the reader; if no earlier pass
writes it, to the first version written by a later pass (so single-writer resources may be added in any
order); else to a graph input. Optional reads with no producer fall back to the pass's neutral value.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from clfx.buffers import ImageDesc
from clfx.errors import GraphError, KernelBuildError
from clfx.graph import (
    F32,
    FRAME,
    I32,
    U32,
    Arg,
    Buf,
    Cam,
    Const,
    Out,
    Pass,
    Read,
    RenderGraph,
    Resource,
    Ring,
    Scalar,
    Step,
)

#: where the shipped kernels live (the executor adds it to every build's include path)
KERNEL_DIR = Path(__file__).resolve().parent / "kernels"


# ---------------------------------------------------------------------------------------------------
# records
# ---------------------------------------------------------------------------------------------------
@dataclass
class Version:
    """One version of a resource: its storage, producer, readers and the physical buffer slot it uses."""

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


@dataclass(frozen=True)
class Slot:
    """A buffer argument resolved by the plan: physical slot ``index`` (None: the dummy) and what it holds."""

    index: int | None
    what: str


@dataclass(frozen=True)
class Program:
    """What to build: a shipped/user ``.cl`` file or source text, with its options and include folders."""

    path: str | None
    source: str | None
    filename: str
    options: tuple[str, ...]
    include_dirs: tuple[str, ...]

    def text(self) -> str:
        if self.source is not None:
            return self.source
        try:
            return Path(self.path).read_text()
        except OSError as exc:
            raise KernelBuildError(f"cannot read kernel source {self.path}: {exc}") from exc


@dataclass
class PlannedStep:
    """One kernel launch, ready to bind: ``args`` are (parameter name or None, Slot | Const | Scalar | FRAME)."""

    pass_index: int
    pass_name: str
    kernel_name: str
    program: Program
    global_size: tuple[int, ...]
    local_size: tuple[int, ...] | None
    args: list[tuple[str | None, Any]]


# ---------------------------------------------------------------------------------------------------
# what a pass sees
# ---------------------------------------------------------------------------------------------------
class PassContext:
    """What a pass sees while it declares its steps: the frame size and the descriptors of its reads and
    writes. ``desc(name)`` gives the version the pass *reads* when it reads ``name``, else the one it
    writes; ``output_desc(name)`` always the one it writes. ``buffer``/``output`` are the symbolic
    :class:`Buf`/:class:`Out` of a name (checked here: a pass may only name what it declared)."""

    def __init__(self, pass_: Pass, width: int, height: int, reads: dict[str, Version | None],
                 writes: dict[str, Version]) -> None:
        self.pass_ = pass_
        self.width = width
        self.height = height
        self._reads = reads
        self._writes = writes

    def _lookup(self, name: str) -> Version | None:
        if name in self._reads:
            return self._reads[name]
        if name in self._writes:
            return self._writes[name]
        raise GraphError(f"pass {self.pass_.name} did not declare {name!r}")

    def has(self, name: str) -> bool:
        return self._lookup(name) is not None

    def desc(self, name: str) -> ImageDesc | None:
        v = self._lookup(name)
        return None if v is None else v.desc

    def output_desc(self, name: str) -> ImageDesc:
        if name not in self._writes:
            raise GraphError(f"pass {self.pass_.name} does not write {name!r}")
        return self._writes[name].desc

    def buffer(self, name: str) -> Buf:
        self._lookup(name)
        return Buf(name)

    def output(self, name: str) -> Out:
        self.output_desc(name)
        return Out(name)

    def defines(self, name: str, prefix: str) -> tuple[str, ...]:
        """``-DHAS_PREFIX=0/1 -DPREFIX_CH=.. -DPREFIX_HALF=..`` for resource ``name``."""
        d = self.desc(name)
        if d is None:
            return (f"-DHAS_{prefix}=0", f"-D{prefix}_CH=4", f"-D{prefix}_HALF=0")
        return (f"-DHAS_{prefix}=1",) + d.build_defines(prefix)

    def size_args(self, name: str) -> list[Scalar]:
        d = self.desc(name)
        return [I32(1), I32(1)] if d is None else [I32(d.width), I32(d.height)]

    def grid(self, name: str | None = None) -> tuple[int, int]:
        d = self.desc(name) if name else None
        return (d.width, d.height) if d else (self.width, self.height)


# ---------------------------------------------------------------------------------------------------
# the plan
# ---------------------------------------------------------------------------------------------------
class Plan:
    """A render graph planned for one frame size; see the module docstring. Built by
    :meth:`RenderGraph.plan`; an executor (:meth:`clfx.device.Runtime.load`) makes it runnable."""

    def __init__(self, graph: RenderGraph, width: int, height: int, input_descs: dict[str, ImageDesc] | None = None,
                 keep: tuple[str, ...] = ()) -> None:
        if width < 1 or height < 1:
            raise GraphError(f"frame size must be positive, got {width}x{height}")
        self.width, self.height = width, height
        self.culled: list[tuple[str, str]] = []
        input_descs = input_descs or {}
        active = self._enabled_passes(graph)
        history = self._declare_versions(graph, active, input_descs)
        reads, deps = self._resolve_reads(active, history)
        final, needed = self._walk_back(graph, history, deps)
        order = self._order(active, needed, deps)
        self._bind(active, order, needed, history, reads)
        self._mark(final, keep)
        self._alias()
        self.steps = self._declare_steps()

    # -- the named planning steps ----------------------------------------------------------------------
    def _enabled_passes(self, graph: RenderGraph) -> list[Pass]:
        active = []
        for p in graph.passes:
            if p.enabled:
                active.append(p)
            else:
                self.culled.append((p.name, "disabled"))
        if not graph.outputs:
            raise GraphError("the graph has no outputs; call add_output(name) for the resources you want")
        return active

    def _declare_versions(self, graph: RenderGraph, active: list[Pass], input_descs: dict[str, ImageDesc]
                          ) -> dict[str, list[tuple[int, Version]]]:
        """Versions of each name, in insertion order: (pass position, version). Inputs are version 0;
        each write makes the next version."""
        unknown = set(input_descs) - set(graph.inputs)
        if unknown:
            raise GraphError(f"input descriptors given for undeclared inputs: {', '.join(sorted(unknown))}")
        history: dict[str, list[tuple[int, Version]]] = {}
        for name, res in graph.inputs.items():
            desc = input_descs.get(name) or res.desc(self.width, self.height)
            history[name] = [(-1, Version(name, 0, desc, None, "input"))]
        self._internals = {id(p): p.internal_resources(self.width, self.height) for p in active}
        for pos, p in enumerate(active):
            names = [w.name for w in p.writes] + [r.name for r in self._internals[id(p)]]
            if len(set(names)) != len(names):
                raise GraphError(f"pass {p.name} declares the same resource twice in its writes")
            for w in p.writes:
                hist = history.setdefault(w.name, [])
                version = len(hist) + (0 if w.name in graph.inputs else 1)
                hist.append((pos, Version(w.name, version, w.desc(self.width, self.height), pos, "transient")))
        return history

    def _resolve_reads(self, active: list[Pass], history: dict[str, list[tuple[int, Version]]]
                       ) -> tuple[list[dict[str, Version | None]], list[set[int]]]:
        """Each read bound to a version (checked against its Read constraints), and the dependency edges."""
        reads: list[dict[str, Version | None]] = []
        deps: list[set[int]] = [set() for _ in active]
        for pos, p in enumerate(active):
            bound: dict[str, Version | None] = {}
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
        return reads, deps

    def _walk_back(self, graph: RenderGraph, history: dict[str, list[tuple[int, Version]]], deps: list[set[int]]
                   ) -> tuple[dict[str, Version], set[int]]:
        """The final version of each output, and every pass they need (walking dependencies back)."""
        final: dict[str, Version] = {}
        for name in graph.outputs:
            hist = history.get(name)
            if not hist:
                raise GraphError(f"output {name!r} is neither written by an enabled pass nor a graph input")
            final[name] = hist[-1][1]
        needed: set[int] = set()
        stack = [v.producer for v in final.values() if v.producer is not None]
        while stack:
            q = stack.pop()
            if q not in needed:
                needed.add(q)
                stack.extend(deps[q])
        self._final = final
        return final, needed

    def _order(self, active: list[Pass], needed: set[int], deps: list[set[int]]) -> list[int]:
        """Kahn's algorithm over the needed passes, ties by insertion order; a leftover is a cycle."""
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
        return order

    def _bind(self, active: list[Pass], order: list[int], needed: set[int],
              history: dict[str, list[tuple[int, Version]]], reads: list[dict[str, Version | None]]) -> None:
        """Renumber producers by execution rank; bind each pass's reads, writes and internals to versions."""
        rank = {q: k for k, q in enumerate(order)}
        self.passes: list[Pass] = [active[q] for q in order]
        versions: dict[str, Version] = {}
        for hist in history.values():
            for _, v in hist:
                if v.producer is None or v.producer in needed:
                    if v.producer is not None:
                        v.producer = rank[v.producer]
                    versions[v.key] = v
        self._bindings: list[dict[str, Version | None]] = []
        self._write_bindings: list[dict[str, Version]] = []
        for q in order:
            bound = dict(reads[q])
            for v in bound.values():
                if v is not None:
                    v.readers.append(rank[q])
            written: dict[str, Version] = {}
            for w in active[q].writes:
                written[w.name] = next(v for v in versions.values() if v.name == w.name and v.producer == rank[q])
            for r in self._internals[id(active[q])]:
                iv = Version(r.name, 1, r.desc(self.width, self.height), rank[q], "transient")
                iv.readers.append(rank[q])
                versions[f"{active[q].name}:{iv.key}"] = iv
                written[r.name] = iv
            self._bindings.append(bound)
            self._write_bindings.append(written)
        self.versions = versions

    def _mark(self, final: dict[str, Version], keep: tuple[str, ...]) -> None:
        """Outputs and kept resources get dedicated buffers (never aliased)."""
        for v in final.values():
            if v.kind != "input":
                v.kind = "output"
        for k in keep:
            v = self.version(k)
            if v is None:
                raise GraphError(f"cannot keep {k!r}: no such resource in the compiled graph")
            if v.kind == "transient":
                v.kind = "kept"
        self.outputs = dict(final)
        self.input_versions = {v.name: v for v in self.versions.values() if v.kind == "input"}

    def _alias(self) -> None:
        """Dedicated slots for inputs, outputs and kept resources; greedy best-fit aliasing of the rest."""
        sizes: list[int] = []
        transients = sorted((v for v in self.versions.values() if v.kind == "transient"),
                            key=lambda v: (v.lifetime[0], v.key))
        for v in self.versions.values():
            if v.kind != "transient":
                v.physical = len(sizes)
                sizes.append(v.desc.nbytes)
        live: list[Version] = []
        free: list[int] = []
        for v in transients:
            first, _ = v.lifetime
            for a in [a for a in live if a.lifetime[1] < first]:
                live.remove(a)
                free.append(a.physical)
            fits = [pid for pid in free if sizes[pid] >= v.desc.nbytes]
            if fits:
                pid = min(fits, key=lambda i: sizes[i])
                free.remove(pid)
            else:
                pid = len(sizes)
                sizes.append(v.desc.nbytes)
            v.physical = pid
            live.append(v)
        self.transient_bytes_unaliased = sum(v.desc.nbytes for v in transients)
        self.transient_bytes = sum(sizes[i] for i in {v.physical for v in transients})
        self.total_bytes = sum(sizes)
        # host memory the frame needs beside the device buffers: the input arrays and the read-back outputs,
        # each counted twice (a converted copy on upload, the float32 readback plus the encoder's copy)
        self.host_bytes = 2 * sum(v.desc.nbytes for v in self.versions.values() if v.kind in ("input", "output"))
        self.sizes = sizes

    def _declare_steps(self) -> list[PlannedStep]:
        """Ask each pass for its steps and resolve their symbolic arguments (rings: :class:`Ring`, counted in
        :attr:`total_bytes` and the layout)."""
        self.rings: dict[str, int] = {}
        steps = []
        for k, p in enumerate(self.passes):
            ctx = PassContext(p, self.width, self.height, self._bindings[k], self._write_bindings[k])
            for step in p.steps(ctx):
                steps.append(self._resolve_step(k, p, step))
        self.total_bytes += sum(self.rings.values())
        return steps

    # -- helpers ---------------------------------------------------------------------------------------
    def _check_read(self, p: Pass, r: Read, v: Version) -> None:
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
        if r.dtype is not None and v.desc.dtype != r.dtype:
            raise GraphError(f"pass {p.name} reads {r.name!r} stored as {v.desc.dtype} but needs {r.dtype}")

    def _resolve_step(self, k: int, p: Pass, step: Step) -> PlannedStep:
        where = f"pass {p.name}, kernel {step.kernel_name}"
        if (step.source is None) == (step.kernel_file is None):
            raise GraphError(f"{where}: a step needs kernel_file= or source= (one of them)")
        if step.source is not None:
            prog = Program(None, step.source, step.source_name or f"<{p.name}>", tuple(step.options),
                           tuple(str(d) for d in step.include_dirs))
        else:
            path = Path(step.kernel_file)
            if not path.is_absolute() and not path.exists():
                path = KERNEL_DIR / path
            prog = Program(str(path), None, str(path), tuple(step.options), tuple(str(d) for d in step.include_dirs))
        if isinstance(step.args, Mapping):
            items = list(step.args.items())
        else:
            items = [(None, a) for a in step.args]
        args = []
        for i, (name, a) in enumerate(items):
            label = f"{where}, parameter {name or i}"
            args.append((name, self._resolve_arg(k, a, label)))
        return PlannedStep(k, p.name, step.kernel_name, prog, tuple(int(g) for g in step.global_size),
                           None if step.local_size is None else tuple(step.local_size), args)

    def _resolve_arg(self, k: int, a: Any, label: str) -> Any:
        if a is FRAME or isinstance(a, (Const, Scalar)):
            return a
        if isinstance(a, Ring):
            have = self.rings.setdefault(a.name, a.nbytes)
            if have != a.nbytes:
                raise GraphError(f"{label}: ring {a.name!r} is {a.nbytes} bytes here but {have} bytes in another step")
            return a
        if isinstance(a, np.generic):
            kinds = {np.dtype(np.int32): I32, np.dtype(np.uint32): U32, np.dtype(np.float32): F32}
            make = kinds.get(a.dtype)
            if make is None:
                raise GraphError(f"{label}: numpy {a.dtype} is not a kernel type; use I32, U32, F32, F2 or F4")
            return make(a.item())
        if isinstance(a, Cam):
            try:
                return a.resolve(self.width, self.height)
            except GraphError as exc:
                raise GraphError(f"{label}: {exc}") from None
        if isinstance(a, Buf):
            reads, writes = self._bindings[k], self._write_bindings[k]
            if a.name in reads:
                v = reads[a.name]
            elif a.name in writes:
                v = writes[a.name]
            else:
                raise GraphError(f"{label}: Buf({a.name!r}) is neither read nor written by the pass")
            return Slot(None, f"{a.name} (absent)") if v is None else Slot(v.physical, v.key)
        if isinstance(a, Out):
            v = self._write_bindings[k].get(a.name)
            if v is None:
                raise GraphError(f"{label}: Out({a.name!r}) is not written by the pass")
            return Slot(v.physical, v.key)
        if isinstance(a, Arg):
            raise GraphError(f"{label}: unsupported argument {a!r}")
        raise GraphError(f"{label}: {type(a).__name__} {a!r} is not a kernel argument; use Buf/Out/Const, "
                         f"I32/U32/F32/F2/F4, Struct, Cam or FRAME")

    # -- queries ---------------------------------------------------------------------------------------
    def version(self, name: str) -> Version | None:
        """The version ``name@N``, an internal ``Pass:name@1``, or the latest version of ``name``."""
        v = self.versions.get(name)
        if v is not None:
            return v
        cands = [v for v in self.versions.values() if v.name == name]
        return max(cands, key=lambda v: v.version) if cands else None

    def input_desc(self, name: str) -> ImageDesc:
        return self.input_versions[name].desc

    def kernel_count(self) -> int:
        return len(self.steps)

    def resource_names(self) -> list[str]:
        """Every resource name in the plan (inputs, writes and internals), in plan order."""
        return list(dict.fromkeys(v.name for v in self.versions.values()))

    def layout_key(self) -> tuple:
        """What the executor's buffers depend on: a plan with the same key can be re-bound in place."""
        return (self.width, self.height, tuple(self.sizes), tuple(sorted(self.rings.items())),
                tuple((key, v.kind, v.physical, str(v.desc)) for key, v in self.versions.items()))

    # -- description -----------------------------------------------------------------------------------
    def plan_text(self, device: str | None = None) -> str:
        mib = 2.0**20
        lines = [f"render graph: {self.width}x{self.height}" + (f" on {device}" if device else "")]
        for k, p in enumerate(self.passes):
            b, wb = self._bindings[k], self._write_bindings[k]
            rd = [f"{r.name}(absent: neutral)" if b.get(r.name) is None else b[r.name].key for r in p.reads]
            wr = [f"{wb[w.name].key} [{wb[w.name].desc}] -> buf{wb[w.name].physical}" for w in p.writes]
            nk = sum(1 for s in self.steps if s.pass_index == k)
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
        """The plan as Graphviz DOT: passes are boxes, resource versions ellipses."""
        keys = {id(v): key for key, v in self.versions.items()}
        out = ["digraph clfx {", "  rankdir=LR;", '  node [fontname="Helvetica"];']
        for key, v in self.versions.items():
            shape = {"input": "invhouse", "output": "house"}.get(v.kind, "ellipse")
            out.append(f'  "{key}" [shape={shape}, label="{key}\\n{v.desc}\\nbuf{v.physical}"];')
        for k, p in enumerate(self.passes):
            pid = f"pass:{p.name}"
            out.append(f'  "{pid}" [shape=box, style=filled, fillcolor="#dde8f5", label="{k + 1}. {p.name}"];')
            for r in p.reads:
                v = self._bindings[k].get(r.name)
                if v is not None:
                    out.append(f'  "{keys[id(v)]}" -> "{pid}";')
            for w in p.writes:
                out.append(f'  "{pid}" -> "{keys[id(self._write_bindings[k][w.name])]}";')
        for name, why in self.culled:
            out.append(f'  "culled:{name}" [shape=box, style=dashed, label="{name}\\n(culled: {why})"];')
        out.append("}")
        return "\n".join(out)


def missing_inputs(graph: RenderGraph) -> dict[str, list[Pass]]:
    """Resources that enabled passes read (not optionally) with no enabled producer and no graph input,
    each with the passes that read it, in the order they are first read. Pure: no frame size needed."""
    written = set(graph.inputs)
    for p in graph.passes:
        if p.enabled:
            written.update(w.name for w in p.writes)
    missing: dict[str, list[Pass]] = {}
    for p in graph.passes:
        if p.enabled:
            for r in p.reads:
                if not r.optional and r.name not in written:
                    missing.setdefault(r.name, []).append(p)
    return missing

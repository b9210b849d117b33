"""Render graph declarations: resources, reads, passes, kernel steps and symbolic kernel arguments.

Three phases, after Frostbite's FrameGraph (O'Donnell, GDC 2017), each in its own module:

* **setup** (here) - :meth:`RenderGraph.add_input`, :meth:`RenderGraph.add_pass`,
  :meth:`RenderGraph.add_output`. A pass lists :class:`Read` and :class:`Resource` (write) declarations by
  resource name, and its :meth:`Pass.steps` say what goes into each kernel parameter with symbolic
  arguments: :class:`Buf`, :class:`Out`, :class:`Const`, typed scalars (:func:`I32`, :func:`U32`,
  :func:`F32`, :func:`F2`, :func:`F4`, :class:`Struct`), :class:`Cam` and :data:`FRAME` - never an
  OpenCL object. This module imports no OpenCL.
* **plan** (:mod:`clfx.plan`, pure Python) - validation, versions, culling, ordering, lifetimes, aliasing,
  plan text and DOT.
* **execute** (:mod:`clfx.device.executor`) - buffers, programs, argument binding checked against each
  kernel's signature, enqueueing.

:meth:`RenderGraph.plan` gives the pure plan; :meth:`RenderGraph.compile` plans and hands the plan to a
device runtime (``runtime.load(plan)``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence, Union

import numpy as np

from clfx.buffers import ImageDesc
from clfx.camera import CAMERA_WAYS, Camera
from clfx.errors import GraphError

if TYPE_CHECKING:
    from clfx.camera import Camera
    from clfx.plan import PassContext, Plan


# ---------------------------------------------------------------------------------------------------
# resources
# ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Resource:
    """A resource a pass writes (or a graph input): name, storage and size.

    ``scale`` is relative to the frame (1, 1/2, 1/4...; a side is ``ceil(side * scale)``, at least 1);
    ``size`` is an absolute (width, height) and wins over ``scale``. ``planes`` > 1 stacks that many images of
    that size one below the other (rows ``k * h .. k * h + h - 1``: the Cryptomatte ranks).
    """

    name: str
    channels: int = 4
    dtype: str = "float32"
    scale: float = 1.0
    size: tuple[int, int] | None = None
    planes: int = 1

    def desc(self, width: int, height: int) -> ImageDesc:
        if self.size is not None:
            w, h = self.size
        else:
            w = max(1, int(np.ceil(width * self.scale - 1e-9)))
            h = max(1, int(np.ceil(height * self.scale - 1e-9)))
        return ImageDesc(int(w), int(h) * self.planes, self.channels, self.dtype)


@dataclass(frozen=True)
class Read:
    """A resource a pass reads, with what it accepts: ``scale`` (relative to the frame), ``channels`` and
    ``dtype``. A read that does not fit is a :class:`GraphError` naming the pass, so kernels that assume
    e.g. a full-resolution float32 depth declare it here instead of checking by hand."""

    name: str
    optional: bool = False
    scale: float | None = None
    channels: tuple[int, ...] | None = None
    dtype: str | None = None


# ---------------------------------------------------------------------------------------------------
# symbolic kernel arguments
# ---------------------------------------------------------------------------------------------------
class Arg:
    """Base of every symbolic kernel argument."""

    #: the OpenCL address space of the parameter it fills: "global", "constant" (buffers) or "private"
    space = "private"


@dataclass(frozen=True)
class Buf(Arg):
    """The buffer of resource ``name`` as the pass reads it (the version it writes when it only writes it);
    a 16-byte dummy for an optional read that is absent."""

    name: str
    space = "global"


@dataclass(frozen=True)
class Out(Arg):
    """The buffer of the version of ``name`` this pass writes (a write or an internal transient)."""

    name: str
    space = "global"


class Const(Arg):
    """A constant table (e.g. sample vectors) uploaded once into a read-only buffer owned by the executor.

    ``data`` is copied; two Consts with equal bytes share one device buffer.
    """

    space = "global"

    def __init__(self, data: Any, name: str = "table") -> None:
        self.data = np.ascontiguousarray(np.array(data, copy=True))
        self.name = name
        if self.data.nbytes == 0:
            raise GraphError(f"constant table {name!r} is empty")

    def __repr__(self) -> str:
        return f"Const({self.name}, {self.data.dtype}{list(self.data.shape)})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Const) and self.data.dtype == other.data.dtype and \
            self.data.tobytes() == other.data.tobytes()

    def __hash__(self) -> int:
        return hash(self.data.tobytes())


@dataclass(frozen=True)
class Ring(Arg):
    """A device buffer of ``nbytes`` that outlives the frame (temporal history): the executor allocates it
    zero-filled when it binds the plan and keeps it, with its contents, across frames and re-binds of the same
    layout; every step that names it gets the same buffer. It is never aliased and no input or output: the
    steps that use it decide what they read and write in it (temporal.cl)."""

    name: str
    nbytes: int
    space = "global"


#: OpenCL scalar and vector types a :class:`Scalar` can carry, with their numpy storage
SCALAR_TYPES: dict[str, tuple[np.dtype, int]] = {
    "int": (np.dtype(np.int32), 1),
    "int4": (np.dtype(np.int32), 4),
    "uint": (np.dtype(np.uint32), 1),
    "float": (np.dtype(np.float32), 1),
    "float2": (np.dtype(np.float32), 2),
    "float4": (np.dtype(np.float32), 4),
}


class Scalar(Arg):
    """A by-value argument of OpenCL type ``ctype`` (``int``, ``int4``, ``uint``, ``float``, ``float2``, ``float4``, or
    the name of a struct for :class:`Struct`); ``value`` holds its bytes as a numpy array."""

    def __init__(self, ctype: str, value: Any) -> None:
        if ctype not in SCALAR_TYPES:
            raise GraphError(f"unknown scalar type {ctype!r}; use one of {', '.join(SCALAR_TYPES)}")
        dtype, n = SCALAR_TYPES[ctype]
        v = np.asarray(value, dtype=np.float64 if dtype.kind == "f" else np.int64).reshape(-1)
        if v.size != n:
            raise GraphError(f"a {ctype} argument needs {n} value(s); got {value!r}")
        self.ctype = ctype
        self.value = v.astype(dtype)

    def __repr__(self) -> str:
        vals = ", ".join(f"{x:g}" if self.value.dtype.kind == "f" else str(int(x)) for x in self.value)
        return f"{self.ctype}({vals})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scalar) and self.ctype == other.ctype and \
            self.value.tobytes() == other.value.tobytes()

    def __hash__(self) -> int:
        return hash((self.ctype, self.value.tobytes()))


class Struct(Scalar):
    """A by-value struct argument: a numpy structured scalar whose layout matches the OpenCL struct
    ``ctype`` (e.g. ``clfx_effects``)."""

    def __init__(self, ctype: str, value: np.ndarray) -> None:
        a = np.asarray(value)
        if a.dtype.names is None:
            raise GraphError(f"struct argument {ctype} needs a numpy structured value; got {a.dtype}")
        self.ctype = ctype
        self.value = np.array(a, copy=True).reshape(())


def I32(v: int) -> Scalar:
    """An ``int`` argument."""
    return Scalar("int", int(v))


def I4(x: int, y: int, z: int, w: int) -> Scalar:
    """An ``int4`` argument."""
    return Scalar("int4", (x, y, z, w))


def U32(v: int) -> Scalar:
    """A ``uint`` argument (wraps to 32 bits)."""
    return Scalar("uint", int(v) & 0xFFFFFFFF)


def F32(v: float) -> Scalar:
    """A ``float`` argument."""
    return Scalar("float", float(v))


def F2(x: float, y: float) -> Scalar:
    """A ``float2`` argument."""
    return Scalar("float2", (x, y))


def F4(x: float, y: float, z: float, w: float) -> Scalar:
    """A ``float4`` argument."""
    return Scalar("float4", (x, y, z, w))


@dataclass(frozen=True)
class Cam(Arg):
    """The frame's pinhole camera as the kernels' ``float4 cam = (fx, fy, cx, cy)``.

    ``camera`` is a :class:`clfx.camera.Camera` (scaled to the frame when it was given for another size of
    the same aspect) or a function ``(width, height) -> Camera``; ``who`` names the pass in the error
    raised when there is none.
    """

    camera: "Camera | Callable[[int, int], Camera] | None"
    who: str = "this pass"

    def camera_for(self, width: int, height: int) -> "Camera":
        """The camera for a ``width`` x ``height`` frame (built by the function, or scaled to the frame)."""
        cam = self.camera
        if cam is not None and not isinstance(cam, Camera):
            cam = cam(width, height)
        if cam is None:
            raise GraphError(f"{self.who} needs the camera to place pixels in view space: pass camera= (on the "
                             f"command line: {CAMERA_WAYS})")
        if (cam.width, cam.height) != (width, height):
            cam = cam.scaled(width, height, self.who)
        return cam

    def resolve(self, width: int, height: int) -> Scalar:
        cam = self.camera_for(width, height)
        return F4(cam.fx, cam.fy, cam.cx, cam.cy)


class _FrameArg(Arg):
    """The frame number (a ``uint``), set at every execute."""

    def __repr__(self) -> str:
        return "FRAME"


FRAME = _FrameArg()

ArgLike = Union[Arg, np.integer, np.floating]


# ---------------------------------------------------------------------------------------------------
# steps and passes
# ---------------------------------------------------------------------------------------------------
@dataclass
class Step:
    """One kernel launch of a pass: the kernel (file and name, or source text), sizes and arguments.

    ``args`` maps each kernel parameter's name to a symbolic argument, in the kernel's order (the executor
    checks names, count, address space and scalar type against the compiled kernel). A list in the kernel's
    order is accepted too (checked for count, address space and type only). numpy ``int32``, ``uint32`` and
    ``float32`` scalars are taken as :func:`I32`, :func:`U32`, :func:`F32`.
    """

    kernel_name: str
    global_size: tuple[int, ...]
    args: Mapping[str, ArgLike] | Sequence[ArgLike]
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
    :attr:`label` names the pass in errors about missing inputs ("SSAO needs a depth channel"),
    :attr:`if_missing` lists what else the user can do ("disable --ssao"), and :attr:`needs_camera` says
    that its steps take a :class:`Cam`.
    """

    reads: tuple[Read, ...] = ()
    writes: tuple[Resource, ...] = ()
    internals: tuple[Resource, ...] = ()
    label: str | None = None
    if_missing: tuple[str, ...] = ()
    needs_camera: bool = False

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
# setup
# ---------------------------------------------------------------------------------------------------
class RenderGraph:
    """Setup phase: inputs, passes (in insertion order) and outputs. See the module docstring."""

    def __init__(self) -> None:
        self.inputs: dict[str, Resource] = {}
        self.passes: list[Pass] = []
        self.outputs: list[str] = []

    def add_input(self, name: str, channels: int = 4, dtype: str = "float32", scale: float = 1.0,
                  size: tuple[int, int] | None = None, planes: int = 1) -> Resource:
        res = Resource(name, channels, dtype, scale, size, planes)
        try:
            res.desc(1, 1)  # validates channels and dtype
        except ValueError as exc:
            raise GraphError(f"graph input {name!r}: {exc}") from None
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

    def plan(self, width: int, height: int, inputs: dict[str, ImageDesc] | None = None,
             keep: Iterable[str] = ()) -> "Plan":
        """The device-independent plan for a (width, height) frame (:class:`clfx.plan.Plan`).

        ``inputs`` overrides the declared descriptors of graph inputs (e.g. half-float files);
        ``keep`` names resources (``"name"`` or ``"name@version"``) that must not be aliased so they can be
        read back after execute.
        """
        from clfx.plan import Plan  # (here: clfx.plan imports this module's types - the one allowed circle)

        return Plan(self, int(width), int(height), inputs or {}, tuple(keep))

    def compile(self, runtime, width: int, height: int, inputs: dict[str, ImageDesc] | None = None,
                keep: Iterable[str] = (), pool=None):
        """Plan for a (width, height) frame and load the plan on ``runtime`` (a :class:`clfx.device.Runtime`):
        buffers allocated (with aliasing), kernels built and bound. Returns the device's compiled graph."""
        return runtime.load(self.plan(width, height, inputs, keep), pool=pool)

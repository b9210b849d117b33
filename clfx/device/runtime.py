"""OpenCL device choice, context, queue, allocation checks and the program cache (by source hash).

Device selectors (``--device`` / ``CLFX_DEVICE``):

* ``"P:D"`` - platform index P, device index D, as ``clfx devices`` lists them;
* ``"gpu"``, ``"cpu"``, ``"accelerator"`` - the first device of that type;
* any other text - a case-insensitive substring of ``"<platform> <platform version> <device> <vendor>"``,
  e.g. ``"nvidia"``, ``"pocl 3.1"``, ``"pocl 3.0-rc2"`` (the pip and Debian PoCL builds share one platform
  name and differ only in their version).

With no selector clfx takes the first GPU, else Intel's CPU runtime (``pip install 'clfx[cpu]'``; about twice
PoCL's speed on our kernels, measured in docs/benchmarks.md), else a PoCL CPU device, else any device but Oclgrind
(a simulator for checking kernels, never a default).

Intel's CPU runtime installs with pip (``intel-opencl-rt``), but its ``.icd`` file names a path of the machine
it was built on, so the ICD loader cannot find it by itself. :func:`register_cpu_runtimes` adds its library to
``OCL_ICD_FILENAMES`` when this module is imported, before any platform is listed (``CLFX_INTEL_CPU=0`` turns
that off; ``CLFX_INTEL_CPU=/path/libintelocl.so`` names another copy). When it is installed but does not load,
clfx says so in one line and goes on with PoCL.
"""
from __future__ import annotations

import hashlib
import logging
import os
import re
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import pyopencl as cl

from clfx.device.errors import build_error, device_errors
from clfx.device.executor import CompiledGraph
from clfx.device.programs import ProgramCache, include_digest  # (re-exported: clfx.device.runtime.ProgramCache)
from clfx.errors import DeviceError, DeviceNotFoundError, KernelBuildError
from clfx.limits import host_memory_budget, mib_text
from clfx.plan import KERNEL_DIR, Program

log = logging.getLogger(__name__)

ENV_DEVICE = "CLFX_DEVICE"
ENV_INTEL_CPU = "CLFX_INTEL_CPU"  # "0": do not register Intel's CPU runtime; a path: register that library
INTEL_CPU_PLATFORM = "intel(r) opencl"  # its platform name (lower case); Intel's GPU platform is "... graphics"


def _intel_cpu_library() -> str | None:
    """The installed ``libintelocl.so`` of the ``intel-opencl-rt`` wheel, or None."""
    try:
        dist = distribution("intel-opencl-rt")
    except PackageNotFoundError:
        return None
    for f in dist.files or ():
        if f.name == "libintelocl.so":
            path = Path(str(dist.locate_file(f))).resolve()
            return str(path) if path.is_file() else None
    return None


def register_cpu_runtimes() -> str | None:
    """Add Intel's CPU runtime, when installed, to ``OCL_ICD_FILENAMES`` (the ICD loader reads it at its first
    platform query, so this runs at import, before any); returns the library's path, or None.
    ``CLFX_INTEL_CPU=0`` turns it off; ``CLFX_INTEL_CPU=/path/libintelocl.so`` registers that library (a system
    install of the runtime)."""
    choice = os.environ.get(ENV_INTEL_CPU, "").strip()
    if choice == "0":
        return None
    lib = choice if choice not in ("", "1") else _intel_cpu_library()
    if lib is None:
        return None
    current = [x for x in os.environ.get("OCL_ICD_FILENAMES", "").split(":") if x]
    if lib not in current:
        os.environ["OCL_ICD_FILENAMES"] = ":".join(current + [lib])
    return lib


_INTEL_CPU_LIB = register_cpu_runtimes()
_intel_warned = threading.Event()

_TYPE_NAMES = {
    cl.device_type.GPU: "gpu",
    cl.device_type.CPU: "cpu",
    cl.device_type.ACCELERATOR: "accelerator",
}


@dataclass(frozen=True)
class DeviceInfo:
    """What clfx knows about one OpenCL device (``clfx devices`` prints these)."""

    platform_index: int
    device_index: int
    platform_name: str
    platform_version: str
    name: str
    vendor: str
    type: str
    version: str
    driver_version: str
    compute_units: int
    global_mem_bytes: int
    max_alloc_bytes: int
    image_support: bool
    extensions: tuple[str, ...]

    @property
    def selector(self) -> str:
        return f"{self.platform_index}:{self.device_index}"

    @property
    def is_pocl(self) -> bool:
        return "portable computing language" in self.platform_name.lower() or "pocl" in self.platform_version.lower()

    @property
    def is_intel_cpu(self) -> bool:
        """Intel's CPU runtime (``clfx[cpu]``)."""
        return self.type == "cpu" and self.platform_name.strip().lower() == INTEL_CPU_PLATFORM

    @property
    def is_oclgrind(self) -> bool:
        return "oclgrind" in self.platform_name.lower()

    @property
    def search_text(self) -> str:
        return f"{self.platform_name} {self.platform_version} {self.name} {self.vendor}".lower()

    @property
    def platform_label(self) -> str:
        """Platform name and a short version (``PoCL 3.0-rc2`` rather than PoCL's long build string)."""
        m = re.search(r"pocl\s+[0-9][\w.+-]*", self.platform_version, re.IGNORECASE)
        ver = m.group(0) if m else self.platform_version.split(",")[0].strip()
        return f"{self.platform_name.strip()}, {ver}"

    def short(self) -> str:
        return f"{self.selector} {self.name.strip()} ({self.platform_label})"

    def describe(self) -> str:
        mib = 1024 * 1024
        fp16 = "yes" if "cl_khr_fp16" in self.extensions else "no"
        return (
            f"  [{self.selector}] {self.name.strip()}  type={self.type}  {self.version.strip()}  "
            f"driver={self.driver_version.strip()}\n"
            f"        compute units={self.compute_units}  memory={self.global_mem_bytes // mib} MiB  "
            f"max allocation={self.max_alloc_bytes // mib} MiB  image support={'yes' if self.image_support else 'no'}  "
            f"cl_khr_fp16={fp16}"
        )


def _platforms() -> list:
    try:
        return cl.get_platforms()
    except cl.Error as exc:  # no ICD installed at all: PLATFORM_NOT_FOUND_KHR
        log.debug("clGetPlatformIDs failed: %s", exc)
        return []


def _devices() -> list[tuple[DeviceInfo, cl.Device]]:
    found = []
    for pi, plat in enumerate(_platforms()):
        try:
            devs = plat.get_devices()
        except cl.Error as exc:
            log.debug("platform %s lists no devices: %s", plat.name, exc)
            continue
        for di, dev in enumerate(devs):
            info = DeviceInfo(
                platform_index=pi,
                device_index=di,
                platform_name=plat.name,
                platform_version=plat.version,
                name=dev.name,
                vendor=dev.vendor,
                type=_TYPE_NAMES.get(dev.type & ~cl.device_type.DEFAULT, "other"),
                version=dev.version,
                driver_version=dev.driver_version,
                compute_units=int(dev.max_compute_units),
                global_mem_bytes=int(dev.global_mem_size),
                max_alloc_bytes=int(dev.max_mem_alloc_size),
                image_support=bool(dev.image_support),
                extensions=tuple(dev.extensions.split()),
            )
            found.append((info, dev))
    if _INTEL_CPU_LIB and not any(i.is_intel_cpu for i, _ in found) and not _intel_warned.is_set():
        _intel_warned.set()
        others = "PoCL on the CPU" if not any(i.type == "gpu" for i, _ in found) else "a GPU first, PoCL on the CPU"
        log.warning("Intel's CPU OpenCL runtime is installed (%s) but did not load; using the other devices (%s)",
                    _INTEL_CPU_LIB, others)
    return found


def list_devices() -> list[DeviceInfo]:
    """Every OpenCL device of every platform, in ``P:D`` order."""
    return [info for info, _ in _devices()]


def format_device_list(infos: list[DeviceInfo]) -> str:
    if not infos:
        return (
            "no OpenCL platform found (no ICD loader vendors). Install a driver, or PoCL with "
            "`pip install 'clfx[pocl]'`."
        )
    lines, last = [], None
    for info in infos:
        if info.platform_index != last:
            lines.append(f"platform {info.platform_index}: {info.platform_name.strip()} ({info.platform_version.strip()})")
            last = info.platform_index
        lines.append(info.describe())
    return "\n".join(lines)


def _match(selector: str, devices: list[tuple[DeviceInfo, cl.Device]]) -> list[tuple[DeviceInfo, cl.Device]]:
    sel = selector.strip().lower()
    if ":" in sel and all(part.isdigit() for part in sel.split(":", 1)):
        p, d = (int(x) for x in sel.split(":", 1))
        return [x for x in devices if x[0].platform_index == p and x[0].device_index == d]
    if sel in ("gpu", "cpu", "accelerator"):
        return [x for x in devices if x[0].type == sel]
    return [x for x in devices if sel in x[0].search_text]


_BUILD_PROBE = "__kernel void clfx_probe(__global float* a) { a[0] = sqrt(a[1]); }"
_probed: dict[str, str | None] = {}
_probe_lock = threading.Lock()


def build_problem(info: DeviceInfo, dev: cl.Device) -> str | None:
    """Why ``dev`` cannot build an OpenCL C program (the first line of its build log), or None when it can: a
    one-line kernel built once per device and process. PoCL's pip build (3.0-rc2, LLVM 14) fails on CPUs its
    LLVM does not know (``unknown target CPU 'generic'`` on AMD Zen 5), so a default choice that would be PoCL
    asks first."""
    key = f"{info.selector}|{info.search_text}"
    with _probe_lock:
        if key not in _probed:
            try:
                cl.Program(cl.Context([dev]), _BUILD_PROBE).build()
                _probed[key] = None
            except cl.Error as exc:
                text = str(exc)
                lines = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("error")]
                _probed[key] = (lines[0] if lines else text.splitlines()[0] if text else "build failed")[:200]
                log.warning("%s cannot build OpenCL programs here (%s); it is skipped by the default choice "
                            "(a newer PoCL, e.g. Debian's pocl-opencl-icd, builds)", info.short(), _probed[key])
        return _probed[key]


def _default(devices: list[tuple[DeviceInfo, cl.Device]]) -> tuple[DeviceInfo, cl.Device] | None:
    for pred in (
        lambda i: i.type == "gpu",
        lambda i: i.is_intel_cpu,
        lambda i: i.type == "cpu" and i.is_pocl,
        lambda i: not i.is_oclgrind,
        lambda i: True,
    ):
        for item in devices:
            if pred(item[0]) and (not item[0].is_pocl or build_problem(*item) is None):
                return item
    return None


def device_selectors(spec) -> tuple[str, ...]:
    """The selectors of ``--devices``: ``all`` (every real device; a simulator such as Oclgrind is named, never
    "all"), or a comma list (or list) of selectors, a selector twice giving it two contexts."""
    if isinstance(spec, (list, tuple)):
        spec = ",".join(str(s) for s in spec)
    if str(spec).strip().lower() == "all":
        infos = [i for i in list_devices() if not i.is_oclgrind]
        if not infos:
            raise DeviceNotFoundError("no OpenCL device found (simulators such as Oclgrind are not counted in "
                                      "'all': name one to use it)")
        return tuple(i.selector for i in infos)
    return tuple(s.strip() for s in str(spec).split(",") if s.strip())


def select_device(selector: str | None = None) -> tuple[DeviceInfo, cl.Device]:
    """Resolve a selector (or ``$CLFX_DEVICE``, or the default rule) to one device.

    Raises :class:`DeviceNotFoundError` listing every device seen when nothing matches.
    """
    if selector is None:
        selector = os.environ.get(ENV_DEVICE) or None
    devices = _devices()
    if selector is None:
        item = _default(devices)
        how = "default"
    else:
        matches = _match(selector, devices)
        item = matches[0] if matches else None
        how = f"selector {selector!r}"
    if item is None:
        source = f" (from {ENV_DEVICE})" if selector and selector == os.environ.get(ENV_DEVICE) else ""
        wanted = f"no OpenCL device matches {selector!r}{source}" if selector else "no OpenCL device found"
        raise DeviceNotFoundError(f"{wanted} (`clfx devices` lists them; the devices seen are below)",
                                  detail=format_device_list([i for i, _ in devices]))
    said = (item[0].selector, how)
    if said not in _SAID:  # a device given two contexts (--streams 2 on a GPU) is said once
        _SAID.add(said)
        log.info("device %s (by %s)", item[0].short(), how)
    return item


_SAID: set[tuple[str, str]] = set()


class Runtime:
    """One device with its context, an in-order profiling queue and a program cache.

    Programs are built once per context for each (source text, file name, options, include folders), keyed
    by a hash of all four, so custom effects and pass sources given as text are cached like shipped files;
    :attr:`build_count` counts real builds (a re-bind after a numeric setting change makes none).
    :meth:`load` binds a :class:`clfx.plan.Plan` to this device (:class:`clfx.device.executor.CompiledGraph`).
    """

    def __init__(self, device: cl.Device, info: DeviceInfo, max_memory: int | None = None) -> None:
        self.device = device
        self.info = info
        self.max_memory = max_memory  # bytes the graph's buffers may take at most (--max-memory); None: no cap
        with device_errors(f"creating a context on {info.short()}"):
            self.context = cl.Context([device])
            self.queue = cl.CommandQueue(self.context, properties=cl.command_queue_properties.PROFILING_ENABLE)
        self._programs: dict[str, cl.Program] = {}
        self._building: dict[str, threading.Event] = {}
        self._lock = threading.Lock()
        self._signatures: dict[tuple[str, str], list] = {}
        self.build_count = 0  # programs compiled from source by this runtime
        self.cache_hits = 0  # programs loaded from the on-disk cache
        self.cache = ProgramCache.for_device(info)
        # concurrent clBuildProgram: the OpenCL spec allows it, but Oclgrind 21.10 crashes on it
        self.parallel_builds = ("oclgrind" not in info.platform_name.lower()
                                and os.environ.get("CLFX_PARALLEL_BUILDS", "1").strip() != "0")
        # -cl-kernel-arg-info: the executor checks every bound argument against the kernel's parameters
        self._base_options = ["-I", str(KERNEL_DIR), "-cl-kernel-arg-info"]
        try:
            if device.single_fp_config & cl.device_fp_config.CORRECTLY_ROUNDED_DIVIDE_SQRT:
                self._base_options.append("-cl-fp32-correctly-rounded-divide-sqrt")
        except cl.Error:
            pass

    @classmethod
    def create(cls, selector: str | None = None, max_memory: int | None = None) -> "Runtime":
        info, dev = select_device(selector)
        return cls(dev, info, max_memory)

    def __repr__(self) -> str:
        return f"Runtime({self.info.short()})"

    # -- programs -------------------------------------------------------------------------------------
    def build(self, program: Program) -> tuple[str, cl.Program]:
        """The built program (and its cache key) for a planned :class:`Program`; built once per context, and
        loaded from the on-disk cache (:class:`ProgramCache`) when this device built the same sources before.
        The key covers the text, every file it includes (recursively), the options and include folders, so a
        change to a kernel or to any header it includes is a new key. Safe to call from several threads."""
        text = program.text()
        dirs = (str(KERNEL_DIR), *program.include_dirs, *([str(Path(program.path).parent)] if program.path else []))
        h = hashlib.sha256()
        for part in (program.filename, text, *program.options, "\0", *program.include_dirs, "\0",
                     include_digest(text, dirs)):
            h.update(part.encode())
            h.update(b"\0")
        key = h.hexdigest()
        with self._lock:
            prg = self._programs.get(key)
            pending = self._building.get(key)
            if prg is None and pending is None:
                pending = self._building[key] = threading.Event()
                mine = True
            else:
                mine = False
        if prg is not None:
            return key, prg
        if not mine:
            pending.wait()
            with self._lock:
                if key in self._programs:
                    return key, self._programs[key]
            return self.build(program)  # the other build failed: build (and raise) here
        try:
            prg = self._load_or_build(key, text, program.filename, program.options, program.include_dirs)
            with self._lock:
                self._programs[key] = prg
        finally:
            with self._lock:
                self._building.pop(key, None)
            pending.set()
        return key, prg

    def build_all(self, programs: list[Program], threads: int | None = None) -> list[tuple[str, cl.Program]]:
        """:meth:`build` for each of ``programs`` (each distinct one once), several at a time where the driver
        allows it (a thread each, up to ``threads``; the OpenCL compiler runs without the GIL). Returns
        (key, program) in the order given; the first error is raised after every build has finished."""
        ident = lambda p: (p.path, p.source, p.filename, p.options, p.include_dirs)  # noqa: E731
        unique = list({ident(p): p for p in programs}.values())
        if len(unique) <= 1 or not self.parallel_builds:
            built = {ident(p): self.build(p) for p in unique}
        else:
            n = threads or min(len(unique), max(2, os.cpu_count() or 2))
            with ThreadPoolExecutor(n, thread_name_prefix="clfx-build") as pool:
                futures = {ident(p): pool.submit(self.build, p) for p in unique}
            built = {k: f.result() for k, f in futures.items()}
        return [built[ident(p)] for p in programs]

    def _load_or_build(self, key: str, text: str, filename: str, options: tuple[str, ...],
                       include_dirs: tuple[str, ...]) -> cl.Program:
        opts = self._options(options, include_dirs)
        binary = self.cache.load(key) if self.cache else None
        if binary is not None:
            try:
                prg = cl.Program(self.context, [self.device], [binary]).build(options=opts)
                with self._lock:
                    self.cache_hits += 1
                return prg
            except cl.Error as exc:  # a binary the driver no longer takes: rebuild from source
                log.debug("cached binary for %s rejected (%s); rebuilding", filename, exc)
                self.cache.discard(key)
        prg = self._build_text(text, filename, options, include_dirs)
        if self.cache:
            try:
                self.cache.store(key, prg.get_info(cl.program_info.BINARIES)[0])
            except cl.Error as exc:
                log.debug("no binary to cache for %s: %s", filename, exc)
        return prg

    def _options(self, options: tuple[str, ...], include_dirs: tuple[str, ...]) -> list[str]:
        opts = list(self._base_options)
        for inc in include_dirs:
            opts += ["-I", str(inc)]
        return opts + list(options)

    def program(self, path: str | Path, options: tuple[str, ...] = (), include_dirs: tuple[str, ...] = ()) -> cl.Program:
        """Build (once per context) the ``.cl`` file at ``path``; a bare name is looked up in clfx/kernels."""
        path = Path(path)
        if not path.is_absolute() and not path.exists():
            path = KERNEL_DIR / path
        return self.build(Program(str(path), None, str(path), tuple(options), tuple(map(str, include_dirs))))[1]

    def build_source(self, text: str, filename: str, options: tuple[str, ...] = (),
                     include_dirs: tuple[str, ...] = ()) -> cl.Program:
        """Build (once per context) OpenCL C text; compiler messages name ``filename``."""
        return self.build(Program(None, text, filename, tuple(options), tuple(map(str, include_dirs))))[1]

    def _build_text(self, text: str, filename: str, options: tuple[str, ...], include_dirs: tuple[str, ...]) -> cl.Program:
        source = f'#line 1 "{filename}"\n{text}'
        opts = self._options(options, include_dirs)
        try:
            # pyopencl's own source cache is off: clfx's cache (keyed by the includes too) is the one
            prg = cl.Program(self.context, source).build(options=opts, cache_dir=False)
        except cl.Error as exc:
            raise build_error(exc, filename, self.info.short(), options, source) from exc
        with self._lock:
            self.build_count += 1
        return prg

    def kernel(self, path: str | Path, name: str, options: tuple[str, ...] = ()) -> cl.Kernel:
        prg = self.program(path, options)
        try:
            return cl.Kernel(prg, name)
        except cl.Error as exc:
            raise KernelBuildError(f"kernel {name!r} not found in {path}: {exc}") from exc

    def signature(self, key: str, kernel: cl.Kernel, name: str) -> list[tuple[str, str, str]] | None:
        """(name, address space, type) of each parameter of ``kernel`` (from the driver's argument info,
        cached per program and kernel); None where the driver gives no argument info."""
        sig = self._signatures.get((key, name))
        if sig is None and (key, name) not in self._signatures:
            spaces = {cl.kernel_arg_address_qualifier.GLOBAL: "global",
                      cl.kernel_arg_address_qualifier.CONSTANT: "constant",
                      cl.kernel_arg_address_qualifier.LOCAL: "local",
                      cl.kernel_arg_address_qualifier.PRIVATE: "private"}
            try:
                sig = []
                for i in range(int(kernel.num_args)):
                    sig.append((kernel.get_arg_info(i, cl.kernel_arg_info.NAME),
                                spaces.get(kernel.get_arg_info(i, cl.kernel_arg_info.ADDRESS_QUALIFIER), "?"),
                                kernel.get_arg_info(i, cl.kernel_arg_info.TYPE_NAME)))
            except cl.Error:
                sig = None
            self._signatures[(key, name)] = sig
        return sig

    # -- plans ----------------------------------------------------------------------------------------
    def load(self, plan, pool=None):
        """Bind a :class:`clfx.plan.Plan` to this device: buffers (from ``pool``), programs, arguments."""
        return CompiledGraph(self, plan, pool)

    def local_size(self) -> tuple[int, int]:
        """The work-group shape of 2-D steps that do not choose one: ``$CLFX_LOCAL_SIZE`` (``WxH``) if set, else
        16x8. (PoCL runs a work-group as one loop on one core and vectorises along x.)"""
        limit = int(self.device.max_work_group_size)
        env = os.environ.get("CLFX_LOCAL_SIZE", "").lower().strip()
        if env:
            try:
                lw, lh = (int(v) for v in env.split("x"))
            except ValueError:
                raise DeviceError(f"CLFX_LOCAL_SIZE must look like 32x4; got {env!r}") from None
            if lw < 1 or lh < 1 or lw * lh > limit:
                raise DeviceError(f"CLFX_LOCAL_SIZE {env}: {lw * lh} work-items, the device allows 1 to {limit}")
            return lw, lh
        return (16, 8) if limit >= 128 else (limit, 1)

    # -- memory ---------------------------------------------------------------------------------------
    def check_allocation(self, nbytes: int, what: str) -> None:
        """Fail early (before OpenCL does, with a vague code) when a buffer cannot fit on the device."""
        if nbytes > self.info.max_alloc_bytes:
            raise DeviceError(
                f"{what} needs a {nbytes / 2**20:.1f} MiB buffer but {self.info.short()} allows at most "
                f"{self.info.max_alloc_bytes / 2**20:.1f} MiB per allocation"
            )

    def memory_budget(self) -> tuple[int, str]:
        """(bytes, where the number comes from) that this device's buffers may take. A CPU device's buffers
        are host memory, so its budget is also the host's (see :func:`host_memory_budget`); ``max_memory``
        (``--max-memory``) caps any device."""
        cands = [(self.info.global_mem_bytes, f"{self.info.short()} reports {mib_text(self.info.global_mem_bytes)}")]
        if self.info.type == "cpu":
            cands.append(host_memory_budget())
        if self.max_memory is not None:
            cands.append((int(self.max_memory), f"--max-memory {mib_text(self.max_memory)}"))
        return min(cands, key=lambda c: c[0])

    def check_total(self, nbytes: int, what: str, host_bytes: int = 0) -> None:
        """DeviceError (exit 5) naming the size and the budget when a graph cannot fit, before anything is
        allocated: an allocation that the driver or the OS cannot serve may end the process with a signal."""
        budget, source = self.memory_budget()
        cpu = self.info.type == "cpu"
        need = nbytes + (host_bytes if cpu else 0)
        if need > budget:
            parts = f"{mib_text(nbytes)} of buffers" + (f" + {mib_text(host_bytes)} of host arrays" if cpu and host_bytes else "")
            raise DeviceError(f"{what} needs {mib_text(need)} ({parts}) but the memory budget is {mib_text(budget)} "
                              f"({source}); use a smaller frame or a device with more memory")
        if not cpu and host_bytes:
            hb, hsource = host_memory_budget(self.max_memory)
            if host_bytes > hb:
                raise DeviceError(f"{what} needs {mib_text(host_bytes)} of host memory for its inputs and outputs but "
                                  f"{mib_text(hb)} is available ({hsource})")

    def buffer(self, nbytes: int, what: str) -> cl.Buffer:
        self.check_allocation(nbytes, what)
        try:
            return cl.Buffer(self.context, cl.mem_flags.READ_WRITE, size=max(int(nbytes), 4))
        except (cl.Error, MemoryError) as exc:
            raise DeviceError(f"could not allocate {nbytes / 2**20:.1f} MiB for {what}: {exc}") from exc

    def finish(self) -> None:
        with device_errors("waiting for the device"):
            self.queue.finish()

"""The production frame processor behind ``clfx process``: sequences, overlapped I/O, several devices.

One run processes a list of frames. Per frame: **decode** (OpenImageIO, on a pool of host threads; it
releases the GIL), **process** (one worker thread per OpenCL device, each with its own context, queue and
compiled plan), **encode** (host threads, written under a temporary name and renamed when complete). While a
device works on frame N, frame N+1 is decoded and frame N-1 encoded. On a GPU each device gets two contexts
(``streams``), so one frame's upload and download overlap the other's compute (double buffering); a CPU
device gets one (its cores are the host's). At most ``2 * contexts + io_threads`` frames are in flight, so
memory stays bounded whatever the sequence length.

Frames are independent and every noise source is a hash of (pixel, frame, seed), so the result of a frame
does not depend on which device processed it or in which order.
"""
from __future__ import annotations

import json
import logging
import os
import queue
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from clfx.camera import Camera
from clfx.errors import EXIT_FAILED, EXIT_SKIPPED, ClfxError, InputError, exit_code_for, one_line
from clfx.files import check_input_file
from clfx.sequence import Pattern, has_frame_token, pattern
from clfx.settings import GraphicsSettings

log = logging.getLogger(__name__)


@dataclass
class FrameResult:
    """What happened to one frame (one JSON line with ``--json``)."""

    frame: int
    status: str  # ok | exists (skip-existing) | skipped (missing input, skip-missing) | failed
    output: str
    device: str = ""
    error: str = ""
    timings_ms: dict[str, float] = field(default_factory=dict)  # per pass (device time)
    decode_ms: float = 0.0
    process_ms: float = 0.0
    encode_ms: float = 0.0
    aovs: list[str] = field(default_factory=list)
    exc: BaseException | None = field(default=None, repr=False)  # what failed the frame (not in the JSON)

    def fail(self, exc: BaseException) -> "FrameResult":
        self.status, self.exc = "failed", exc
        self.error = one_line(str(exc) if isinstance(exc, ClfxError) else f"{type(exc).__name__}: {exc}")
        return self

    @property
    def exit_code(self) -> int:
        """The exit code this frame's failure maps to (:func:`clfx.errors.exit_code_for`)."""
        return EXIT_FAILED if self.exc is None else exit_code_for(self.exc)

    def to_json(self) -> str:
        d = {"frame": self.frame, "status": self.status, "output": self.output}
        if self.device:
            d["device"] = self.device
        if self.error:
            d["error"] = self.error
        if self.status == "ok":
            d.update(decode_ms=round(self.decode_ms, 3), process_ms=round(self.process_ms, 3),
                     encode_ms=round(self.encode_ms, 3),
                     timings_ms={k: round(v, 4) for k, v in self.timings_ms.items()})
            if self.aovs:
                d["aovs"] = self.aovs
        return json.dumps(d, sort_keys=True)


@dataclass
class Report:
    results: list[FrameResult]
    seconds: float  # from the first frame's decode to the last frame's write
    setup_seconds: float = 0.0  # opening the devices (contexts, queues)

    def count(self, status: str) -> int:
        return sum(1 for r in self.results if r.status == status)

    @property
    def exit_code(self) -> int:
        """0 all done (or already there); 1 a frame failed (5 when it was a device error, 2 a usage error);
        3 some frames were skipped (missing input)."""
        failed = [r for r in self.results if r.status == "failed"]
        if failed:
            return failed[0].exit_code
        if self.count("skipped"):
            return EXIT_SKIPPED
        return 0

    @property
    def fps(self) -> float:
        done = self.count("ok")
        return done / self.seconds if self.seconds > 0 else 0.0


@dataclass
class Job:
    """Everything ``clfx process`` needs, resolved from flags and config."""

    inputs: list[str]  # role-tagged specs; paths may hold a frame token
    output: str  # path or pattern
    frames: list[int] | None  # None: a single frame (no tokens)
    settings: GraphicsSettings
    bits: Any = None
    read_options: dict[str, Any] = field(default_factory=dict)  # read_frame keywords (channel names, spaces...)
    camera: Camera | None = None  # one camera for the shot
    camera_pattern: str | None = None  # a JSON sidecar per frame (cam_%04d.json)
    camera_builder: Callable[[int, int], Camera] | None = None  # e.g. --fov, built at the frame size
    environment: np.ndarray | None = None  # a lat-long map SSR falls back to (--environment), the same every frame
    aovs: tuple[str, ...] = ()
    aov_mode: str = "layers"  # layers: one <out>.aovs.exr; separate: <out>.<aov>.exr each
    contact_sheet: str | None = None
    skip_missing: bool = False
    skip_existing: bool = False
    keep_going: bool = False
    linear_output: bool = False
    devices: tuple[str | None, ...] = (None,)
    streams: int | None = None  # contexts per device: None = 2 on GPUs (uploads overlap compute), 1 on CPUs
    io_threads: int = 2
    hash_style: str = "nuke"
    single_frame_number: int = 0
    metadata: dict[str, str] = field(default_factory=dict)
    max_memory: int | None = None  # bytes per device context (--max-memory); None: the device's (and host's)

    def frame_numbers(self) -> list[int]:
        """The frames of the run: ``frames``, or the single frame's number."""
        return self.frames if self.frames is not None else [self.single_frame_number]

    def pattern(self, text: str) -> Pattern | None:
        return pattern(text, self.hash_style) if has_frame_token(text) else None


def _split_spec(spec: str) -> tuple[str | None, str]:
    from clfx.io import parse_input_spec

    return parse_input_spec(spec)


def frame_inputs(job: Job, frame: int) -> list[str]:
    """The input specs of one frame (frame tokens replaced)."""
    out = []
    for spec in job.inputs:
        role, path = _split_spec(spec)
        pat = job.pattern(path)
        p = pat.path(frame) if pat else path
        out.append(f"{role}={p}" if role else p)
    return out


def frame_output(job: Job, frame: int) -> str:
    pat = job.pattern(job.output)
    return pat.path(frame) if pat else job.output


def aov_paths(job: Job, output: str) -> dict[str, str]:
    """Where the AOVs of a frame go: {"*": layered exr} or {aov: file}."""
    base = Path(output)
    stem = base.with_suffix("")
    if job.aov_mode == "layers":
        return {"*": f"{stem}.aovs.exr"}
    return {a: f"{stem}.{a}.exr" for a in job.aovs}


class _Device:
    """One worker: a runtime, its FrameProcessor and a thread that processes decoded frames."""

    def __init__(self, job: Job, selector: str | None, index: int) -> None:
        from clfx.pipeline import FrameProcessor

        self.proc = FrameProcessor.create(selector, job.settings, max_memory=job.max_memory,
                                          dither_bits=8 if job.bits == 8 else 0, linear_output=job.linear_output)
        self.runtime = self.proc.runtime
        self.name = f"{self.runtime.info.short()} #{index}"  # #k: the context, when a device has several


class BatchRunner:
    """Runs a :class:`Job`; ``on_result`` is called (from the main thread) as each frame finishes."""

    def __init__(self, job: Job, on_result: Callable[[FrameResult], None] | None = None) -> None:
        self.job = job
        self.on_result = on_result or (lambda r: None)
        self._stop = threading.Event()
        self._interrupted = threading.Event()
        self._sources_logged = threading.Event()
        self._log_lock = threading.Lock()

    # -- per-frame stages ---------------------------------------------------------------------------
    def _camera(self, frame: int, w: int, h: int) -> Camera | None:
        job = self.job
        if job.camera_pattern:
            pat = job.pattern(job.camera_pattern)
            path = pat.path(frame) if pat else job.camera_pattern
            return Camera.from_json(path, w, h)
        if job.camera is not None:
            return job.camera.scaled(w, h) if (job.camera.width, job.camera.height) != (w, h) else job.camera
        if job.camera_builder is not None:
            return job.camera_builder(w, h)
        return None

    def decode(self, frame: int):
        """One frame's G-buffer and camera, and the decode time in ms (a missing input is FileNotFoundError)."""
        from clfx.io import image_size, read_frame

        specs = frame_inputs(self.job, frame)
        for spec in specs:
            path = _split_spec(spec)[1]
            if not os.path.lexists(path):
                raise FileNotFoundError(path)  # a missing frame: --skip-missing may skip it
            check_input_file(path)  # a directory, FIFO or device is an error, never "missing"
        t0 = time.perf_counter()
        cam = None
        if self.job.camera_pattern or self.job.camera_builder or self.job.camera is not None:
            cam = self._camera(frame, *image_size(_split_spec(specs[0])[1]))
        data = read_frame(specs, camera=cam, **self.job.read_options)
        with self._log_lock:  # decodes run in parallel: only the first frame logs its sources at INFO
            level = logging.DEBUG if self._sources_logged.is_set() else logging.INFO
            self._sources_logged.set()
        for role, src in data.sources.items():
            log.log(level, "frame %d: %s <- %s", frame, role, src)
        if cam is None and data.camera is not None:
            cam = data.camera
        return data, cam, (time.perf_counter() - t0) * 1e3

    def _encode(self, res: FrameResult, image: np.ndarray, intermediates: dict[str, np.ndarray],
                alpha: str = "unassociated") -> None:
        from clfx.io import write_image, write_layers

        t0 = time.perf_counter()
        # (a missing output folder - a frame token may name it too - is created by the first write into it)
        meta = dict(self.job.metadata, **{"clfx:frame": str(res.frame), "clfx:device": res.device})
        if self.job.aovs:
            paths = aov_paths(self.job, res.output)
            if "*" in paths:
                write_layers(paths["*"], {a: intermediates[a] for a in self.job.aovs}, "half", meta)
                res.aovs = [paths["*"]]
            else:
                for a, p in paths.items():
                    write_image(p, intermediates[a], "half", meta)
                res.aovs = list(paths.values())
        # the beauty last: once it exists under its final name the frame is complete (skip-existing)
        write_image(res.output, image, self.job.bits, meta, alpha=alpha)
        res.encode_ms = (time.perf_counter() - t0) * 1e3

    # -- the run --------------------------------------------------------------------------------------
    def run(self) -> Report:
        job = self.job
        frames = job.frame_numbers()
        t_start = time.perf_counter()
        devices = []
        for sel in job.devices:
            first = _Device(job, sel, len(devices))
            devices.append(first)
            streams = job.streams or (2 if first.runtime.info.type == "gpu" else 1)
            for _ in range(streams - 1):  # a second context: its upload and download overlap the first's compute
                devices.append(_Device(job, sel, len(devices)))
        setup = time.perf_counter() - t_start
        t_start = time.perf_counter()
        results: list[FrameResult] = []
        finished: queue.Queue = queue.Queue()
        ready: queue.Queue = queue.Queue()
        slots = threading.BoundedSemaphore(2 * len(devices) + job.io_threads)
        io = ThreadPoolExecutor(max(1, job.io_threads), thread_name_prefix="clfx-io")
        sheet_frame: list[int | None] = [None]  # set before the frame is submitted, read by the workers

        def finish(res: FrameResult) -> None:
            slots.release()
            finished.put(res)

        def decode(frame: int, out: str) -> None:
            try:
                data, cam, ms = self.decode(frame)
            except FileNotFoundError as exc:
                missing = InputError(f"{exc.args[0]}: no such file (missing input)")
                res = FrameResult(frame, "failed", out).fail(missing)
                if job.skip_missing:
                    res.status = "skipped"
                finish(res)
                return
            except Exception as exc:  # noqa: BLE001 - every frame must report, or the run would wait forever
                finish(FrameResult(frame, "failed", out).fail(exc))
                return
            ready.put((frame, out, data, cam, ms))

        def encode(res: FrameResult, image, inter, sheet_inputs, alpha) -> None:
            try:
                self._encode(res, image, inter, alpha)
                if sheet_inputs is not None:
                    self._write_sheet(sheet_inputs, inter, image)
            except Exception as exc:  # noqa: BLE001 - as in decode
                res.fail(exc)
            finish(res)

        def worker(dev: _Device) -> None:
            while True:
                item = ready.get()
                if item is None:
                    return
                frame, out, data, cam, decode_ms = item
                res = FrameResult(frame, "ok", out, device=dev.name, decode_ms=decode_ms)
                try:
                    t0 = time.perf_counter()
                    inputs = data.graph_inputs()
                    if job.environment is not None:
                        inputs["environment"] = job.environment
                    r = dev.proc.process(inputs, frame=frame, camera=cam, capture=tuple(job.aovs))
                    res.process_ms = (time.perf_counter() - t0) * 1e3
                    res.timings_ms = r.pass_times_ms
                except Exception as exc:  # noqa: BLE001 - a device or input error fails this frame only
                    finish(res.fail(exc))
                    continue
                if self._interrupted.is_set():  # SIGINT/SIGTERM: nothing new is written
                    finish(res.fail(InputError("not written: the run was interrupted")))
                    continue
                # the sheet shows the first frame of the range this run processes, whichever device is first
                sheet_inputs = data if (job.contact_sheet is not None and frame == sheet_frame[0]) else None
                io.submit(encode, res, r.image, r.intermediates, sheet_inputs, r.alpha)

        threads = [threading.Thread(target=worker, args=(d,), name=f"clfx-dev{k}", daemon=True)
                   for k, d in enumerate(devices)]
        for t in threads:
            t.start()
        submitted = 0
        try:
            for frame in frames:
                out = frame_output(job, frame)
                if job.skip_existing and os.path.lexists(out):
                    why = self._incomplete(frame, out)
                    if why is None:
                        results.append(FrameResult(frame, "exists", out))
                        self.on_result(results[-1])
                        continue
                    log.warning("frame %d: %s exists but %s; processing the frame again", frame, out, why)
                while not slots.acquire(blocking=False):
                    self._drain(finished, results, block=True)  # a result frees its slot before it is queued
                if self._stop.is_set():
                    slots.release()
                    break
                if sheet_frame[0] is None:
                    sheet_frame[0] = frame
                io.submit(decode, frame, out)
                submitted += 1
                self._drain(finished, results)
            while sum(1 for r in results if r.status != "exists") < submitted:
                self._drain(finished, results, block=True)
        except BaseException:
            # SIGINT/SIGTERM (clfx.errors.Interrupted) or an error of the run itself: decode nothing more,
            # write nothing new; encodes already running finish (a complete file, renamed) or fail cleanly
            self._stop.set()
            self._interrupted.set()
            while True:
                try:
                    ready.get_nowait()
                except queue.Empty:
                    break
            raise
        finally:
            for _ in threads:
                ready.put(None)
            for t in threads:
                t.join(timeout=60)
            io.shutdown(wait=True, cancel_futures=self._interrupted.is_set())
            if self._interrupted.is_set():
                from clfx.files import remove_live_temporaries

                remove_live_temporaries()
        if job.contact_sheet is not None and sheet_frame[0] is not None:
            first = next((r for r in results if r.frame == sheet_frame[0]), None)
            if first is not None and first.status != "ok":
                log.warning("contact sheet %s not written: frame %d, the first of the range, %s", job.contact_sheet,
                            first.frame, first.status)
        order = {f: k for k, f in enumerate(frames)}
        return Report(sorted(results, key=lambda r: order[r.frame]), time.perf_counter() - t_start, setup)

    def _incomplete(self, frame: int, out: str) -> str | None:
        """Why an existing output is not a finished frame (None when it is): it must be a regular file that
        opens, whose every part reads in full, with the size of this frame's input (when that is readable)."""
        from clfx.io import image_size

        expected = None
        try:
            expected = image_size(_split_spec(frame_inputs(self.job, frame)[0])[1])
        except ClfxError:
            pass  # a missing or bad input is reported when the frame is decoded
        return output_problem(out, expected)

    def _drain(self, finished: queue.Queue, results: list[FrameResult], block: bool = False) -> None:
        while True:
            try:
                res = finished.get() if block else finished.get_nowait()
            except queue.Empty:
                return
            results.append(res)
            if res.status == "failed" and not self.job.keep_going:
                self._stop.set()
            self.on_result(res)
            block = False

    def _write_sheet(self, data, intermediates: dict[str, np.ndarray], image: np.ndarray) -> None:
        from clfx.sheet import contact_sheet_tiles, write_contact_sheet

        tiles = contact_sheet_tiles(data.graph_inputs(), intermediates, image)
        write_contact_sheet(self.job.contact_sheet, tiles)
        log.info("wrote contact sheet %s", self.job.contact_sheet)


def prepare_output_folders(job: Job) -> None:
    """Before a run writes: remove temporaries that stopped clfx runs left in its output folders (as the first
    frame, its AOV files and the contact sheet name them). Folders that do not exist yet are created by the first
    write into them (clfx.files.ensure_folder; check_output_path made sure they can be), so a run that fails
    at once leaves none behind."""
    from clfx.files import remove_stale_temporaries

    frames = job.frame_numbers()
    out = frame_output(job, frames[0])
    paths = [out] + (list(aov_paths(job, out).values()) if job.aovs else []) + [job.contact_sheet or out]
    for folder in dict.fromkeys(Path(p).parent for p in paths):
        if folder.is_dir():
            remove_stale_temporaries(folder)


def output_problem(path: str, expected_size: tuple[int, int] | None = None) -> str | None:
    """None when ``path`` is a complete image (``--skip-existing``'s "done"); else what is wrong with it."""
    import OpenImageIO as oiio

    from clfx.files import check_input_file
    from clfx.io import _oiio_error, display_size

    try:
        check_input_file(path, "output")
    except ClfxError as exc:
        return str(exc).split(": ", 1)[-1]
    if os.path.getsize(path) == 0:
        return "is empty (0 bytes)"
    if path.lower().endswith(".png"):
        broken = png_structure_problem(path)
        if broken:  # libpng would print its own "libpng error: ..." line to stderr on such a file
            return broken
    inp = oiio.ImageInput.open(path)
    if inp is None:
        return f"does not open as an image ({_oiio_error() or 'unreadable header'})"
    try:
        size = display_size(inp.spec())
        if expected_size is not None and tuple(size) != tuple(expected_size):
            return f"is {size[0]}x{size[1]}, not the input's {expected_size[0]}x{expected_size[1]}"
        sub = 0
        while inp.seek_subimage(sub, 0):
            if inp.read_image(sub, 0, 0, inp.spec().nchannels, oiio.FLOAT) is None:
                return f"is truncated or damaged ({_oiio_error(inp) or 'its pixels do not read'})"
            sub += 1
    finally:
        inp.close()
    return None


def png_structure_problem(path: str) -> str | None:
    """What is wrong with the chunk structure of a PNG file (signature, each chunk's length and CRC, up to IEND),
    read without libpng; None when it is whole. A file cut short by a killed writer is found here, before the
    decoder, whose library writes its complaints to the terminal itself."""
    import zlib

    with open(path, "rb") as f:
        if f.read(8) != b"\x89PNG\r\n\x1a\n":
            return "does not open as an image (not a PNG signature)"
        while True:
            head = f.read(8)
            if len(head) < 8:
                return "is truncated or damaged (ends before its IEND chunk)"
            length, kind = int.from_bytes(head[:4], "big"), head[4:]
            data = f.read(length)
            crc = f.read(4)
            if len(data) < length or len(crc) < 4:
                return f"is truncated or damaged (its {kind.decode('latin-1')!r} chunk is cut short)"
            if zlib.crc32(kind + data) & 0xFFFFFFFF != int.from_bytes(crc, "big"):
                return f"is truncated or damaged (its {kind.decode('latin-1')!r} chunk fails its CRC)"
            if kind == b"IEND":
                return None


def stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def check_job(job: Job, camera_path: str | None = None, environment: str | None = None) -> None:
    """Usage errors before any work: each role once, tokens in inputs/output agree with --frames, and no output
    (beauty, AOV file, contact sheet) is an input of any frame."""
    from clfx.io import check_roles

    check_roles(job.inputs)
    _check_tokens(job)
    check_outputs_not_inputs(job, camera_path, environment)


def check_outputs_not_inputs(job: Job, camera_path: str | None = None, environment: str | None = None) -> None:
    """UsageError when any output of the run is one of its inputs (after links; hard links too), so that
    ``clfx process y.exr -o y.exr`` and in-place sequences are refused before anything is read."""
    from clfx.files import check_not_inputs

    frames = job.frame_numbers()
    seq = job.frames is not None
    inputs: list[tuple[str, str]] = []
    outputs: list[tuple[str, str]] = []
    for f in frames:
        tag = f" (frame {f})" if seq else ""
        inputs += [(f"input{tag}", _split_spec(spec)[1]) for spec in frame_inputs(job, f)]
        out = frame_output(job, f)
        outputs.append((f"output{tag}", out))
        if job.aovs:
            outputs += [(f"AOV file{tag}", path) for path in aov_paths(job, out).values()]
        cam = camera_path or job.camera_pattern
        if cam:
            pat = job.pattern(cam)
            inputs.append((f"camera file{tag}", pat.path(f) if pat else cam))
    if environment:
        inputs.append(("environment map", environment))
    if job.contact_sheet:
        outputs.append(("contact sheet", job.contact_sheet))
    check_not_inputs(outputs, inputs)


def _check_tokens(job: Job) -> None:
    tokens_in = [has_frame_token(_split_spec(s)[1]) for s in job.inputs]
    if job.frames is None:
        if any(tokens_in) or has_frame_token(job.output):
            raise InputError("the inputs or output hold a frame token (%04d, ####): give --frames, e.g. 1001-1100")
        return
    if not has_frame_token(job.output) and len(job.frames) > 1:
        raise InputError(f"{len(job.frames)} frames but the output {job.output!r} has no frame token: every frame "
                         f"would overwrite it; use e.g. out.%04d.png")
    if not any(tokens_in) and len(job.frames) > 1:
        raise InputError("several frames but no input holds a frame token (%04d, ####)")

"""The production frame processor behind ``clfx process``: sequences, overlapped I/O, several devices.

One run processes a list of frames. Per frame: **decode** (OpenImageIO, on a pool of host threads; it
releases the GIL), **process** (one worker thread per OpenCL device, each with its own context, queue and
compiled plan), **encode** (host threads, written under a temporary name and renamed when complete). While a
device works on frame N, frame N+1 is decoded and frame N-1 encoded. On a GPU each device gets two contexts
(``streams``), so one frame's upload and download overlap the other's compute (double buffering); a CPU
device gets one (its cores are the host's). At most ``2 * contexts + io_threads`` frames are in flight, so
memory stays bounded whatever the sequence length.

Frames are independent and every noise source is a hash of (pixel, frame, seed), so the result of a frame
does not depend on which device processed it or in which order. With temporal accumulation on
(``temporal.enabled``, :mod:`clfx.temporal`) they are not: the shot runs in order on one device context, and
each frame to write is preceded by the up to ``temporal.frames`` earlier frames of the shot it averages
(processed, not written, when this run does not write them: a chunk, a resumed run), so every chunking of a
shot writes the same pixels.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import queue
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from clfx.camera import Camera
from clfx.errors import EXIT_FAILED, EXIT_SKIPPED, ClfxError, DeviceError, InputError, exit_code_for, one_line, shown
from clfx.files import check_input_file, remove_live_temporaries
from clfx.io import (  # (output_problem: re-exported, for older imports)
    ReadRequest,
    image_size,
    output_problem,
    parse_input_spec,
    read_frame,
    write_image,
    write_layers,
)
from clfx.job import Job, aov_paths, frame_inputs, frame_output, graph_inputs
from clfx.sheet import contact_sheet_tiles, write_contact_sheet
from clfx.shot import ShotAnalysis
from clfx.temporal import ShotHistory, accumulates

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
    #: why the contact sheet asked for was not written (its frame is still complete and reported "ok")
    sheet_error: str | None = None
    #: the frames the run was asked for; those beyond ``results`` were never tried (a failure stopped the run)
    requested: int = 0

    @property
    def untried(self) -> int:
        return max(0, self.requested - len(self.results))

    def count(self, status: str) -> int:
        return sum(1 for r in self.results if r.status == status)

    @property
    def exit_code(self) -> int:
        """0 all done (or already there); 1 a frame failed (5 when it was a device error, 2 a usage error);
        3 some frames were skipped (missing input)."""
        failed = [r for r in self.results if r.status == "failed"]
        if failed:
            return failed[0].exit_code
        if self.sheet_error:
            return EXIT_FAILED  # an output asked for is not there
        if self.count("skipped"):
            return EXIT_SKIPPED
        return 0

    @property
    def fps(self) -> float:
        done = self.count("ok")
        return done / self.seconds if self.seconds > 0 else 0.0


class _Device:
    """One worker: a runtime, its FrameProcessor and a thread that processes decoded frames."""

    def __init__(self, job: Job, selector: str | None, index: int) -> None:
        from clfx.pipeline import FrameProcessor  # (here: it brings pyopencl; a job is checked without OpenCL)

        self.proc = FrameProcessor.create(selector, job.settings, max_memory=job.max_memory,
                                          dither_bits=8 if job.bits == 8 else 0, linear_output=job.linear_output)
        self.runtime = self.proc.runtime
        self.name = f"{self.runtime.info.short()} #{index}"  # #k: the context, when a device has several


def _with_chain_cost(job: Job, devices: list[_Device], in_flight: int) -> ReadRequest:
    """The job's read request with :attr:`~clfx.limits.ReadLimits.chain_bytes_per_pixel` set from the plan of its
    chain (made at 128x128, pure Python): the host arrays of every frame in flight (inputs, download, encode)
    and, on a CPU device, the graph's buffers of every device. Unchanged where no plan can be made."""
    request = job.read_request
    limits = request.limits
    if limits is None or not devices:
        return request
    size = 128
    try:
        inputs = graph_inputs(job.settings)
        plan = devices[0].proc.make_plan(size, size, inputs, Camera.from_fov(size, size, 40.0))
    except ClfxError as exc:
        log.debug("no chain estimate for the memory check: %s", exc)
        return request
    px = size * size
    host = plan.host_bytes / px + 2 * 16  # inputs and outputs, then the float RGBA result and its encoded copy
    device = plan.total_bytes / px if devices[0].runtime.info.type == "cpu" else 0.0
    return dataclasses.replace(request, limits=dataclasses.replace(
        limits, chain_bytes_per_pixel=host * in_flight + device * len(devices)))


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
        specs = frame_inputs(self.job, frame)
        for spec in specs:
            path = parse_input_spec(spec)[1]
            if not os.path.lexists(path):
                raise FileNotFoundError(path)  # a missing frame: --skip-missing may skip it
            check_input_file(path)  # a directory, FIFO or device is an error, never "missing"
        t0 = time.perf_counter()
        cam = None
        if self.job.camera_pattern or self.job.camera_builder or self.job.camera is not None:
            cam = self._camera(frame, *image_size(parse_input_spec(specs[0])[1]))
        data = read_frame(specs, getattr(self, "_request", self.job.read_request), camera=cam)
        with self._log_lock:  # decodes run in parallel: only the first frame logs its sources at INFO
            level = logging.DEBUG if self._sources_logged.is_set() else logging.INFO
            self._sources_logged.set()
        for role, src in data.sources.items():
            log.log(level, "frame %d: %s <- %s", frame, role, src)
        if data.camera is not None:  # the header's, or the one given widened to an overscan (read_frame)
            cam = data.camera
        return data, cam, (time.perf_counter() - t0) * 1e3

    def _encode(self, res: FrameResult, image: np.ndarray, intermediates: dict[str, np.ndarray],
                alpha: str = "unassociated", windows=None) -> None:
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
        write_image(res.output, image, self.job.bits, meta, alpha=alpha, windows=_kept_windows(windows))
        res.encode_ms = (time.perf_counter() - t0) * 1e3

    # -- the run --------------------------------------------------------------------------------------
    def run(self) -> Report:
        """Process every frame of the job; the report lists each frame's result in the job's frame order."""
        job = self.job
        frames = job.frame_numbers()
        check_shot_analysis(job, frames)
        t_start = time.perf_counter()
        devices = self._open_devices()
        in_flight = 2 * len(devices) + job.io_threads
        self._request = _with_chain_cost(job, devices, in_flight)
        setup = time.perf_counter() - t_start
        t_start = time.perf_counter()
        self._results: list[FrameResult] = []
        self._finished: queue.Queue = queue.Queue()
        self._ready: queue.Queue = queue.Queue()
        self._slots = threading.BoundedSemaphore(in_flight)
        self._io = ThreadPoolExecutor(max(1, job.io_threads), thread_name_prefix="clfx-io")
        self._sheet_frame: int | None = None  # set before the frame is submitted, read by the workers
        self._sheet_error: str | None = None
        threads = [threading.Thread(target=self._worker, args=(d,), name=f"clfx-dev{k}", daemon=True)
                   for k, d in enumerate(devices)]
        for t in threads:
            t.start()
        try:
            if accumulates(job.settings):
                self._run_shot(frames, devices[0], len(devices))
            else:
                self._submit_all(frames)
        except BaseException:
            # SIGINT/SIGTERM (clfx.errors.Interrupted) or an error of the run itself: decode nothing more,
            # write nothing new; encodes already running finish (a complete file, renamed) or fail cleanly
            self._stop.set()
            self._interrupted.set()
            while True:
                try:
                    self._ready.get_nowait()
                except queue.Empty:
                    break
            raise
        finally:
            self._shut_down(threads)
        self._check_sheet()
        order = {f: k for k, f in enumerate(frames)}
        return Report(sorted(self._results, key=lambda r: order[r.frame]), time.perf_counter() - t_start, setup,
                      sheet_error=self._sheet_error, requested=len(frames))

    def _open_devices(self) -> list[_Device]:
        devices: list[_Device] = []
        for sel in self.job.devices:
            first = _Device(self.job, sel, len(devices))
            devices.append(first)
            streams = self.job.streams or (2 if first.runtime.info.type == "gpu" else 1)
            for _ in range(streams - 1):  # a second context: its upload and download overlap the first's compute
                devices.append(_Device(self.job, sel, len(devices)))
        return devices

    def _submit_all(self, frames: list[int]) -> None:
        """Queue each frame's decode as a slot frees (skip-existing frames are reported at once), then wait."""
        job, results = self.job, self._results
        submitted = 0
        for frame in frames:
            out = frame_output(job, frame)
            if job.skip_existing and os.path.lexists(out):
                why = self._incomplete(frame, out)
                if why is None:
                    results.append(FrameResult(frame, "exists", out))
                    self.on_result(results[-1])
                    continue
                log.warning("frame %d: %s exists but %s; processing the frame again", frame, out, why)
            while not self._slots.acquire(blocking=False):
                self._drain(self._finished, results, block=True)  # a result frees its slot before it is queued
            if self._stop.is_set():
                self._slots.release()
                break
            if self._sheet_frame is None:
                self._sheet_frame = frame
            self._io.submit(self._decode_stage, frame, out)
            submitted += 1
            self._drain(self._finished, results)
        while sum(1 for r in results if r.status != "exists") < submitted:
            self._drain(self._finished, results, block=True)

    def _run_shot(self, frames: list[int], dev: _Device, n_devices: int) -> None:
        """Temporal accumulation: the frames in the shot's order through one FrameSequence on ``dev``, each
        preceded by the earlier frames it averages (clfx.temporal.run_order); decodes run ahead on the I/O
        threads and encodes behind, as in the parallel path. A frame that is missing or fails starts a new
        history for the next (the sequence's gap)."""
        job, results = self.job, self._results
        if n_devices > 1:
            log.info("temporal accumulation: the shot runs in order on %s alone", dev.name)
        shot, cuts = shot_of(job)
        seq = dev.proc.sequence(cuts)
        steps = iter(self._shot_order(seq.temporal, frames, job.shot_frames or shot or frames))
        pending: deque = deque()

        def read_ahead() -> None:
            step = next(steps, None)
            if step is not None:
                pending.append((step, self._io.submit(self.decode, step[0])))

        for _ in range(2 + job.io_threads):
            read_ahead()
        reported = 0
        while pending and not self._stop.is_set():
            (frame, written), decoded = pending.popleft()
            read_ahead()
            if written and self._sheet_frame is None:
                self._sheet_frame = frame
            reported += self._shot_frame(seq, dev, frame, written, decoded)
        while sum(1 for r in results if r.status != "exists") < reported:
            self._drain(self._finished, results, block=True)

    def _shot_order(self, temporal: ShotHistory, frames: list[int], shot: list[int]) -> list[tuple[int, bool]]:
        """The shot path's frames in ``temporal``'s order, each with whether it is written (finished outputs are
        reported as there at once, with --skip-existing, and become history-only frames). ``shot``: the whole
        shot's frames (the job's, its shot analysis's, or its own), which the history frames come from."""
        job, write = self.job, []
        in_shot = set(shot)
        outside = [f for f in frames if f not in in_shot]
        if outside:
            raise InputError(f"frame {outside[0]} is not in the shot analysis "
                             f"{job.settings.auto_exposure.shot_analysis} (temporal accumulation takes the shot's "
                             "frames and cuts from it): analyze the whole shot")
        for frame in frames:
            out = frame_output(job, frame)
            if job.skip_existing and os.path.lexists(out):
                why = self._incomplete(frame, out)
                if why is None:
                    self._results.append(FrameResult(frame, "exists", out))
                    self.on_result(self._results[-1])
                    continue
                log.warning("frame %d: %s exists but %s; processing the frame again", frame, out, why)
            write.append(frame)
        order = temporal.order(shot, write)
        early = [f for f, w in order if not w]
        if early:
            log.info("temporal accumulation: %d earlier frame(s) processed as history only (%s)", len(early),
                     ", ".join(map(str, early[:8])) + (" ..." if len(early) > 8 else ""))
        return order

    def _shot_frame(self, seq, dev: _Device, frame: int, written: bool, decoded) -> int:
        """One frame of the shot path; 1 when it was reported (or queued for its encode), else 0."""
        job = self.job
        out = frame_output(job, frame)
        try:
            data, cam, decode_ms = decoded.result()
        except Exception as exc:  # noqa: BLE001 - reported like the parallel path's decode failures
            seq.gap()
            if isinstance(exc, FileNotFoundError):
                exc = InputError(f"{shown(exc.args[0])}: no such file (missing input)")
            if not written:
                log.warning("temporal accumulation: earlier frame %d cannot be read (%s); the next frame starts a "
                            "new history", frame, one_line(str(exc)))
                return 0
            res = FrameResult(frame, "failed", out).fail(exc)
            if job.skip_missing and "missing input" in str(exc):
                res.status = "skipped"
            self._report(res)
            return 1
        res = FrameResult(frame, "ok", out, device=dev.name, decode_ms=decode_ms)
        try:
            r = self._process(seq, res, data, cam, tuple(job.aovs) if written else ())
        except Exception as exc:  # noqa: BLE001 - a device or input error fails this frame only
            if not written:
                log.warning("temporal accumulation: earlier frame %d failed (%s); the next frame starts a new "
                            "history", frame, one_line(str(exc)))
                return 0
            self._report(res.fail(exc))
            return 1
        if not written:
            return 0
        if self._interrupted.is_set():
            self._report(res.fail(InputError("not written: the run was interrupted")))
            return 1
        self._acquire_slot()
        sheet_inputs = data if (job.contact_sheet is not None and frame == self._sheet_frame) else None
        self._io.submit(self._encode_stage, res, r.image, r.intermediates, sheet_inputs, r.alpha, data)
        return 1

    def _process(self, processor, res: FrameResult, data, cam, capture: tuple[str, ...]):
        """One decoded frame through ``processor`` (a FrameProcessor or a FrameSequence), its times into ``res``."""
        t0 = time.perf_counter()
        inputs = data.graph_inputs()
        if self.job.environment is not None:
            inputs["environment"] = self.job.environment
        r = processor.process(inputs, frame=res.frame, camera=cam, capture=capture, margins=data.margins)
        res.process_ms = (time.perf_counter() - t0) * 1e3
        res.timings_ms = r.pass_times_ms
        return r

    def _acquire_slot(self) -> None:
        while not self._slots.acquire(blocking=False):
            self._drain(self._finished, self._results, block=True)

    def _report(self, res: FrameResult) -> None:
        """A frame's result that needs no encode (the shot path): through the same queue as the rest."""
        self._acquire_slot()
        self._finish(res)
        self._drain(self._finished, self._results)

    def _finish(self, res: FrameResult) -> None:
        self._slots.release()
        self._finished.put(res)

    def _decode_stage(self, frame: int, out: str) -> None:
        try:
            data, cam, ms = self.decode(frame)
        except FileNotFoundError as exc:
            missing = InputError(f"{shown(exc.args[0])}: no such file (missing input)")
            res = FrameResult(frame, "failed", out).fail(missing)
            if self.job.skip_missing:
                res.status = "skipped"
            self._finish(res)
            return
        except MemoryError as exc:  # the estimate was passed but the host ran out: one line naming the frame
            first = parse_input_spec(frame_inputs(self.job, frame)[0])[1]
            self._finish(FrameResult(frame, "failed", out).fail(DeviceError(
                f"{shown(first)}: the host ran out of memory while decoding it ({exc}); lower --max-memory or "
                f"--io-threads, or free memory")))
            return
        except Exception as exc:  # noqa: BLE001 - every frame must report, or the run would wait forever
            self._finish(FrameResult(frame, "failed", out).fail(exc))
            return
        self._ready.put((frame, out, data, cam, ms))

    def _encode_stage(self, res: FrameResult, image, inter, sheet_inputs, alpha, data=None) -> None:
        """Write a processed frame (``data``: its decoded Frame, whose windows an EXR keeps): an overscan read
        whole is cropped to the display window here, unless the job keeps it (--keep-overscan)."""
        windows = None if data is None else data.windows
        if data is not None and any(data.margins) and not self.job.keep_overscan:
            image, inter, windows = data.display(image), {k: data.display(v) for k, v in inter.items()}, None
        try:
            self._encode(res, image, inter, alpha, windows)
        except Exception as exc:  # noqa: BLE001 - as in decode
            res.fail(exc)
        if sheet_inputs is not None and res.status != "failed":
            try:  # the frame is complete on disk whatever happens to the sheet: only the sheet fails
                self._write_sheet(sheet_inputs, inter, image)
            except Exception as exc:  # noqa: BLE001 - a full disk, a bad sheet path
                self._sheet_error = one_line(str(exc) if isinstance(exc, ClfxError) else f"{type(exc).__name__}: {exc}")
                log.error("contact sheet %s not written: %s", shown(self.job.contact_sheet), self._sheet_error)
        self._finish(res)

    def _worker(self, dev: _Device) -> None:
        job = self.job
        while True:
            item = self._ready.get()
            if item is None:
                return
            frame, out, data, cam, decode_ms = item
            res = FrameResult(frame, "ok", out, device=dev.name, decode_ms=decode_ms)
            try:
                r = self._process(dev.proc, res, data, cam, tuple(job.aovs))
            except Exception as exc:  # noqa: BLE001 - a device or input error fails this frame only
                self._finish(res.fail(exc))
                continue
            if self._interrupted.is_set():  # SIGINT/SIGTERM: nothing new is written
                self._finish(res.fail(InputError("not written: the run was interrupted")))
                continue
            # the sheet shows the first frame of the range this run processes, whichever device is first
            sheet_inputs = data if (job.contact_sheet is not None and frame == self._sheet_frame) else None
            self._io.submit(self._encode_stage, res, r.image, r.intermediates, sheet_inputs, r.alpha, data)

    def _shut_down(self, threads: list[threading.Thread]) -> None:
        for _ in threads:
            self._ready.put(None)
        for t in threads:
            t.join(timeout=60)
        self._io.shutdown(wait=True, cancel_futures=self._interrupted.is_set())
        if self._interrupted.is_set():
            remove_live_temporaries()

    def _check_sheet(self) -> None:
        sheet = self.job.contact_sheet
        if sheet is not None and self._sheet_frame is not None:
            first = next((r for r in self._results if r.frame == self._sheet_frame), None)
            if first is not None and first.status != "ok":
                log.warning("contact sheet %s not written: frame %d, the first of the range, %s", sheet,
                            first.frame, first.status)

    def _incomplete(self, frame: int, out: str) -> str | None:
        """Why an existing output is not a finished frame (None when it is): it must be a regular file that
        opens, whose every part reads in full, with the size of this frame's input (when that is readable)."""
        expected = None
        try:
            expected = image_size(parse_input_spec(frame_inputs(self.job, frame)[0])[1])
        except ClfxError:
            pass  # a missing or bad input is reported when the frame is decoded
        if self.job.aovs:  # the AOV files are written before the beauty: each must be there and whole too
            for aov in aov_paths(self.job, out).values():
                if not os.path.lexists(aov):
                    return f"its AOV file {shown(aov)} is missing"
                problem = output_problem(aov)  # whole, at its own size (an AOV may be a half-resolution layer)
                if problem:
                    return f"its AOV file {shown(aov)} {problem}"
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
        inputs = data.graph_inputs()
        if any(data.margins) and not self.job.keep_overscan:
            inputs = {k: data.display(v) if v.shape[:2] == (data.height, data.width) else v for k, v in inputs.items()}
        tiles = contact_sheet_tiles(inputs, intermediates, image)
        write_contact_sheet(self.job.contact_sheet, tiles)
        log.info("wrote contact sheet %s", self.job.contact_sheet)


def check_shot_analysis(job: Job, frames: list[int]) -> None:
    """The job's shot analysis, read and checked as data before any device opens or frame is read: a NaN, an
    exposure out of range or a frame the analysis lacks fails the run in one line and writes nothing."""
    ae = job.settings.auto_exposure
    if not ae.shot_analysis or not (ae.enabled or accumulates(job.settings)):
        return

    shot = ShotAnalysis.load_cached(ae.shot_analysis)
    if ae.enabled:
        known = set(shot.frames) | set(shot.missing)
        outside = [f for f in frames if f not in known]
        if outside:
            raise InputError(f"frame {outside[0]} is not in the shot analysis {shown(ae.shot_analysis)} (frames "
                             f"{shot.frames[0]}-{shot.frames[-1]}): analyze the frames this run writes")


def shot_of(job: Job) -> tuple[list[int] | None, tuple[int, ...] | None]:
    """The frames and cuts of the job's shot analysis (``auto_exposure.shot_analysis``: the whole shot, whatever
    part of it this run writes), or (None, None) without one (then a camera jump starts a new history)."""
    path = job.settings.auto_exposure.shot_analysis
    if not path:
        return None, None

    shot = ShotAnalysis.load_cached(path)
    return shot.shot_frames, tuple(shot.cuts)


def _kept_windows(windows):
    """An input's windows for an EXR output to keep, or None where the data window is the display window."""
    if windows is None:
        return None
    (dx, dy, dw, dh), (fx, fy, fw, fh) = windows
    return None if (dx, dy, dw, dh, fx, fy) == (0, 0, fw, fh, 0, 0) else windows



"""Beyond one machine: a shot's frames on a Dask cluster, and render-farm chunking.

``clfx process ... --scheduler tcp://HOST:8786`` (or ``--cluster local:N``) sends the frames to a
``dask.distributed`` cluster in chunks. Each worker runs its chunk through the same :class:`~clfx.batch.BatchRunner`
as a local run, on its own devices (a GPU when it has one, else PoCL), and writes the outputs straight to the
shared output location under a temporary name, renamed when complete. The client gathers the frames' results
into one progress bar (or ``--json`` lines), the same summary and the same exit codes as a local run.

Nothing lost, nothing done twice:

* A worker that dies has its chunk retried elsewhere by Dask (its ``distributed.scheduler.allowed-failures``
  setting is honoured). Every output carries the run's id (``clfx:run``): a retried chunk leaves the frames
  an earlier try of this run completed, and redoes the rest.
* A frame that fails is retried on its own up to ``retries`` times (not for a missing input). One that fails
  on every try is reported with its error and does not stop the other chunks, unless ``fail_fast``.
* Every requested frame ends written, failed or skipped, never absent. A chunk the cluster loses (its future
  cancelled, the scattered job lost with every worker that held it, a worker dying on every try) is resubmitted
  within ``retries`` (each frame counts a try), then its frames are reported as failed (exit 1).
* A worker that stops making progress (no frame finished and no chunk started for ``chunk_timeout`` seconds
  while it holds chunks of this run: a hung GPU, a SIGSTOP, a network partition) is dropped from the run: its
  chunks go to the other workers, as a try of each frame; a chunk that the scheduler had queued on a dropped
  worker is taken back at once. A chunk's start (opening the device, building kernels cold) never counts: the
  worker says it is alive every second until its first frame is done (at most :data:`COLD_START_LIMIT`). With no
  worker at all for ``chunk_timeout``, or no sign of life from any worker for :data:`DEADLINE_FACTOR` times it
  (the run-level deadline), the frames left fail: a cluster run always ends.
* Frames are independent and every noise source hashes (pixel, frame, seed), so the pixels do not depend on
  the worker, the chunk size or the order.

Render farms run one task per chunk with the plain CLI: ``--chunk K/N`` (or ``--frames``), and ``clfx farm``
prints the task list.

Dask is an optional extra (``pip install 'clfx[cluster]'``).
"""
from __future__ import annotations

import asyncio
import dataclasses
import logging
import os
import threading
import time
import uuid
import warnings
from typing import Callable

from clfx.batch import BatchRunner, FrameResult, Report

# what the command line and older imports take from here; their home is clfx.chunks and clfx.dask_client
from clfx.chunks import (  # noqa: F401
    chunk_frames,
    default_chunk_size,
    farm_chunks,
    farm_tasks,
    frame_span,
    frames_of_chunk,
    parse_chunk,
    select_chunk,
)
from clfx.config import ClusterOptions
from clfx.dask_client import distributed_module, open_client, probe_scheduler  # noqa: F401
from clfx.errors import EXIT_FAILED, ClfxError, InputError, SettingsError, UsageError, one_line, shown
from clfx.io import header_attributes, output_problem
from clfx.job import Job, frame_output, prepare_output_folders
from clfx.opencl import device_module

log = logging.getLogger(__name__)

#: seconds a worker holding chunks of a run may go without finishing a frame before it counts as hung (a frame
#: takes seconds on a CPU at 720p, well under a second on a GPU; --chunk-timeout raises it for huge frames)
DEFAULT_CHUNK_TIMEOUT = 600.0
#: the longest a chunk's start (device, kernel builds) may take before its first frame is done, in seconds
COLD_START_LIMIT = 600.0
#: the run-level deadline: with frames left and no worker showing a sign of life (a frame done, a chunk started, a
#: heartbeat) for this many times --chunk-timeout, the frames left fail
DEADLINE_FACTOR = 5
#: how often the client looks at the cluster (results, lost chunks, hung workers), in seconds
_POLL = 0.5
#: the longest wait for a finished chunk's results (a few hundred bytes) from its worker
_FETCH_TIMEOUT = 30.0


def progress_topic(run_id: str) -> str:
    """The Dask event topic a run's workers report progress on (a chunk started, a frame finished)."""
    return f"clfx-progress-{run_id}"



# ---------------------------------------------------------------------------------------------------
# on a worker
# ---------------------------------------------------------------------------------------------------
def _done_by_this_run(path: str, run_id: str) -> bool:
    """An earlier try of this run wrote the output (its header says so), and it is complete (read in full only
    then)."""
    try:
        if header_attributes(path).get("clfx:run") != run_id:
            return False
    except InputError:
        return False
    return output_problem(path) is None


def spread_devices(job: Job, worker_name, gpu_selectors: list[str]) -> Job:
    """A LocalCluster worker (named 0, 1, 2...) on a host with several GPUs takes GPU ``name mod count``, so
    that ``--cluster local:N`` uses every GPU; a job that names its devices, or ``$CLFX_DEVICE``, wins."""
    if job.devices != (None,) or os.environ.get("CLFX_DEVICE") or not isinstance(worker_name, int):
        return job
    if len(gpu_selectors) < 2:
        return job
    return dataclasses.replace(job, devices=(gpu_selectors[worker_name % len(gpu_selectors)],))


def _host_gpus() -> list[str]:
    try:
        from clfx.device import list_devices  # (here: pyopencl, on the worker that runs this)

        return [info.selector for info in list_devices() if info.type == "gpu"]
    except Exception:  # noqa: BLE001 - no OpenCL here: the chunk reports that itself
        return []


def process_chunk(job: Job, frames: list[int]) -> list[dict]:
    """Run on a worker: ``frames`` of ``job`` through BatchRunner, as a local run would; the results as dicts,
    each with the worker's address (``worker``). Progress (the chunk's start, each frame) goes to the client as
    Dask events on :func:`progress_topic`, so that it can tell a slow worker from a hung one."""

    run_id = job.metadata.get("clfx:run", "")
    # as the CLI does for a local run: a library's Python warning (pyopencl's CompilerWarning on a build log)
    # is not clfx's message, and a worker's stderr reaches the user's terminal
    warnings.filterwarnings("ignore", module=r"pyopencl(\.|$)")
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        worker = None
    address = worker.address if worker is not None else ""

    def progress(frame: int | None) -> None:
        if worker is not None and run_id:
            worker.log_event(progress_topic(run_id), {"worker": address, "frame": frame})

    progress(None)
    # until the chunk's first frame is done (the device opened, its kernels built: many seconds cold), the worker
    # says it is alive every second, so a cold build never counts against --chunk-timeout; bounded, and silent
    # under SIGSTOP like the rest of the process
    started = threading.Event()

    def heartbeat() -> None:
        end = time.monotonic() + COLD_START_LIMIT
        while not started.wait(1.0) and time.monotonic() < end:
            progress(None)

    threading.Thread(target=heartbeat, name="clfx-chunk-heartbeat", daemon=True).start()

    def frame_done(frame: int) -> None:
        started.set()
        progress(frame)

    try:
        return _process_chunk(job, frames, worker, address, frame_done)
    finally:
        started.set()


def _process_chunk(job: Job, frames: list[int], worker, address: str, frame_done) -> list[dict]:
    run_id = job.metadata.get("clfx:run", "")
    todo, out = [], []
    for f in frames:
        path = frame_output(job, f)
        if run_id and os.path.lexists(path) and _done_by_this_run(path, run_id):
            out.append(dict(dataclasses.asdict(FrameResult(f, "ok", path, device="an earlier try of this run")),
                            worker=address))
        else:
            todo.append(f)
    if todo:
        where = ""
        if worker is not None:
            where = f"worker {worker.name}: "
            job = spread_devices(job, worker.name, _host_gpus())
        first = job.frame_numbers()[0]  # the chunk holding the shot's first frame writes the contact sheet
        sheet = job.contact_sheet if todo[0] == first else None
        sub = dataclasses.replace(job, frames=todo, keep_going=True, contact_sheet=sheet)
        report = BatchRunner(sub, on_result=lambda r: frame_done(r.frame)).run()
        for r in report.results:
            d = dataclasses.asdict(dataclasses.replace(r, exc=None, device=where + r.device if r.device else ""))
            d["exit_code"] = r.exit_code if r.status == "failed" else 0
            d["worker"] = address
            if report.sheet_error and r.frame == first:  # the contact sheet's failure travels with its frame
                d["sheet_error"] = report.sheet_error
            out.append(d)
    return out


# ---------------------------------------------------------------------------------------------------
# the client
# ---------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class ClusterReport(Report):
    chunks: int = 0
    chunk_size: int = 0
    workers: int = 0
    retried: int = 0  # frames resubmitted after a failure


class _RunFailure(ClfxError):
    """A frame's failure as reported by a worker (the exception itself stayed there), with its exit code."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _result(d: dict) -> FrameResult:
    fields = {f.name for f in dataclasses.fields(FrameResult)}
    r = FrameResult(**{k: v for k, v in d.items() if k in fields and k != "exc"})
    if r.status == "failed":
        r.exc = _RunFailure(r.error, int(d.get("exit_code") or EXIT_FAILED))
    return r


def local_workers(spec: str) -> int:
    """``local:N`` (``--cluster``) -> N worker processes."""
    kind, _, n = str(spec).partition(":")
    if kind != "local" or not n.isdigit() or not 1 <= int(n) <= 256:
        raise SettingsError(f"--cluster must be local:N with N worker processes (1-256); got {spec!r}")
    return int(n)


def check_options(options: ClusterOptions) -> None:
    """Usage errors of the [cluster] options before any work: --scheduler and --cluster together, a bad
    local:N, Dask missing (one line naming the extra)."""
    if options.scheduler and options.cluster:
        raise SettingsError("give --scheduler or --cluster local:N, not both")
    if options.cluster:
        local_workers(options.cluster)
    if options.scheduler or options.cluster:
        distributed_module()


def run_job(job: Job, options: ClusterOptions, on_result: Callable[[FrameResult], None] | None = None) -> Report:
    """Run ``job`` where ``options`` say: on a Dask scheduler's workers, on a local cluster, or (neither) here
    with :class:`~clfx.batch.BatchRunner`."""
    if not (options.scheduler or options.cluster):
        device_module()  # a clear error (exit 4) before any work when OpenCL is missing
        return BatchRunner(job, on_result).run()
    if job.shot_frames is None and job.frames is not None:  # each chunk is a part of this shot (temporal history)
        job = dataclasses.replace(job, shot_frames=list(job.frames))
    client, local = open_client(options.scheduler, local_workers(options.cluster) if options.cluster else None)
    try:
        report = run_on_cluster(job, client, chunk_size=options.chunk_size, retries=options.retries,
                                fail_fast=options.fail_fast, on_result=on_result,
                                chunk_timeout=options.chunk_timeout or DEFAULT_CHUNK_TIMEOUT)
    finally:
        client.close()
        if local is not None:
            local.close()
            prepare_output_folders(job)  # a killed local worker's temporaries (this host's, dead pids)
    log.info("cluster: %d workers, %d chunks of %d frames, %d frames retried", report.workers, report.chunks,
             report.chunk_size, report.retried)
    return report


def run_on_cluster(job: Job, client, chunk_size: int | None = None, retries: int = 2, fail_fast: bool = False,
                   on_result: Callable[[FrameResult], None] | None = None,
                   chunk_timeout: float = DEFAULT_CHUNK_TIMEOUT) -> ClusterReport:
    """Process ``job``'s frames on ``client``'s cluster; ``on_result`` is called as each frame's result arrives.
    Every frame gets exactly one result (written, failed or skipped), except those a ``fail_fast`` stop leaves
    unstarted."""
    if not chunk_timeout or chunk_timeout <= 0:
        raise UsageError(f"the chunk timeout must be a positive number of seconds; got {chunk_timeout!r}")
    return _ClusterRun(job, client, chunk_size, retries, fail_fast, on_result or (lambda r: None),
                       float(chunk_timeout)).run()


class _ClusterRun:
    """One shot on a cluster: submission, results, lost chunks and hung workers (see the module docstring)."""

    def __init__(self, job: Job, client, chunk_size, retries: int, fail_fast: bool, on_result, chunk_timeout: float):
        self.distributed = distributed_module()
        self.client, self.retries, self.fail_fast, self.on_result = client, retries, fail_fast, on_result
        self.chunk_timeout = chunk_timeout
        t0 = time.perf_counter()
        self.frames = job.frame_numbers()
        workers = client.scheduler_info().get("workers", {})
        self.n_workers = len(workers)
        self.size = chunk_size or default_chunk_size(len(self.frames), max(1, len(workers)))
        self.chunks = chunk_frames(self.frames, self.size)
        # every worker advertising a GPU resource: a chunk takes one, so a GPU runs one chunk at a time
        gpu = bool(workers) and all(w.get("resources", {}).get("GPU") for w in workers.values())
        self.resources = {"GPU": 1} if gpu else None
        self.run_id = uuid.uuid4().hex
        self.job = dataclasses.replace(job, metadata=dict(job.metadata, **{"clfx:run": self.run_id}))
        self.job_future = client.scatter(self.job, broadcast=True, hash=False)  # the settings and environment go once
        self.setup = time.perf_counter() - t0
        self.pending: dict = {}  # future -> its frames
        self.waiting: list[list[int]] = []  # chunks to submit once the job is on the cluster again
        self.tries = {f: 0 for f in self.frames}
        self.final: dict[int, FrameResult] = {}
        self.retried = 0
        self.stop = False
        self.sheet_error: str | None = None  # the contact sheet's failure, from the worker that wrote it
        self.hung: set[str] = set()  # workers dropped from this run for making no progress
        self.progress: dict[str, float] = {}  # worker -> when it last started a chunk or finished a frame
        self.busy_since: dict[str, float] = {}  # worker -> since when it holds chunks of this run
        self.no_worker_since: float | None = None
        self.last_news = time.monotonic()  # when a chunk's results last came back (or the run started)

    # -- submission ---------------------------------------------------------------------------------
    def job_on_cluster(self) -> bool:
        return self.job_future is not None and self.job_future.status == "finished"

    def healthy_workers(self) -> list[str]:
        return [w for w in self.client.scheduler_info().get("workers", {}) if w not in self.hung]

    def submit(self, chunk: list[int]) -> None:
        if not self.job_on_cluster():  # the scattered job was lost with its workers, or is on a hung one
            self.waiting.append(chunk)
            return
        kw = {}
        if self.hung:
            healthy = self.healthy_workers()
            kw = {"workers": healthy, "allow_other_workers": False} if healthy else {}
        fut = self.client.submit(process_chunk, self.job_future, chunk, pure=False, resources=self.resources, **kw)
        self.pending[fut] = chunk

    def rescatter(self) -> None:
        """Put the job on the cluster again after it was lost (or may sit only on a hung worker: Dask keeps one
        replica of scattered data), then submit the chunks that waited for it."""
        if self.waiting and not self.job_on_cluster():
            healthy = self.healthy_workers()
            if not healthy:
                return  # no worker yet: try again at the next look
            try:
                self.job_future = self.client.scatter(self.job, workers=healthy, broadcast=True, hash=False,
                                                      timeout=5)
            except Exception as exc:  # noqa: BLE001 - workers still starting: try again at the next look
                log.debug("could not scatter the job again yet: %s", exc)
                return
            log.info("this run's job data was sent to the cluster again")
        chunks, self.waiting = self.waiting, []
        for c in chunks:
            self.submit(c)

    # -- results ------------------------------------------------------------------------------------
    def finish(self, r: FrameResult) -> None:
        if r.frame in self.final:
            return  # a late duplicate (a chunk that finished as it was being resubmitted)
        self.final[r.frame] = r
        self.on_result(r)
        if r.status == "failed" and self.fail_fast:
            self.stop = True

    def give_up(self, f: int, why: str, exit_code: int = EXIT_FAILED) -> None:
        """Frame ``f`` has no try left: failed with ``why``, unless a try of this run finished it on disk after
        all (a worker that wrote the frame and then stopped before its results came back)."""
        path = frame_output(self.job, f)
        if os.path.lexists(path) and _done_by_this_run(path, self.run_id):
            self.finish(FrameResult(f, "ok", path, device="a try of this run whose results were lost"))
            return
        self.finish(FrameResult(f, "failed", path).fail(_RunFailure(why, exit_code)))

    def retry_or_fail(self, frames: list[int], why: str, exit_code: int = EXIT_FAILED) -> None:
        """A chunk lost as a whole (cancelled, lost data, dead or hung workers): each frame counts a try; those
        with tries left go again as one chunk, the others fail with ``why``."""
        again = []
        for f in frames:
            if f in self.final:
                continue
            self.tries[f] += 1
            if self.tries[f] <= self.retries and not self.stop:
                again.append(f)
            else:
                self.give_up(f, why, exit_code)
        if again:
            self.retried += len(again)
            log.warning("%s; trying %s again", why, "it" if len(again) == 1 else "them")
            self.submit(again)

    def collect(self, fut) -> None:
        chunk = self.pending.pop(fut)
        self.last_news = time.monotonic()
        span = frame_span(chunk)
        if fut.status == "cancelled":
            self.retry_or_fail(chunk, f"the cluster lost the chunk of frames {span} (cancelled)")
            return
        fetch = min(self.chunk_timeout, _FETCH_TIMEOUT)
        try:
            # the rows sit on the worker that ran the chunk: one stopped since has them for ever
            rows = fut.result(timeout=fetch)
        except (TimeoutError, asyncio.TimeoutError):
            try:
                holders = set(self.client.who_has([fut]).get(fut.key, ()))
            except Exception:  # noqa: BLE001 - only a hint for where the chunk goes next
                holders = set()
            self.drop_workers(holders)
            self.retry_or_fail(chunk, f"the results of frames {span} could not be fetched from their worker in "
                                      f"{fetch:.0f} s")
            return
        except self.distributed.KilledWorker as exc:
            self.retry_or_fail(chunk, f"the workers running frames {span} died on every try ({one_line(exc)})")
            return
        except Exception as exc:  # noqa: BLE001 - a chunk's failure (lost data, a worker error) is its frames'
            self.retry_or_fail(chunk, f"the chunk of frames {span} failed: {one_line(f'{type(exc).__name__}: {exc}')}")
            return
        for d in rows:
            if d.get("worker"):
                self.progress[d["worker"]] = time.monotonic()
            if d.get("sheet_error"):
                self.sheet_error = d["sheet_error"]
                log.error("contact sheet %s not written: %s", shown(self.job.contact_sheet), self.sheet_error)
            r = _result(d)
            if r.frame in self.final:
                continue
            self.tries[r.frame] += 1
            missing = "(missing input)" in r.error
            if r.status == "failed" and not missing and self.tries[r.frame] <= self.retries and not self.stop:
                self.retried += 1
                log.warning("frame %d failed (%s); trying it again (%d of %d)", r.frame, r.error, self.tries[r.frame],
                            self.retries)
                self.submit([r.frame])
                continue
            if r.status == "failed" and not missing:
                self.give_up(r.frame, r.error, r.exit_code)
                continue
            self.finish(r)

    # -- hung and missing workers -------------------------------------------------------------------
    def drop_workers(self, workers: set[str]) -> None:
        """No more chunks of this run go to ``workers`` (hung); the job data may have its only copy there, so
        :meth:`rescatter` sends it again."""
        if workers - self.hung:
            self.hung |= workers
            self.job_future = None

    def check_workers(self) -> None:
        now = time.monotonic()
        ours = {f.key: f for f in self.pending}
        held: dict[str, list] = {}
        for addr, keys in self.client.processing().items():
            mine = [ours[k] for k in keys if k in ours]
            if mine:
                held[addr] = mine
        for addr in list(self.busy_since):
            if addr not in held:
                del self.busy_since[addr]
        for addr, futs in held.items():
            if addr in self.hung:  # a chunk the scheduler queued on a worker this run dropped: take it back
                for fut in futs:
                    chunk = self.pending.pop(fut, None)
                    if chunk is not None:
                        fut.cancel()
                        log.info("frames %s were queued on the dropped worker %s; sent to the others", frame_span(chunk),
                                 addr)
                        self.submit(chunk)
                continue
            since = max(self.busy_since.setdefault(addr, now), self.progress.get(addr, 0.0))
            if now - since <= self.chunk_timeout:
                continue
            self.drop_workers({addr})
            log.warning("worker %s finished no frame in %.0f s (--chunk-timeout); its chunks go to other workers",
                        addr, self.chunk_timeout)
            for fut in futs:
                chunk = self.pending.pop(fut, None)
                if chunk is not None:
                    fut.cancel()
                    self.retry_or_fail(chunk, f"frames {frame_span(chunk)} timed out: worker {addr} finished no frame "
                                              f"in {self.chunk_timeout:.0f} s (--chunk-timeout)")
        self.check_stalled(now, {f.key for futs in held.values() for f in futs})
        self.check_deadline(now)
        if self.healthy_workers() or not (self.pending or self.waiting):
            self.no_worker_since = None
            return
        self.no_worker_since = self.no_worker_since or now
        if now - self.no_worker_since > self.chunk_timeout:
            self.fail_the_rest(f"no usable Dask worker for {self.chunk_timeout:.0f} s (--chunk-timeout)"
                               + (f"; {len(self.hung)} dropped as hung" if self.hung else ""))

    def fail_the_rest(self, why: str) -> None:
        """Every frame without a result fails with ``why``: the pending chunks are cancelled."""
        lost = [f for c in list(self.pending.values()) + self.waiting for f in c]
        self.client.cancel(list(self.pending))
        self.pending.clear()
        self.waiting.clear()
        for f in lost:
            if f not in self.final:
                self.give_up(f, why)

    def check_deadline(self, now: float) -> None:
        """The run-level deadline: frames left, and no sign of life from a healthy worker (a frame, a chunk's
        start, a heartbeat) nor a result for DEADLINE_FACTOR x --chunk-timeout: whatever holds them (a scheduler
        that cannot place them, workers that all stopped) will not give them back; they fail."""
        if not (self.pending or self.waiting):
            return
        alive = [t for w, t in self.progress.items() if w not in self.hung]
        last = max([self.last_news, *alive])
        limit = DEADLINE_FACTOR * self.chunk_timeout
        if now - last > limit:
            self.fail_the_rest(f"no worker of the cluster showed progress in {limit:.0f} s ({DEADLINE_FACTOR}x "
                               f"--chunk-timeout)" + (f"; {len(self.hung)} dropped as hung" if self.hung else ""))

    def check_stalled(self, now: float, held: set) -> None:
        """Chunks that no worker is running while nothing has come back for twice --chunk-timeout: the
        scheduler keeps them queued (behind a stopped worker's slot, or waiting for job data that only a
        stopped worker holds) and would for ever. They are taken back and submitted again, after the job is
        sent to the healthy workers anew."""
        idle = [f for f in self.pending if f.key not in held]
        last = max([self.last_news, *self.progress.values()])
        if not idle or now - last <= 2 * self.chunk_timeout or not self.healthy_workers():
            return
        self.last_news = now
        self.job_future = None  # its only copy may be on a stopped worker: rescatter() sends it again
        for fut in idle:
            chunk = self.pending.pop(fut)
            fut.cancel()
            self.retry_or_fail(chunk, f"frames {frame_span(chunk)} did not start in {2 * self.chunk_timeout:.0f} s "
                                      f"(queued behind a worker that stopped answering)")

    # -- the run ------------------------------------------------------------------------------------
    def wait(self) -> set:
        """The pending futures that are done (finished, failed or cancelled), waiting up to _POLL seconds."""
        done = {f for f in self.pending if f.done()}
        if done or not self.pending:
            return done
        try:
            self.distributed.wait(list(self.pending), timeout=_POLL, return_when="FIRST_COMPLETED")
        except (TimeoutError, asyncio.TimeoutError):  # one class from Python 3.11 on
            pass
        except Exception as exc:  # noqa: BLE001 - FuturesCancelledError and the like: collect() reports each
            log.debug("waiting for chunks: %s", one_line(exc))
        return {f for f in self.pending if f.done()}

    def run(self) -> ClusterReport:
        client = self.client
        topic = progress_topic(self.run_id)
        client.subscribe_topic(topic, lambda event: self.progress.__setitem__(event[1]["worker"], time.monotonic()))
        t0 = time.perf_counter()
        try:
            for c in self.chunks:
                self.submit(c)
            while (self.pending or self.waiting) and not self.stop:
                done = self.wait()
                for fut in done:
                    if fut in self.pending:
                        self.collect(fut)
                    if self.stop:
                        break
                if self.stop:  # fail-fast: the other chunks are cancelled, their frames not reported (as a local run)
                    break
                self.rescatter()
                self.check_workers()
        except BaseException:
            client.cancel(list(self.pending))  # Ctrl-C, SIGTERM: the cluster stops working on this shot
            raise
        finally:
            try:
                client.unsubscribe_topic(topic)
            except Exception:  # noqa: BLE001 - a closing client
                pass
        if self.stop:
            client.cancel(list(self.pending))
        else:
            for f in self.frames:  # the guarantee: no frame is absent from the report
                if f not in self.final:
                    self.give_up(f, "no result came back from the cluster")
        order = {f: k for k, f in enumerate(self.frames)}
        results = sorted(self.final.values(), key=lambda r: order[r.frame])
        return ClusterReport(results, time.perf_counter() - t0, self.setup, sheet_error=self.sheet_error,
                             requested=len(self.frames), chunks=len(self.chunks), chunk_size=self.size,
                             workers=self.n_workers, retried=self.retried)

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
* Frames are independent and every noise source hashes (pixel, frame, seed), so the pixels do not depend on
  the worker, the chunk size or the order.

Render farms run one task per chunk with the plain CLI: ``--chunk K/N`` (or ``--frames``), and ``clfx farm``
prints the task list.

Dask is an optional extra (``pip install 'clfx[cluster]'``).
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time
import uuid
from typing import Callable

from clfx.batch import BatchRunner, FrameResult, Job, Report, frame_output
from clfx.errors import EXIT_FAILED, ClfxError, InputError, UsageError, one_line

log = logging.getLogger(__name__)

#: chunk sizes: a chunk opens its device and binds its plan once (programs come from the disk cache), so
#: it should hold several frames; and there should be a few chunks per worker, so that a slow or lost worker
#: does not hold the shot back
MIN_CHUNK, MAX_CHUNK, CHUNKS_PER_WORKER = 4, 50, 4


def distributed_module():
    """``distributed``, or a one-line UsageError that names the extra."""
    try:
        import distributed
    except ImportError:
        raise UsageError("running on a Dask cluster needs Dask: pip install 'clfx[cluster]'") from None
    if logging.getLogger().getEffectiveLevel() > logging.DEBUG:  # Dask's INFO lines only with -vv
        for name in list(logging.root.manager.loggerDict):
            if name == "distributed" or name.startswith("distributed."):
                logging.getLogger(name).setLevel(logging.WARNING)
    return distributed


def default_chunk_size(n_frames: int, n_workers: int) -> int:
    """About CHUNKS_PER_WORKER chunks a worker, each of MIN_CHUNK..MAX_CHUNK frames (fewer for a short shot)."""
    per = math.ceil(n_frames / max(1, n_workers * CHUNKS_PER_WORKER))
    return max(1, min(MAX_CHUNK, max(per, min(MIN_CHUNK, math.ceil(n_frames / max(1, n_workers))))))


def chunk_frames(frames: list[int], size: int) -> list[list[int]]:
    """Consecutive chunks of ``size`` frames (the last may be shorter)."""
    if size < 1:
        raise UsageError(f"the chunk size must be at least 1; got {size}")
    return [frames[i:i + size] for i in range(0, len(frames), size)]


def parse_chunk(spec: str) -> tuple[int, int]:
    """``"K/N"`` -> (K, N) with 1 <= K <= N."""
    try:
        k, n = (int(v) for v in str(spec).split("/"))
    except ValueError:
        raise UsageError(f"--chunk must look like K/N (e.g. 3/10); got {spec!r}") from None
    if not 1 <= k <= n:
        raise UsageError(f"--chunk {spec}: K must be between 1 and N")
    return k, n


def select_chunk(frames: list[int], k: int, n: int) -> list[int]:
    """The K-th of N near-equal consecutive parts of ``frames`` (1-based), as a farm task runs it."""
    if n > len(frames):
        raise UsageError(f"--chunk {k}/{n}: only {len(frames)} frames to split into {n} chunks")
    lo, hi = (len(frames) * (k - 1)) // n, (len(frames) * k) // n
    return frames[lo:hi]


def farm_chunks(frames: list[int], size: int | None = None, count: int | None = None) -> list[list[int]]:
    """The chunks of a farm task list: ``size`` frames each, or ``count`` near-equal parts."""
    if count is not None:
        return [select_chunk(frames, k, count) for k in range(1, count + 1)]
    return chunk_frames(frames, size or 10)


# ---------------------------------------------------------------------------------------------------
# on a worker
# ---------------------------------------------------------------------------------------------------
def _done_by_this_run(path: str, run_id: str) -> bool:
    """An earlier try of this run wrote the output (its header says so), and it is complete (read in full only
    then)."""
    from clfx.batch import output_problem
    from clfx.io import header_attributes

    try:
        if header_attributes(path).get("clfx:run") != run_id:
            return False
    except InputError:
        return False
    return output_problem(path) is None


def spread_devices(job: Job, worker_name, gpu_selectors: list[str]) -> Job:
    """A LocalCluster worker (named 0, 1, 2...) on a host with several GPUs takes GPU ``name mod count``, so
    that ``--cluster local:N`` uses every GPU; a job that names its devices, or ``$CLFX_DEVICE``, wins."""
    import os

    if job.devices != (None,) or os.environ.get("CLFX_DEVICE") or not isinstance(worker_name, int):
        return job
    if len(gpu_selectors) < 2:
        return job
    return dataclasses.replace(job, devices=(gpu_selectors[worker_name % len(gpu_selectors)],))


def _host_gpus() -> list[str]:
    try:
        from clfx.device.runtime import _devices

        return [info.selector for info, _dev in _devices() if info.type == "gpu"]
    except Exception:  # noqa: BLE001 - no OpenCL here: the chunk reports that itself
        return []


def process_chunk(job: Job, frames: list[int]) -> list[dict]:
    """Run on a worker: ``frames`` of ``job`` through BatchRunner, as a local run would; the results as dicts."""
    import os

    run_id = job.metadata.get("clfx:run", "")
    todo, out = [], []
    for f in frames:
        path = frame_output(job, f)
        if run_id and os.path.lexists(path) and _done_by_this_run(path, run_id):
            out.append(dataclasses.asdict(FrameResult(f, "ok", path, device="an earlier try of this run")))
        else:
            todo.append(f)
    if todo:
        try:
            from distributed import get_worker

            name = get_worker().name
            where = f"worker {name}: "
            job = spread_devices(job, name, _host_gpus())
        except (ImportError, ValueError):
            where = ""
        first = job.frame_numbers()[0]  # the chunk holding the shot's first frame writes the contact sheet
        sheet = job.contact_sheet if todo[0] == first else None
        sub = dataclasses.replace(job, frames=todo, keep_going=True, contact_sheet=sheet)
        for r in BatchRunner(sub).run().results:
            d = dataclasses.asdict(dataclasses.replace(r, exc=None, device=where + r.device if r.device else ""))
            d["exit_code"] = r.exit_code if r.status == "failed" else 0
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


def open_client(scheduler: str | None = None, local_workers: int | None = None, timeout: float = 30.0):
    """(client, cluster): a Client of ``scheduler``, or of a new LocalCluster of ``local_workers`` processes on
    127.0.0.1 (closed with the client)."""
    distributed = distributed_module()
    if local_workers is not None:
        # loopback only, free ports (the dashboard too, not a fixed 8787), quiet workers
        cluster = distributed.LocalCluster(n_workers=local_workers, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address="127.0.0.1:0", scheduler_port=0,
                                           silence_logs=logging.WARNING)
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(scheduler, timeout=timeout), None
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {one_line(exc)}") from None


def run_on_cluster(job: Job, client, chunk_size: int | None = None, retries: int = 2, fail_fast: bool = False,
                   on_result: Callable[[FrameResult], None] | None = None) -> ClusterReport:
    """Process ``job``'s frames on ``client``'s cluster; ``on_result`` is called as each frame's result arrives."""
    distributed = distributed_module()
    on_result = on_result or (lambda r: None)
    t0 = time.perf_counter()
    frames = job.frame_numbers()
    workers = client.scheduler_info().get("workers", {})
    size = chunk_size or default_chunk_size(len(frames), max(1, len(workers)))
    chunks = chunk_frames(frames, size)
    # every worker advertising a GPU resource: a chunk takes one, so a GPU runs one chunk at a time
    gpu = bool(workers) and all(w.get("resources", {}).get("GPU") for w in workers.values())
    resources = {"GPU": 1} if gpu else None
    job = dataclasses.replace(job, metadata=dict(job.metadata, **{"clfx:run": uuid.uuid4().hex}))
    job_future = client.scatter(job, broadcast=True, hash=False)  # the settings and environment map go once
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    pending: dict = {}

    def submit(chunk: list[int]) -> None:
        fut = client.submit(process_chunk, job_future, chunk, pure=False, resources=resources)
        pending[fut] = chunk
        queue.add(fut)

    queue = distributed.as_completed()
    for c in chunks:
        submit(c)
    tries = {f: 0 for f in frames}
    results: list[FrameResult] = []
    retried = 0
    stop = False
    try:
        for fut in queue:
            chunk = pending.pop(fut)
            if fut.cancelled():
                continue
            try:
                rows = [_result(d) for d in fut.result()]
            except distributed.KilledWorker as exc:
                msg = f"the workers running frames {chunk[0]}-{chunk[-1]} died on every try ({one_line(exc)})"
                rows = [FrameResult(f, "failed", frame_output(job, f)).fail(_RunFailure(msg, EXIT_FAILED))
                        for f in chunk]
            except Exception as exc:  # noqa: BLE001 - a chunk's failure is its frames' failure
                rows = [FrameResult(f, "failed", frame_output(job, f)).fail(exc) for f in chunk]
            for r in rows:
                tries[r.frame] += 1
                missing = "(missing input)" in r.error
                if r.status == "failed" and not missing and tries[r.frame] <= retries and not stop:
                    retried += 1
                    log.warning("frame %d failed (%s); trying it again (%d of %d)", r.frame, r.error,
                                tries[r.frame], retries)
                    submit([r.frame])
                    continue
                results.append(r)
                on_result(r)
                if r.status == "failed" and fail_fast:
                    stop = True
            if stop:  # fail-fast: the other chunks are cancelled, their frames not reported (as a local run)
                client.cancel(list(pending))
                break
    except BaseException:
        client.cancel(list(pending))  # Ctrl-C, SIGTERM: the cluster stops working on this shot
        raise
    order = {f: k for k, f in enumerate(frames)}
    results.sort(key=lambda r: order[r.frame])
    return ClusterReport(results, time.perf_counter() - t0, setup, chunks=len(chunks), chunk_size=size,
                         workers=len(workers), retried=retried)

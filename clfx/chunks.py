"""Frames in chunks: a frame list cut into near-equal parts (``--chunk K/N``), a cluster's chunk size, the task
list a render farm runs (``clfx farm``), and how a chunk's frames are named in messages. No Dask, no device: the
command line, the batch runner and the cluster share it."""
from __future__ import annotations

import math
import shlex

from clfx.errors import SettingsError, UsageError
from clfx.sequence import frame_set_text, parse_frames

#: chunk sizes: a chunk opens its device and binds its plan once (programs come from the disk cache), so
#: it should hold several frames; and there should be a few chunks per worker, so that a slow or lost worker
#: does not hold the shot back
MIN_CHUNK, MAX_CHUNK, CHUNKS_PER_WORKER = 4, 50, 4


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
        if count > len(frames):  # in the words of the flag the user typed (select_chunk speaks of --chunk)
            raise UsageError(f"--tasks {count}: only {len(frames)} frames to split into {count} tasks; give "
                             f"--tasks {len(frames)} or fewer, or --chunk-size")
        return [select_chunk(frames, k, count) for k in range(1, count + 1)]
    return chunk_frames(frames, size or 10)


def frames_of_chunk(frames: list[int] | None, spec: str) -> list[int]:
    """The frames of ``--chunk K/N`` in ``frames`` (the K-th of N near-equal parts)."""
    if frames is None:
        raise SettingsError("--chunk K/N splits a frame range: give --frames too")
    return select_chunk(frames, *parse_chunk(spec))


def farm_tasks(process_args: list[str], frames_spec: str, chunk_size: int | None = None,
               tasks: int | None = None) -> dict:
    """A farm's task list for ``clfx process PROCESS_ARGS`` over ``frames_spec``: one task per chunk, each with
    its frame range and the exact command (the arguments without their --frames, then the task's)."""
    base: list[str] = []
    skip = False
    for a in process_args:
        if skip:
            skip = False
        elif a == "--frames":
            skip = True
        elif not a.startswith("--frames="):
            base.append(a)
    frames = parse_frames(frames_spec)
    out = []
    for k, chunk in enumerate(farm_chunks(frames, chunk_size, tasks), 1):
        spec = frame_set_text(chunk)
        cmd = ["clfx", "process", *base, "--frames", spec]
        out.append({"task": k, "frames": spec, "first": chunk[0], "last": chunk[-1], "count": len(chunk),
                    "command": cmd, "shell": shlex.join(cmd)})
    return {"frames": len(frames), "tasks": out}


def frame_span(frames: list[int]) -> str:
    return f"{frames[0]}-{frames[-1]}" if len(frames) > 1 else str(frames[0])

"""Reaching Dask: the ``distributed`` module (or a one-line error naming the extra), a client of a scheduler or
of a local cluster on loopback, and a quick probe of a scheduler address before a run relies on it."""
from __future__ import annotations

import logging
import socket
from urllib.parse import urlsplit

from clfx.errors import InputError, UsageError, one_line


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
    probe_scheduler(scheduler)
    try:
        return distributed.Client(scheduler, timeout=timeout), None
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {one_line(exc)}") from None


def probe_scheduler(scheduler: str | None, timeout: float = 3.0) -> None:
    """A TCP (or TLS) scheduler address that refuses the connection, does not resolve or does not answer within
    ``timeout`` seconds is an InputError at once, not after Dask's own 30 s of retries. Other address kinds
    (``inproc://``, ``ucx://``, a scheduler file) are left to Dask."""
    if not scheduler:
        return
    text = str(scheduler) if "://" in str(scheduler) else f"tcp://{scheduler}"
    parts = urlsplit(text)
    if parts.scheme not in ("tcp", "tls") or not parts.hostname:
        return
    try:
        port = parts.port or 8786
    except ValueError:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: the port is not a number") from None
    try:
        socket.create_connection((parts.hostname, port), timeout=timeout).close()
    except OSError as exc:
        why = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or one_line(exc))
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {why} (is it running, and is "
                         f"{parts.hostname}:{port} its address?)") from None

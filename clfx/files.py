"""File hygiene: what clfx reads must be a regular file, what it writes must never be one of its inputs, and
its temporaries never outlive it.

* :func:`check_input_file` - a clear :class:`InputError` for a missing path, a directory, a FIFO, a device
  (``/dev/zero``) or a socket, before anything opens it (a FIFO would block ``open`` for ever).
* :func:`check_not_inputs` - an output that is one of the inputs (the same file after
  resolving links, or the same inode through a hard link) is refused before anything is read.
* Temporaries: every file is written as ``.<stem>.clfx-tmp-<pid>-<n>-<host><ext>`` beside its final name and
  renamed when complete. :func:`temporary_path` names one and registers it, :func:`release_temporary`
  forgets it after the rename, :func:`remove_live_temporaries` deletes the ones still registered (on SIGINT
  or SIGTERM), and :func:`remove_stale_temporaries` deletes those of processes that no longer run (left by a
  SIGKILL or a power cut) on this host from a folder before a run writes there.
"""
from __future__ import annotations

import itertools
import logging
import os
import re
import socket
import stat
import threading
from pathlib import Path

from clfx.errors import InputError, UsageError

log = logging.getLogger(__name__)

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def check_input_file(path: str | Path, what: str = "input") -> None:
    """Raise InputError unless ``path`` is an existing regular file (links are followed)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except NotADirectoryError:
        raise InputError(f"{path}: no such file (a parent is not a directory)") from None
    except PermissionError:
        raise InputError(f"{path}: permission denied") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
        raise InputError(f"{path}: is {kind}, not a file; the {what} must be a regular file")


def _identities(path: str | Path) -> tuple[tuple, ...]:
    """What makes two paths the same file: the resolved path, and (device, inode) when it exists (hard links)."""
    keys: tuple[tuple, ...] = (("path", os.path.realpath(path)),)
    try:
        st = os.stat(path)
    except OSError:
        return keys
    return keys + (("inode", st.st_dev, st.st_ino),)


def check_not_inputs(outputs: list[tuple[str, str]], inputs: list[tuple[str, str]]) -> None:
    """UsageError when an output (``(label, path)``) is one of the inputs, or two outputs are one file."""
    seen_in: dict[tuple, tuple[str, str]] = {}
    for label, p in inputs:
        for key in _identities(p):
            seen_in.setdefault(key, (label, p))
    seen_out: dict[tuple, tuple[str, str]] = {}
    for label, p in outputs:
        keys = _identities(p)
        for key in keys:
            if key in seen_in:
                src_label, src = seen_in[key]
                raise UsageError(f"the {label} {p} is the {src_label} {src}: clfx never writes over its input; "
                                 f"choose another output name")
            if key in seen_out:
                other_label, other = seen_out[key]
                raise UsageError(f"the {label} {p} and the {other_label} {other} are the same file")
        for key in keys:
            seen_out[key] = (label, p)


# ---------------------------------------------------------------------------------------------------
# temporaries
# ---------------------------------------------------------------------------------------------------
#: this host, in temporary names: on a folder shared by several hosts (a render farm's NFS), only the temporaries
#: of this host's dead processes are stale; another host's pid means nothing here
_HOST = re.sub(r"[^A-Za-z0-9]", "", socket.gethostname().split(".")[0])[:32] or "host"
_TMP_RE = re.compile(r"^\..+\.clfx-tmp-(\d+)(?:-\d+)?(?:-([A-Za-z0-9]+))?(\.[^.]*)?$")
_live: set[Path] = set()
_lock = threading.Lock()
_counter = itertools.count()


def temporary_path(path: str | Path) -> Path:
    """A registered temporary name for ``path`` in its folder (unique per process and call)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.clfx-tmp-{os.getpid()}-{next(_counter)}-{_HOST}{path.suffix}")
    with _lock:
        _live.add(tmp)
    return tmp


def release_temporary(tmp: Path) -> None:
    with _lock:
        _live.discard(tmp)


def remove_live_temporaries() -> int:
    """Delete every temporary this process still has open (an interrupted write); returns how many."""
    with _lock:
        paths = list(_live)
        _live.clear()
    removed = 0
    for p in paths:
        try:
            p.unlink()
            removed += 1
        except FileNotFoundError:
            pass
        except OSError as exc:
            log.warning("could not remove the temporary %s: %s", p, exc)
    return removed


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's live process
    return True


def remove_stale_temporaries(folder: str | Path) -> int:
    """Delete clfx temporaries in ``folder`` whose writing process no longer runs; returns how many."""
    folder = Path(folder) if str(folder) else Path(".")
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    removed = 0
    for e in entries:
        m = _TMP_RE.match(e.name)
        if not m or not e.is_file(follow_symlinks=False) or _pid_alive(int(m.group(1))):
            continue
        if m.group(2) is not None and m.group(2) != _HOST:
            continue  # another host's: its process may well be running
        try:
            os.unlink(e.path)
            removed += 1
        except OSError as exc:
            log.warning("could not remove the stale temporary %s: %s", e.path, exc)
    if removed:
        log.info("removed %d stale temporar%s of stopped clfx runs from %s", removed, "y" if removed == 1 else "ies",
                 folder)
    return removed

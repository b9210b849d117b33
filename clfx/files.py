"""File hygiene: what clfx reads must be a regular file, what it writes must never be one of its inputs, and
its temporaries never outlive it.

* :func:`check_input_file` - a clear :class:`InputError` for a missing path, a directory, a FIFO, a device
  (``/dev/zero``) or a socket, before anything opens it (a FIFO would block ``open`` for ever).
* :func:`check_not_inputs` - an output that is one of the inputs (the same file after
  resolving links, or the same inode through a hard link) is refused before anything is read.
* Temporaries: every file is written as ``.<stem>.clfx-tmp-<pid>-<n>-<host><ext>`` beside its final name and
  renamed when complete. ``<host>`` is a hash of the full host name (16 hex digits), so two farm hosts whose
  names share a long prefix never share a tag; ``<stem>`` is shortened (on a character boundary) where the
  whole name would pass the file system's name limit. :func:`temporary_path` names one and registers it,
  :func:`publish` makes it durable and renames it (file synced, renamed, folder synced),
  :func:`release_temporary` forgets it, :func:`remove_live_temporaries` deletes the ones still registered (on
  SIGINT or SIGTERM), and :func:`remove_stale_temporaries` deletes those of processes that no longer run (left
  by a SIGKILL or a power cut) on this host from a folder before a run writes there.
* :func:`check_name_length` refuses, before any work, an output name the file system cannot hold.
"""
from __future__ import annotations

import errno
import hashlib
import itertools
import logging
import os
import re
import socket
import stat
import threading
from pathlib import Path
from typing import Callable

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
#: of this host's dead processes are stale; another host's pid means nothing here. A hash of the whole name:
#: farm hosts are often named alike up to a long common prefix (gke-render-farm-default-pool-8c2f1a9d-wxyz)
_HOST = hashlib.sha256(socket.gethostname().encode("utf-8", "surrogateescape")).hexdigest()[:16]
_TMP_RE = re.compile(r"^\..+\.clfx-tmp-(\d+)(?:-\d+)?(?:-([A-Za-z0-9]+))?(\.[^.]*)?$")
_live: set[Path] = set()
_lock = threading.Lock()
_counter = itertools.count()
#: the longest file name when the folder's own limit cannot be asked (255 bytes on every common file system)
NAME_MAX = 255


def name_max(folder: str | Path) -> int:
    """The longest file name (bytes) the file system of ``folder`` (or its nearest existing ancestor) holds."""
    folder = Path(folder)
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return NAME_MAX


def check_name_length(path: str | Path) -> None:
    """InputError when the file name of ``path`` is longer than its file system allows."""
    path = Path(path)
    n, limit = len(os.fsencode(path.name)), name_max(path.parent)
    if n > limit:
        raise InputError(f"{path}: the file name is {n} bytes long; the file system allows at most {limit}")


def temporary_path(path: str | Path) -> Path:
    """A registered temporary name for ``path`` in its folder (unique per process and call), within the file
    system's name limit: a long stem is shortened, never the parts that identify the temporary."""
    path = Path(path)
    tail = f".clfx-tmp-{os.getpid()}-{next(_counter)}-{_HOST}{path.suffix}"
    room = name_max(path.parent) - 1 - len(os.fsencode(tail))
    stem = os.fsencode(path.stem)[:max(room, 1)].decode("utf-8", "ignore") or "x"
    tmp = path.with_name(f".{stem}{tail}")
    with _lock:
        _live.add(tmp)
    return tmp


def publish(tmp: Path, path: str | Path) -> None:
    """Make the complete temporary ``tmp`` the file ``path``: its data synced to the disk, the rename, then the
    folder synced so that the rename itself survives a power cut. OSError (a full disk, a failed sync) is
    raised as it is; the caller removes ``tmp``."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    try:
        dfd = os.open(Path(path).parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return  # a folder that cannot be opened for reading (some network file systems): the rename is done
    try:
        os.fsync(dfd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):  # folders that cannot be synced
            raise
    finally:
        os.close(dfd)


_FOLDER_LOCK = threading.Lock()


def ensure_folder(folder: str | Path) -> None:
    """Create ``folder`` (and its parents) if it is not there, saying so once: called by the first write into it,
    so a run that fails before writing leaves no new folders behind."""
    folder = Path(folder)
    if folder.is_dir():
        return
    with _FOLDER_LOCK:  # frames are written from several threads: one of them creates it and says so
        if folder.is_dir():
            return
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the output folder {folder}: {exc.strerror or exc}") from None
        log.info("created the output folder %s", folder)


def write_through_temporary(path: str | Path, write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` fills a registered temporary beside ``path``; then :func:`publish`. Either the whole new file
    is there, or the old one is untouched and the temporary gone. An OSError (a full disk, a failed sync) becomes
    an InputError naming ``path`` (exit 1). A missing output folder is created first (:func:`ensure_folder`)."""
    path = Path(path)
    ensure_folder(path.parent)
    tmp = temporary_path(path)
    try:
        try:
            write(tmp)
            publish(tmp, path)
        except OSError as exc:
            raise InputError(f"{path}: write failed: {exc.strerror or exc}") from None
    finally:
        remove_temporary(tmp)
    return path


def write_file_atomically(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through :func:`write_through_temporary`."""
    return write_through_temporary(path, lambda tmp: tmp.write_bytes(data.encode("utf-8") if isinstance(data, str)
                                                                      else data))


def remove_temporary(tmp: Path) -> None:
    """Delete ``tmp`` if it is still there (a failed write) and forget it."""
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass
    except OSError as exc:
        log.warning("could not remove the temporary %s: %s", tmp, exc)
    release_temporary(tmp)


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

"""File hygiene: what clfx reads must be a regular file, what it writes must never be one of its inputs, and
its temporaries never outlive it.

* :func:`check_input_file` - a clear :class:`InputError` for a missing path, a directory, a FIFO, a device
  (``/dev/zero``) or a socket, before anything opens it (a FIFO would block ``open`` for ever).
* :func:`check_not_inputs` - an output that is one of the inputs (the same file after
  resolving links, or the same inode through a hard link) is refused before anything is read.
* Temporaries: every file is written into a new file ``.<stem>.clfx-tmp-<host>-<nonce><mac><ext>`` beside its
  final name and renamed when complete (:func:`write_through_temporary`). The temporary is created with
  ``O_CREAT|O_EXCL|O_NOFOLLOW`` under a random nonce, written through its own descriptor (``/proc/self/fd/N``),
  checked to still be that file before the rename, and ``flock``-ed while its writer lives. ``<host>`` is a hash
  of the full host name; ``<mac>`` is a MAC of the name's parts under a per-user secret, the marker that makes
  it ours. :func:`remove_live_temporaries` deletes this process's (on SIGINT or SIGTERM), and
  :func:`remove_stale_temporaries` deletes, before a run writes into a folder, only temporaries that are
  provably dead and ours: this user's, this host's, a verified MAC, unlocked, older than a few seconds.
* :func:`check_name_length` refuses, before any work, an output name the file system cannot hold.
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import hmac
import logging
import os
import re
import secrets
import socket
import stat
import threading
import time
from pathlib import Path
from typing import Callable

from clfx.errors import InputError, UsageError, shown

log = logging.getLogger(__name__)

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _stat_problem(path, st: os.stat_result, what: str) -> str | None:
    if stat.S_ISREG(st.st_mode):
        return None
    kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
    return f"{shown(path)}: is {kind}, not a file; the {what} must be a regular file"


def check_input_file(path: str | Path, what: str = "input") -> None:
    """Raise InputError unless ``path`` is an existing regular file (links are followed)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{shown(path)}: no such file") from None
    except NotADirectoryError:
        raise InputError(f"{shown(path)}: no such file (a parent is not a directory)") from None
    except PermissionError:
        raise InputError(f"{shown(path)}: permission denied") from None
    except OSError as exc:
        raise InputError(f"{shown(path)}: cannot be read: {exc.strerror or exc}") from None
    problem = _stat_problem(path, st, what)
    if problem:
        raise InputError(problem)


#: the largest small file clfx reads whole (a configuration, a camera, a manifest, an analysis, a LUT)
MAX_TEXT_BYTES = 64 << 20


def read_input_file(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES, error=InputError) -> bytes:
    """The bytes of ``path``, read only if it is a regular file of at most ``max_bytes``: opened non-blocking (a
    FIFO never blocks), checked on the open descriptor (no swap between check and read), read up to the cap.
    Anything else is one ``error`` (InputError by default) naming the file and what is wrong, never its
    content."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        try:
            check_input_file(path, what)  # says why: missing, a parent not a folder, permission
        except InputError as why:
            raise error(f"the {what} {why}") from None
        raise error(f"cannot read the {what} {shown(path)}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        problem = _stat_problem(path, st, what)
        if problem:
            raise error(problem)
        if st.st_size > max_bytes:
            raise error(f"{shown(path)}: the {what} is {st.st_size / 2**20:.1f} MiB; at most "
                        f"{max_bytes / 2**20:.0f} MiB is read")
        chunks, total = [], 0
        while total <= max_bytes:
            block = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not block:
                break
            chunks.append(block)
            total += len(block)
        if total > max_bytes:
            raise error(f"{shown(path)}: the {what} is over {max_bytes / 2**20:.0f} MiB; it is not read")
        return b"".join(chunks)
    except OSError as exc:
        raise error(f"cannot read the {what} {shown(path)}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def read_input_text(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES, error=InputError) -> str:
    """:func:`read_input_file` decoded as UTF-8 (the error says at which byte it is not)."""
    data = read_input_file(path, what, max_bytes, error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"the {what} {shown(path)} is not UTF-8 text (byte {exc.start}: {exc.reason})") from None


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
#: this host, in temporary names: on a folder shared by several hosts (a render farm's NFS), a sweep looks only at
#: this host's temporaries. A hash of the whole name: farm hosts are often named alike up to a long common prefix
#: (gke-render-farm-default-pool-8c2f1a9d-wxyz)
_HOST = hashlib.sha256(socket.gethostname().encode("utf-8", "surrogateescape")).hexdigest()[:16]
_TMP_RE = re.compile(r"^\.(?P<stem>.+)\.clfx-tmp-(?P<host>[0-9a-f]{16})-(?P<nonce>[0-9a-f]{16})(?P<mac>[0-9a-f]{16})"
                     r"(?P<ext>\.[^.]*)?$")
#: a temporary younger than this is never swept: it covers the instant between its creation and its lock
STALE_AFTER_S = 10.0
_live: dict[Path, "Temporary"] = {}
_lock = threading.Lock()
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
        raise InputError(f"{shown(path)}: the file name is {n} bytes long; the file system allows at most {limit}")


_KEY: bytes | None = None


def _marker_key() -> bytes:
    """The secret that marks this user's temporaries (``~/.cache/clfx/temporaries.key``, 32 random bytes, mode
    0600, made on first use). A temporary's name carries a MAC of its own parts under it, so the sweep removes
    only names this user's clfx made: a user's own ``.notes.clfx-tmp-1-2.txt`` never verifies. Where the key
    cannot be kept, a key of this process: its temporaries are still marked, and earlier ones are left alone."""
    global _KEY
    if _KEY is not None:
        return _KEY
    folder = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "clfx"
    key_file = folder / "temporaries.key"
    key = b""
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        try:
            fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        except FileExistsError:
            fd = os.open(key_file, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
            try:
                st = os.fstat(fd)
                if stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid() and st.st_size == 32:
                    key = os.read(fd, 32)
            finally:
                os.close(fd)
        else:
            try:
                key = secrets.token_bytes(32)
                os.write(fd, key)
            finally:
                os.close(fd)
    except OSError as exc:
        log.debug("no temporary-marker key file (%s): this process's own key marks its temporaries", exc)
    _KEY = key if len(key) == 32 else secrets.token_bytes(32)
    return _KEY


def _mac(stem: str, host: str, nonce: str, ext: str) -> str:
    msg = "\0".join((stem, host, nonce, ext)).encode("utf-8", "surrogateescape")
    return hmac.new(_marker_key(), msg, hashlib.sha256).hexdigest()[:16]


class Temporary:
    """One file being written beside its final name, created by :func:`create_temporary`: ``path`` (its name in
    the folder), ``fd`` (the file clfx created, held open and ``flock``-ed for the whole write) and ``target``
    (the name a library opens to write into it: ``/proc/self/fd/N`` where the system has it, which reopens that
    very file even if someone swaps the name for a link)."""

    def __init__(self, path: Path, fd: int) -> None:
        self.path, self.fd = path, fd
        proc = f"/proc/self/fd/{fd}"
        self.target = Path(proc) if os.path.exists(proc) else path

    def is_ours(self) -> bool:
        """True while the name in the folder is still the file clfx created (not replaced, not a link)."""
        try:
            a, b = os.lstat(self.path), os.fstat(self.fd)
        except OSError:
            return False
        return stat.S_ISREG(a.st_mode) and (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)

    def close(self) -> None:
        if self.fd >= 0:
            try:
                os.close(self.fd)
            finally:
                self.fd = -1


def create_temporary(path: str | Path) -> Temporary:
    """Create a new empty temporary beside ``path`` (``.<stem>.clfx-tmp-<host>-<nonce><mac><ext>``), within the
    file system's name limit (a long stem is shortened, never the parts that identify the temporary): opened
    with ``O_CREAT|O_EXCL|O_NOFOLLOW``, so a planted file or link of that name is never followed or reused; the
    nonce is random (64 bits), so no name can be planted ahead; it is locked (``flock``) while this process
    lives, which is what tells a sweep, in any PID namespace, that it is not stale."""
    path = Path(path)
    ext = path.suffix
    for _ in range(16):
        nonce = secrets.token_hex(8)
        tail_len = len(f".clfx-tmp-{_HOST}-{nonce}{'0' * 16}{ext}".encode())
        room = name_max(path.parent) - 1 - tail_len
        stem = os.fsencode(path.stem)[:max(room, 1)].decode("utf-8", "ignore") or "x"
        tmp = path.with_name(f".{stem}.clfx-tmp-{_HOST}-{nonce}{_mac(stem, _HOST, nonce, ext)}{ext}")
        try:
            fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # a file system without locks: the name's age and MAC still guard the sweep
            pass
        t = Temporary(tmp, fd)
        with _lock:
            _live[tmp] = t
        return t
    raise InputError(f"{shown(path)}: cannot create a temporary file beside it (every random name was taken)")


def publish(tmp: Temporary, path: str | Path) -> None:
    """Make the complete temporary ``tmp`` the file ``path``: its data synced to the disk, the rename (which
    replaces ``path`` itself, never what a link there points at), then the folder synced so that the rename
    survives a power cut. A temporary whose name no longer is the file clfx created is not published
    (InputError). OSError (a full disk, a failed sync) is raised as it is; the caller removes ``tmp``."""
    os.fsync(tmp.fd)
    if not tmp.is_ours():
        raise InputError(f"{shown(path)}: not written: its temporary {shown(tmp.path.name)} was replaced or removed "
                         f"by another process while it was written")
    os.replace(tmp.path, path)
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
    """``write(target)`` fills a new temporary beside ``path`` (:func:`create_temporary`; ``target`` is the name
    to open it by); then :func:`publish`. Either the whole new file is there, or the old one is untouched and the
    temporary gone. An OSError (a full disk, a failed sync) becomes an InputError naming ``path`` (exit 1). A
    missing output folder is created first (:func:`ensure_folder`)."""
    path = Path(path)
    ensure_folder(path.parent)
    try:
        tmp = create_temporary(path)
    except OSError as exc:
        raise InputError(f"{shown(path)}: write failed: {exc.strerror or exc}") from None
    try:
        try:
            write(tmp.target)
            publish(tmp, path)
        except OSError as exc:
            raise InputError(f"{shown(path)}: write failed: {exc.strerror or exc}") from None
    finally:
        remove_temporary(tmp)
    return path


def write_file_atomically(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through :func:`write_through_temporary`."""
    raw = data.encode("utf-8") if isinstance(data, str) else data

    def write(target: Path) -> None:
        with open(target, "wb") as f:
            f.write(raw)

    return write_through_temporary(path, write)


def remove_temporary(tmp: Temporary) -> None:
    """Delete ``tmp`` if its name is still the file clfx created (a failed write), close it and forget it."""
    try:
        if tmp.is_ours():
            tmp.path.unlink()
    except FileNotFoundError:
        pass
    except OSError as exc:
        log.warning("could not remove the temporary %s: %s", shown(tmp.path), exc)
    finally:
        with _lock:
            _live.pop(tmp.path, None)
        tmp.close()


def remove_live_temporaries() -> int:
    """Delete every temporary this process still has open (an interrupted write); returns how many."""
    with _lock:
        temps = list(_live.values())
    removed = 0
    for t in temps:
        was = t.is_ours()
        remove_temporary(t)
        removed += was
    return removed


def _is_stale(folder: Path, entry: os.DirEntry, now: float) -> bool:
    """True when ``entry`` is provably a dead temporary of this user's clfx on this host: its name verifies (host,
    nonce and MAC under this user's key), it is a regular file of this user with one link, older than
    :data:`STALE_AFTER_S`, and no process holds its lock. Anything else - another host's, another user's, a
    live one in another PID namespace, a user's file that merely looks like one - is not touched."""
    m = _TMP_RE.match(entry.name)
    if not m or m["host"] != _HOST:
        return False
    if not hmac.compare_digest(m["mac"], _mac(m["stem"], m["host"], m["nonce"], m["ext"] or "")):
        return False
    try:
        st = entry.stat(follow_symlinks=False)
    except OSError:
        return False
    if not stat.S_ISREG(st.st_mode) or st.st_uid != os.geteuid() or st.st_nlink != 1 or now - st.st_mtime < STALE_AFTER_S:
        return False
    try:
        fd = os.open(entry.path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        again = os.fstat(fd)
        if (again.st_dev, again.st_ino) != (st.st_dev, st.st_ino):
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # held: its writer is alive (in whatever PID namespace), or locks cannot be asked
        return True
    finally:
        os.close(fd)


def remove_stale_temporaries(folder: str | Path) -> int:
    """Delete the temporaries in ``folder`` that stopped clfx runs of this user on this host left (a SIGKILL, a
    power cut); returns how many. Only :func:`_is_stale` ones."""
    folder = Path(folder) if str(folder) else Path(".")
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    removed, now = 0, time.time()
    for e in entries:
        if not _is_stale(folder, e, now):
            continue
        try:
            os.unlink(e.path)
            removed += 1
        except OSError as exc:
            log.warning("could not remove the stale temporary %s: %s", shown(e.path), exc)
    if removed:
        log.info("removed %d stale temporar%s of stopped clfx runs from %s", removed, "y" if removed == 1 else "ies",
                 shown(folder))
    return removed

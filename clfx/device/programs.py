"""Built programs cached on disk per device, driver and sources (``$CLFX_CACHE_DIR``, default the user cache
folder; ``CLFX_NO_CACHE=1`` turns it off): the key hashes the kernel text and every file it includes,
recursively (:func:`include_digest`), so an edited kernel or header is rebuilt."""
from __future__ import annotations

import hashlib
import logging
import os
import re
import threading
from pathlib import Path
from typing import Any

import platformdirs
import pyopencl as cl

log = logging.getLogger("clfx.device.runtime")


_INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^">]+)[">]', re.M)


def include_digest(text: str, dirs: tuple[str, ...] | list[str]) -> str:
    """A hash of every file ``text`` includes, recursively (found in ``dirs`` in order; a missing one counts
    by its name, for the compiler to report)."""
    h = hashlib.sha256()
    seen: set[str] = set()
    stack = list(reversed(_INCLUDE.findall(text)))
    while stack:
        name = stack.pop()
        if name in seen:
            continue
        seen.add(name)
        path = next((Path(d) / name for d in dirs if (Path(d) / name).is_file()), None)
        h.update(name.encode() + b"\0")
        if path is None:
            continue
        body = path.read_bytes()
        h.update(body)
        stack.extend(reversed(_INCLUDE.findall(body.decode("utf-8", "replace"))))
    return h.hexdigest()


class ProgramCache:
    """Built program binaries on disk, one file per (device, driver, sources, options) key, in the user cache
    folder (``$CLFX_CACHE_DIR``, else ``~/.cache/clfx/programs`` or the platform's equivalent). Written
    atomically; an unreadable or rejected entry is rebuilt. ``CLFX_NO_CACHE=1`` turns it off; so does a folder
    that cannot be written (with a log line)."""

    def __init__(self, folder: Path, device_key: str) -> None:
        self.folder = folder
        self.device_key = device_key

    @classmethod
    def for_device(cls, info: Any) -> "ProgramCache | None":  # (a clfx.device.runtime.DeviceInfo)
        if os.environ.get("CLFX_NO_CACHE", "").strip() not in ("", "0"):
            return None
        base = os.environ.get("CLFX_CACHE_DIR")
        if not base:
            try:
                base = platformdirs.user_cache_dir("clfx")
            except ImportError:
                base = str(Path.home() / ".cache" / "clfx")
        folder = Path(base) / "programs"
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            log.info("program cache off: cannot create %s (%s)", folder, exc)
            return None
        ident = "\0".join((info.platform_name, info.platform_version, info.name, info.vendor, info.version,
                           info.driver_version, cl.VERSION_TEXT))
        return cls(folder, hashlib.sha256(ident.encode()).hexdigest()[:16])

    def _path(self, key: str) -> Path:
        return self.folder / f"{self.device_key}-{key[:40]}.bin"

    def load(self, key: str) -> bytes | None:
        try:
            data = self._path(key).read_bytes()
        except OSError:
            return None
        return data or None

    def store(self, key: str, binary: bytes) -> None:
        if not binary:
            return
        path = self._path(key)
        tmp = path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}")
        try:
            tmp.write_bytes(binary)
            os.replace(tmp, path)
        except OSError as exc:
            log.debug("could not cache %s: %s", path, exc)
            try:
                tmp.unlink()
            except OSError:
                pass

    def discard(self, key: str) -> None:
        try:
            self._path(key).unlink()
        except OSError:
            pass

"""Exception types of clfx and the one mapping from an exception to the process exit code.

Exit codes (documented in the README and `clfx --help`):
0 ok; 1 failed (bad input, I/O); 2 usage; 3 some frames skipped; 4 no usable device; 5 device error;
130 interrupted by SIGINT (Ctrl-C), 143 stopped by SIGTERM (128 + the signal number, as a shell reports it).

Every error clfx raises on purpose is a :class:`ClfxError` whose class carries its exit code. OpenCL's own
exceptions never leave :mod:`clfx.device`: it turns them into :class:`DeviceError` or
:class:`KernelBuildError` in one place. :func:`exit_code_for` is the only classifier the CLI and the batch
runner use.
"""
from __future__ import annotations

import difflib
import os

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_SKIPPED = 3
EXIT_NO_DEVICE = 4
EXIT_DEVICE_ERROR = 5
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


class ClfxError(Exception):
    """Base class of every error clfx raises on purpose. The message is one line; ``detail`` (optional) is what
    a reader needs beside it, several lines (the devices seen), which the CLI prints below the error."""

    exit_code = EXIT_FAILED

    def __init__(self, *args, detail: str = "") -> None:
        super().__init__(*args)
        self.detail = detail


class UsageError(ClfxError, ValueError):
    """The caller asked for something that cannot be: a bad argument, option or combination (exit 2)."""

    exit_code = EXIT_USAGE


class SettingsError(UsageError):
    """A setting has an unknown name, a wrong type or a value outside its range."""


class InputError(ClfxError):
    """An input file or array is unreadable, hostile, inconsistent or missing a channel."""


class GraphError(ClfxError):
    """The render graph is invalid: missing producer, cycle, size or format mismatch, a kernel argument
    that does not fit the kernel's signature."""


class DeviceNotFoundError(ClfxError):
    """No OpenCL device matches the request (or none exists at all)."""

    exit_code = EXIT_NO_DEVICE


class DeviceError(ClfxError):
    """The OpenCL device failed: out of memory, out of resources, a failed enqueue."""

    exit_code = EXIT_DEVICE_ERROR


class KernelBuildError(DeviceError):
    """An OpenCL C kernel failed to build; the message names the file and holds the build log."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived: the run stops, finishes or discards what is in flight, removes its
    temporaries and exits 130 / 143. A BaseException, so that no ``except Exception`` swallows it."""

    def __init__(self, signal_name: str, exit_code: int) -> None:
        super().__init__(f"interrupted by {signal_name}")
        self.signal_name, self.exit_code = signal_name, exit_code


def one_line(text: str) -> str:
    """A message as one line: library messages (OpenImageIO's, build logs) hold newlines; lines joined by '; '.
    Control characters (a file name with an escape sequence) are shown escaped, never sent to the terminal."""
    return printable("; ".join(line.strip() for line in str(text).splitlines() if line.strip()))


def did_you_mean(name: str, choices) -> str:
    """' (did you mean X?)' for the choice that holds ``name`` or is closest to it; '' when none is close."""
    if len(name) > 256:
        return ""
    # bounded work: difflib is quadratic in a name's length, and a manifest can hold many long names
    choices = [c for c in choices if len(c) <= 256][:20000]
    low = name.lower()
    close = [c for c in choices if c.lower().startswith(low) or low in c.lower()][:1]
    close = close or difflib.get_close_matches(name, choices, n=1, cutoff=0.4)
    return f" (did you mean {close[0]!r}?)" if close else ""


def printable(text: str) -> str:
    """``text`` with control characters (ESC, BEL, CR... and C1) written as escapes (``\x1b``), so that a
    hostile file name cannot move the cursor, retitle the terminal or hide a line."""
    return "".join(ch if ch.isprintable() or ch == " " else ascii(ch)[1:-1] for ch in str(text))


def shown(name) -> str:
    """How clfx shows a file name or path anywhere (messages, logs, ``clfx info``): :func:`printable`, so that a
    newline in a name cannot forge a log line (``nl\\nFAKE: frame 9 ok``) and an escape sequence cannot reach
    the terminal. The one escaping function every shown name goes through."""
    return printable(os.fsdecode(name) if isinstance(name, bytes) else str(name))


def exit_code_for(exc: BaseException) -> int:
    """The exit code of ``exc``: its class's for clfx errors, 5 for host memory exhaustion, else 1."""
    if isinstance(exc, (ClfxError, Interrupted)):
        return exc.exit_code
    if isinstance(exc, MemoryError):
        return EXIT_DEVICE_ERROR
    return EXIT_FAILED

"""Exception types of clfx and the process exit code each one maps to.

Exit codes (documented in the README and `clfx --help`):
0 ok; 1 failed (bad input, I/O); 2 usage; 3 some frames skipped; 4 no usable device; 5 device error.
"""
from __future__ import annotations

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_SKIPPED = 3
EXIT_NO_DEVICE = 4
EXIT_DEVICE_ERROR = 5


class ClfxError(Exception):
    """Base class of every error clfx raises on purpose."""

    exit_code = EXIT_FAILED


class SettingsError(ClfxError, ValueError):
    """A setting has an unknown name, a wrong type or a value outside its range."""

    exit_code = EXIT_USAGE


class InputError(ClfxError):
    """An input file or array is unreadable, hostile, inconsistent or missing a channel."""


class GraphError(ClfxError):
    """The render graph is invalid: missing producer, cycle, size or format mismatch."""


class DeviceNotFoundError(ClfxError):
    """No OpenCL device matches the request (or none exists at all)."""

    exit_code = EXIT_NO_DEVICE


class DeviceError(ClfxError):
    """The OpenCL device failed: out of memory, out of resources, a failed enqueue."""

    exit_code = EXIT_DEVICE_ERROR


class KernelBuildError(DeviceError):
    """An OpenCL C kernel failed to build; the message names the file and holds the build log."""

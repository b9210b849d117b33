"""``clfx.device``, imported where OpenCL is first needed: without pyopencl, one line saying how to get it."""
from __future__ import annotations

from clfx.errors import DeviceNotFoundError


def device_module():
    """clfx.device, or a DeviceNotFoundError (exit 4) saying how to get OpenCL when pyopencl is missing."""
    try:
        import clfx.device as device
    except ImportError as exc:
        raise DeviceNotFoundError(f"OpenCL is not available ({exc}); install pyopencl and a driver, or PoCL's "
                                  f"CPU driver with `pip install 'clfx[pocl]'`") from None
    return device

"""Everything that talks to OpenCL, and the only package that imports ``pyopencl``.

* :mod:`clfx.device.runtime` - device choice, context and queue, program cache, allocation checks;
* :mod:`clfx.device.memory` - the buffer pool, constant tables, device images;
* :mod:`clfx.device.executor` - a plan bound to a device: argument binding and checks, enqueueing, events;
* :mod:`clfx.device.errors` - OpenCL exceptions turned into :class:`clfx.errors.DeviceError`.
"""
from __future__ import annotations

from clfx.device.executor import CompiledGraph
from clfx.device.memory import BufferPool, DeviceImage
from clfx.device.runtime import (DeviceInfo, Runtime, device_selectors, format_device_list, list_devices,
                                 select_device)

__all__ = ["BufferPool", "CompiledGraph", "DeviceImage", "DeviceInfo", "Runtime", "device_selectors", "format_device_list",
           "list_devices", "select_device"]

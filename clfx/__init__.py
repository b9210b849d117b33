"""clfx: GPU post-processing of rendered frames with hand-written OpenCL C kernels.

Importing clfx imports no OpenCL and creates no context; :meth:`clfx.device.Runtime.create` does.
"""
from __future__ import annotations

__version__ = "0.1.0"

from clfx.errors import (
    ClfxError,
    DeviceError,
    DeviceNotFoundError,
    GraphError,
    InputError,
    KernelBuildError,
    SettingsError,
    UsageError,
)
from clfx.settings import (
    ColorGrading,
    DepthOfField,
    DofQuality,
    GraphicsSettings,
    TonemapAlgorithm,
    set_quality_high,
    set_quality_low,
    set_quality_medium,
)

__all__ = [
    "__version__",
    "ClfxError",
    "ColorGrading",
    "DepthOfField",
    "DeviceError",
    "DeviceNotFoundError",
    "DofQuality",
    "GraphError",
    "GraphicsSettings",
    "InputError",
    "KernelBuildError",
    "SettingsError",
    "TonemapAlgorithm",
    "UsageError",
    "set_quality_high",
    "set_quality_low",
    "set_quality_medium",
]

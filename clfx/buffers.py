"""Image descriptors (size, channels, storage) and channel conversion; no device code.

An image is a row-major buffer of ``width * height * channels`` elements of float32 or float16 (half
storage is read and written in kernels with ``vload_half``/``vstore_half``; arithmetic is float32).
Channel counts are 1, 2 or 4; three-channel data (normals, RGB) is padded to 4 on upload.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clfx.errors import InputError, UsageError

DTYPES = ("float32", "float16")
CHANNELS = (1, 2, 4)


@dataclass(frozen=True)
class ImageDesc:
    """Size and storage format of one image."""

    width: int
    height: int
    channels: int = 4
    dtype: str = "float32"

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise UsageError(f"image size must be positive, got {self.width}x{self.height}")
        if self.channels not in CHANNELS:
            raise UsageError(f"channels must be one of {CHANNELS}, got {self.channels}")
        if self.dtype not in DTYPES:
            raise UsageError(f"dtype must be one of {DTYPES}, got {self.dtype!r}")

    @property
    def np_dtype(self) -> np.dtype:
        return np.dtype(np.float16 if self.dtype == "float16" else np.float32)

    @property
    def itemsize(self) -> int:
        return 2 if self.dtype == "float16" else 4

    @property
    def nbytes(self) -> int:
        return self.width * self.height * self.channels * self.itemsize

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.height, self.width) if self.channels == 1 else (self.height, self.width, self.channels)

    @property
    def is_half(self) -> bool:
        return self.dtype == "float16"

    def build_defines(self, prefix: str) -> tuple[str, ...]:
        """Preprocessor defines that tell a kernel how ``prefix`` is stored (``PREFIX_CH``, ``PREFIX_HALF``)."""
        return (f"-D{prefix}_CH={self.channels}", f"-D{prefix}_HALF={int(self.is_half)}")

    def __str__(self) -> str:
        return f"{self.width}x{self.height}x{self.channels} {self.dtype}"


def as_channels(array: np.ndarray, channels: int, fill_alpha: float = 1.0) -> np.ndarray:
    """Bring an (H, W) or (H, W, C) array to ``channels`` (1, 2 or 4) channels.

    3 -> 4 appends alpha ``fill_alpha``; 1 -> 4 repeats the value into RGB; extra channels are dropped.
    """
    a = np.asarray(array)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise InputError(f"image arrays are (H, W) or (H, W, C); got shape {array.shape}")
    c = a.shape[2]
    if c == channels:
        out = a
    elif c > channels:
        out = a[..., :channels]
    else:
        h, w = a.shape[:2]
        out = np.empty((h, w, channels), dtype=np.float32)
        if c == 1:
            out[..., : min(3, channels)] = a[..., :1]
        else:
            out[..., :c] = a
            out[..., c:] = 0.0
        if channels == 4 and c < 4:
            out[..., 3] = fill_alpha
    return out[..., 0] if channels == 1 else out

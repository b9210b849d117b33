"""The ``[io]`` and ``[cluster]`` tables of a configuration (:class:`IoOptions`, :class:`ClusterOptions`): each
option a checked field, its choices from the module that owns what they mean."""
from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any

from clfx.camera import SENSOR_FITS
from clfx.config.fields import Validated, setting
from clfx.errors import SettingsError, UsageError
from clfx.gbuffer import AOV_FILE_MODES, MOTION_CONVENTIONS, NONFINITE_POLICIES, NORMALS_SPACES
from clfx.limits import parse_max_pixels
from clfx.presets import DEPTH_MEANINGS
from clfx.sequence import HASH_STYLES


class _Text(str):
    """A checked value kept as written (a dumped config says what was set), with its parsed form in ``parsed``."""

    parsed: Any = None


class _Int(int):
    parsed: Any = None


class _Float(float):
    parsed: Any = None


def _kept(value: Any, parsed: Any) -> Any:
    """``value`` as written, carrying ``parsed``: what a checked field keeps, so nothing downstream parses again."""
    kept = (_Text if isinstance(value, str) else _Int if isinstance(value, int) else _Float)(value)
    kept.parsed = parsed
    return kept


def _memory_size(value: Any, label: str) -> Any:
    """The same rule as --max-memory: bytes in ``.parsed``, the text kept as written."""
    return _kept(value, parse_memory_size(value, label))


def _pixel_count(value: Any, label: str) -> Any:
    """The same rule as --max-pixels: the pixel cap in ``.parsed``, the text kept as written."""
    try:
        return _kept(value, parse_max_pixels(value, label))
    except UsageError as exc:
        raise SettingsError(str(exc)) from None


#: the output bit depths (``--bits``, ``[io] bits``); clfx.io.write says which formats take which
OUTPUT_BITS = (8, 16, "half", "float")


@dataclass
class IoOptions(Validated):
    """The ``[io]`` table (``CLFX_IO_<OPTION>``): the frame processor's options, as ``clfx process`` names them
    with underscores. Each is checked when it is set (from a file, the environment or code): a wrong type or a
    value out of range is a SettingsError (exit 2) that names the key and where it came from."""

    _table = "io"
    preset: str | None = setting(None, "renderer preset (channel names and conventions), e.g. blender, vray",
                                 kind="optstr")
    hash_style: str = setting("nuke", "what # means in a sequence path", kind="choice",
                              choices=tuple(HASH_STYLES))
    skip_missing: bool = setting(False, "skip frames whose inputs are missing")
    skip_existing: bool = setting(False, "leave complete outputs alone (incomplete ones are redone)")
    keep_going: bool = setting(False, "go on after a failed frame")
    bits: Any = setting(None, "output bit depth", kind="choice", choices=OUTPUT_BITS)
    nonfinite: str = setting("error", "NaN or Inf in an input: fail, or repair them", kind="choice",
                             choices=NONFINITE_POLICIES)
    normals_space: str | None = setting(None, "normals' space", kind="choice", choices=NORMALS_SPACES)
    depth_meaning: str | None = setting(None, "what the depth channel holds", kind="choice",
                                        choices=DEPTH_MEANINGS)
    devices: Any = setting(None, "devices to spread frames over (selectors, or all)", kind="strlist")
    io_threads: int = setting(2, "threads that read and write files", lo=1, hi=64)
    aov: Any = setting((), "intermediates to write beside the output", kind="strlist")
    aov_files: str = setting("layers", "AOVs as layers of one file or separate files", kind="choice",
                             choices=AOV_FILE_MODES)
    linear: bool = setting(False, "write scene-linear EXR (no tonemap)")
    overscan: bool = setting(True, "trace the screen-space passes over an input's overscan (a data window larger "
                             "than its display window), then write the display window")
    keep_overscan: bool = setting(False, "write the whole overscan (the data window) instead of the display window")
    camera: str | None = setting(None, "camera sidecar (JSON)", kind="optstr")
    fov: float | None = setting(None, "vertical field of view", unit="deg", lo=0.01, hi=179.99, kind="optfloat")
    environment: str | None = setting(None, "lat-long environment map for SSR", kind="optstr")
    max_memory: Any = setting(None, "memory cap, e.g. 8GiB", kind="checked", check=_memory_size)
    max_pixels: Any = setting(None, "largest image accepted, pixels or WxH (0: no cap)", kind="checked",
                              check=_pixel_count)
    device: str | None = setting(None, "one OpenCL device: P:D, gpu, cpu or a name substring (also CLFX_DEVICE)",
                                 kind="optstr")
    streams: int | None = setting(None, "contexts per device (default: 2 on a GPU, 1 on a CPU)", lo=1, hi=8,
                                  kind="optint")
    color: str | None = setting(None, "colour layer name, e.g. ViewLayer.Combined", kind="optstr")
    depth: str | None = setting(None, "depth channel name, e.g. ViewLayer.Depth.Z", kind="optstr")
    normals: str | None = setting(None, "normals layer name, e.g. ViewLayer.Normal", kind="optstr")
    mask: str | None = setting(None, "selection mask channel name", kind="optstr")
    reflectivity: str | None = setting(None, "per-pixel SSR strength channel", kind="optstr")
    albedo: str | None = setting(None, "albedo layer that multiplies SSGI light", kind="optstr")
    ids: str | None = setting(None, "object-id channel (outline selection)", kind="optstr")
    motion: str | None = setting(None, "motion-vector layer temporal accumulation follows, e.g. ViewLayer.Vector",
                                 kind="optstr")
    motion_convention: str | None = setting(None, "what the motion vectors hold: y-up (Blender's Vector, Arnold's "
                                            "motionvector: now minus before, y up) or y-down", kind="choice",
                                            choices=MOTION_CONVENTIONS)
    focal_length: float | None = setting(None, "focal length (with sensor)", unit="mm", lo=0.01, hi=1e5,
                                         kind="optfloat")
    sensor: str | None = setting(None, "sensor size in mm: one number or WxH", kind="optstr")
    sensor_fit: str = setting("auto", "which image side the sensor spans", kind="choice",
                              choices=SENSOR_FITS)


@dataclass
class ClusterOptions(Validated):
    """The ``[cluster]`` table (``CLFX_CLUSTER_<OPTION>``): the Dask scheduler or a local cluster, chunking and
    retries (clfx.cluster). Dask's own configuration (timeouts, worker memory) is read by Dask, not copied."""

    _table = "cluster"
    scheduler: str | None = setting(None, "Dask scheduler address, e.g. tcp://host:8786", kind="optstr")
    cluster: str | None = setting(None, "a local cluster: local:N worker processes", kind="optstr")
    chunk_size: int | None = setting(None, "frames per task", lo=1, hi=100000, kind="optint")
    retries: int = setting(2, "tries of a lost or failed chunk", lo=0, hi=100)
    fail_fast: bool = setting(False, "stop the run at the first failed frame")
    chunk_timeout: float | None = setting(None, "seconds a chunk may take before its worker is dropped", unit="s",
                                          lo=1.0, kind="optfloat")


TABLES = ("graphics", "io", "cluster")
#: I/O and cluster options a config may hold (their defaults: IoOptions, ClusterOptions)
IO_OPTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(IoOptions))
#: old spellings still read (each warns once, naming the new one)
DEPRECATED_IO = {"colorspace": "[graphics.color_management] input_colorspace (CLFX_COLOR_MANAGEMENT__INPUT_COLORSPACE, "
                              "--input-colorspace)"}
CLUSTER_OPTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(ClusterOptions))


_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 2**10, "m": 1e6, "mb": 1e6, "mib": 2**20, "g": 1e9, "gb": 1e9,
          "gib": 2**30, "t": 1e12, "tb": 1e12, "tib": 2**40}


def parse_memory_size(value: Any, what: str = "--max-memory") -> int:
    """``"512MiB"``, ``"8G"``, ``"1.5GB"``, ``4096`` (bytes) -> bytes. K/M/G/T are powers of 1000, KiB/MiB/GiB/TiB
    of 1024."""
    if isinstance(value, bool):
        raise SettingsError(f"{what} must be a size such as 8GiB or 512MB; got {value!r}")
    if isinstance(value, (int, float)):
        number, unit = float(value), ""
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([a-zA-Z]*)\s*", str(value))
        if not m or m.group(2).lower() not in _UNITS:
            raise SettingsError(f"{what} must be a size such as 8GiB, 512MB or a number of bytes; got {value!r}")
        number, unit = float(m.group(1)), m.group(2).lower()
    n = number * _UNITS[unit]
    if not (n >= 1 << 20) or n > 1 << 60:
        raise SettingsError(f"{what} must be between 1 MiB and 1 EiB; got {value!r}")
    return int(n)

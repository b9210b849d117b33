"""Configuration layers: defaults < user config < ./clfx.toml < environment (CLFX_*) < --config < flags.

A config file is TOML with a ``[graphics]`` table (every GraphicsSettings field, nested tables for
``color_grading``, ``depth_of_field`` and ``effects``) and an ``[io]`` table of frame-processor options
(the ``clfx process`` option names with underscores: ``preset``, ``hash_style``, ``skip_missing``,
``bits``, ``devices``...). The user config is ``$XDG_CONFIG_HOME/clfx/clfx.toml`` (default
``~/.config/clfx/clfx.toml``); ``CLFX_CONFIG_HOME`` overrides its folder.

Environment: ``CLFX_<SETTING>`` sets a setting (``CLFX_SSAO_ENABLED=true``, ``CLFX_BLOOM_INTENSITY=0.5``;
nested with a double underscore: ``CLFX_COLOR_GRADING__EXPOSURE=1``), ``CLFX_IO_<OPTION>`` an I/O option
(``CLFX_IO_HASH_STYLE=oiio``), ``CLFX_CLUSTER_<OPTION>`` a ``[cluster]`` option (``CLFX_CLUSTER_SCHEDULER``);
values are TOML scalars. ``CLFX_DEVICE`` picks the device as before.

A ``[cluster]`` table holds the Dask options of ``clfx process`` (``scheduler``, ``cluster``, ``chunk_size``,
``retries``, ``fail_fast``); Dask's own configuration stays Dask's.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from clfx.errors import SettingsError
from clfx.settings import GraphicsSettings, Validated, iter_fields, setting, tomllib

log = logging.getLogger(__name__)

def _memory_size(value: Any, label: str) -> Any:
    parse_memory_size(value, label)  # the same rule as --max-memory; the text is kept as written
    return value


def _pixel_count(value: Any, label: str) -> Any:
    from clfx.errors import UsageError
    from clfx.limits import parse_max_pixels

    try:
        parse_max_pixels(value, label)
    except UsageError as exc:
        raise SettingsError(str(exc)) from None
    return value


class _Options(Validated):
    """A config table of typed options: read like a mapping by the commands (``opts.get("bits")``)."""

    def get(self, key: str, default: Any = None) -> Any:
        value = getattr(self, key, None)
        return default if value is None else value

    def __getitem__(self, key: str) -> Any:
        return getattr(self, key)

    def items(self):
        return ((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))

    def __iter__(self):
        return (f.name for f in dataclasses.fields(self))


@dataclass
class IoOptions(_Options):
    """The ``[io]`` table (``CLFX_IO_<OPTION>``): the frame processor's options, as ``clfx process`` names them
    with underscores. Each is checked when it is set (from a file, the environment or code): a wrong type or a
    value out of range is a SettingsError (exit 2) that names the key and where it came from."""

    _table = "io"
    preset: str | None = setting(None, "renderer preset (channel names and conventions), e.g. blender, vray",
                                 kind="optstr")
    hash_style: str = setting("nuke", "what # means in a sequence path", kind="choice",
                              choices=("nuke", "blender", "oiio"))
    skip_missing: bool = setting(False, "skip frames whose inputs are missing")
    skip_existing: bool = setting(False, "leave complete outputs alone (incomplete ones are redone)")
    keep_going: bool = setting(False, "go on after a failed frame")
    bits: Any = setting(None, "output bit depth", kind="choice", choices=(8, 16, "half", "float"))
    nonfinite: str = setting("error", "NaN or Inf in an input: fail, or repair them", kind="choice",
                             choices=("error", "repair"))
    normals_space: str | None = setting(None, "normals' space", kind="choice", choices=("auto", "view", "world"))
    depth_meaning: str | None = setting(None, "what the depth channel holds", kind="choice",
                                        choices=("axial", "distance", "inverse"))
    devices: Any = setting(None, "devices to spread frames over (selectors, or all)", kind="strlist")
    io_threads: int = setting(2, "threads that read and write files", lo=1, hi=64)
    aov: Any = setting((), "intermediates to write beside the output", kind="strlist")
    aov_files: str = setting("layers", "AOVs as layers of one file or separate files", kind="choice",
                             choices=("layers", "separate"))
    linear: bool = setting(False, "write scene-linear EXR (no tonemap)")
    camera: str | None = setting(None, "camera sidecar (JSON)", kind="optstr")
    fov: float | None = setting(None, "vertical field of view", unit="deg", lo=0.01, hi=179.99, kind="optfloat")
    environment: str | None = setting(None, "lat-long environment map for SSR", kind="optstr")
    max_memory: Any = setting(None, "memory cap, e.g. 8GiB", kind="checked", check=_memory_size)
    max_pixels: Any = setting(None, "largest image accepted, pixels or WxH (0: no cap)", kind="checked",
                              check=_pixel_count)
    colorspace: str | None = setting(None, "deprecated spelling of [graphics] color_management.input_colorspace",
                                     kind="optstr")


@dataclass
class ClusterOptions(_Options):
    """The ``[cluster]`` table (``CLFX_CLUSTER_<OPTION>``): the Dask scheduler or a local cluster, chunking and
    retries (clfx.cluster). Dask's own configuration (timeouts, worker memory) is read by Dask, not copied."""

    _table = "cluster"
    scheduler: str | None = setting(None, "Dask scheduler address, e.g. tcp://host:8786", kind="optstr")
    cluster: str | None = setting(None, "a local cluster: local:N worker processes", kind="optstr")
    chunk_size: int | None = setting(None, "frames per task", lo=1, hi=100000, kind="optint")
    retries: int = setting(2, "tries of a lost or failed chunk", lo=0, hi=100)
    fail_fast: bool = setting(False, "stop the run at the first failed frame")
    chunk_timeout: float | None = setting(None, "seconds a chunk may take before its worker is dropped", unit="s",
                                          lo=1.0, hi=1e7, kind="optfloat")


#: I/O and cluster options a config may hold (their defaults: IoOptions, ClusterOptions)
IO_OPTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(IoOptions))
CLUSTER_OPTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(ClusterOptions))
#: clfx's environment variables that are not settings (device, caches, tuning, test data)
_NOT_SETTINGS = {"CLFX_DEVICE", "CLFX_TEST_DEVICES", "CLFX_CONFIG_HOME", "CLFX_FLAGS", "CLFX_CACHE_DIR",
                 "CLFX_NO_CACHE", "CLFX_PARALLEL_BUILDS", "CLFX_LOCAL_SIZE", "CLFX_SHARED_DATA", "CLFX_OCLGRIND_TRACE",
                 "CLFX_FUZZ_EXAMPLES", "CLFX_BENCH_NONCE", "CLFX_INTEL_CPU"}


def user_config_path() -> Path:
    base = os.environ.get("CLFX_CONFIG_HOME")
    if base:
        return Path(base) / "clfx.toml"
    xdg = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(xdg) / "clfx" / "clfx.toml"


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


def _read(path: Path) -> dict:
    try:
        doc = tomllib.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise SettingsError(f"cannot read config {path}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise SettingsError(f"config {path} is not UTF-8 text (byte {exc.start}: {exc.reason})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"config {path} is not valid TOML: {exc}") from exc
    except RecursionError:
        raise SettingsError(f"config {path} is nested too deeply to be a clfx config") from None
    for table in ("graphics", "io", "cluster"):
        if table in doc and not isinstance(doc[table], dict):
            raise SettingsError(f"config {path}: [{table}] must be a table; got {type(doc[table]).__name__}")
    unknown = set(doc) - {"graphics", "io", "cluster"}
    if unknown:
        raise SettingsError(f"config {path}: unknown tables {sorted(unknown)}; use [graphics], [io] and [cluster]")
    for table, known in (("io", IO_OPTIONS), ("cluster", CLUSTER_OPTIONS)):
        bad = set(doc.get(table, {})) - set(known)
        if bad:
            raise SettingsError(f"config {path}: unknown [{table}] options {sorted(bad)}; known: {', '.join(known)}")
    return doc


def _env_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


@dataclass
class Config:
    """The merged configuration and where each layer came from."""

    settings: GraphicsSettings
    io: IoOptions = field(default_factory=IoOptions)
    sources: list[str] = field(default_factory=list)
    cluster: ClusterOptions = field(default_factory=ClusterOptions)

    def to_toml(self) -> str:
        return tomli_w.dumps({"graphics": self.settings.to_dict(), "io": self.io.to_dict(),
                              "cluster": self.cluster.to_dict()})


def load_config(explicit: str | None = None, cwd: Path | None = None, env: dict[str, str] | None = None) -> Config:
    """Merge the layers (see the module docstring); ``explicit`` is --config, applied above the environment."""
    env = os.environ if env is None else env
    settings = GraphicsSettings()
    io = IoOptions()
    cluster = ClusterOptions()
    sources = ["defaults"]
    files = [user_config_path(), (cwd or Path.cwd()) / "clfx.toml"]
    for path in files:
        if path.is_file():
            _apply(settings, io, _read(path), str(path), cluster)
            sources.append(str(path))
    names = {dotted.upper().replace(".", "__"): dotted for dotted, _f, _o in iter_fields()}
    for key, raw in sorted(env.items()):
        if not key.startswith("CLFX_") or key in _NOT_SETTINGS:
            continue
        name = key[len("CLFX_"):]
        if name.startswith("CLUSTER_"):
            opt = name[8:].lower()
            if opt not in CLUSTER_OPTIONS:
                raise SettingsError(f"environment {key}: unknown cluster option {opt!r}; known: "
                                    f"{', '.join(CLUSTER_OPTIONS)}")
            _set(cluster, opt, _env_value(raw), f"environment {key}")
        elif name.startswith("IO_"):
            opt = name[3:].lower()
            if opt not in IO_OPTIONS:
                raise SettingsError(f"environment {key}: unknown I/O option {opt!r}; known: {', '.join(IO_OPTIONS)}")
            _set(io, opt, _env_value(raw), f"environment {key}")
        elif name in names:
            settings.set_path(names[name], _env_value(raw))
        else:
            log.warning("environment %s is not a clfx setting (settings: CLFX_SSAO_ENABLED, "
                        "CLFX_COLOR_GRADING__EXPOSURE...; I/O options: CLFX_IO_...); ignored", key)
            continue
        sources.append(f"env {key}")
    if explicit:
        _apply(settings, io, _read(Path(explicit)), explicit, cluster)
        sources.append(explicit)
    settings.validate()
    return Config(settings, io, sources, cluster)


def _set(options: Validated, key: str, value: Any, where: str) -> None:
    try:
        setattr(options, key, value)
    except SettingsError as exc:
        raise SettingsError(f"{where}: {exc}") from None


def _apply(settings: GraphicsSettings, io: IoOptions, doc: dict, where: str,
           cluster: ClusterOptions | None = None) -> None:
    try:
        settings.update(doc.get("graphics", {}))
    except SettingsError as exc:
        raise SettingsError(f"{where}: {exc}") from None
    for key, value in doc.get("io", {}).items():
        _set(io, key, value, where)
    if cluster is not None:
        for key, value in doc.get("cluster", {}).items():
            _set(cluster, key, value, where)

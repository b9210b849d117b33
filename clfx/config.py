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

import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from clfx.errors import SettingsError
from clfx.settings import GraphicsSettings, iter_fields, tomllib

log = logging.getLogger(__name__)

#: I/O options a config may hold, with their defaults (None: unset, the command's default applies)
IO_OPTIONS: dict[str, Any] = {
    "preset": None, "hash_style": "nuke", "skip_missing": False, "skip_existing": False, "keep_going": False,
    "bits": None, "nonfinite": "error", "normals_space": None, "depth_meaning": None, "devices": None,
    "io_threads": 2, "aov": [], "aov_files": "layers", "linear": False, "camera": None, "fov": None,
    "environment": None, "max_memory": None, "max_pixels": None, "colorspace": None,
}
#: clfx's environment variables that are not settings (device, caches, tuning, test data)
#: [cluster] options (clfx.cluster): the Dask scheduler or a local cluster, chunking and retries. Dask's own
#: configuration (dask.config: timeouts, allowed-failures, worker memory) is read by Dask, not copied here.
CLUSTER_OPTIONS: dict[str, Any] = {"scheduler": None, "cluster": None, "chunk_size": None, "retries": 2,
                                   "fail_fast": False, "chunk_timeout": None}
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
    io: dict[str, Any]
    sources: list[str] = field(default_factory=list)
    cluster: dict[str, Any] = field(default_factory=lambda: dict(CLUSTER_OPTIONS))

    def to_toml(self) -> str:
        io = {k: v for k, v in self.io.items() if v is not None}
        cluster = {k: v for k, v in self.cluster.items() if v is not None}
        return tomli_w.dumps({"graphics": self.settings.to_dict(), "io": io, "cluster": cluster})


def load_config(explicit: str | None = None, cwd: Path | None = None, env: dict[str, str] | None = None) -> Config:
    """Merge the layers (see the module docstring); ``explicit`` is --config, applied above the environment."""
    env = os.environ if env is None else env
    settings = GraphicsSettings()
    io = dict(IO_OPTIONS)
    cluster = dict(CLUSTER_OPTIONS)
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
            cluster[opt] = _env_value(raw)
        elif name.startswith("IO_"):
            opt = name[3:].lower()
            if opt not in IO_OPTIONS:
                raise SettingsError(f"environment {key}: unknown I/O option {opt!r}; known: {', '.join(IO_OPTIONS)}")
            io[opt] = _env_value(raw)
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


def _apply(settings: GraphicsSettings, io: dict, doc: dict, where: str, cluster: dict | None = None) -> None:
    try:
        settings.update(doc.get("graphics", {}))
    except SettingsError as exc:
        raise SettingsError(f"{where}: {exc}") from None
    io.update(doc.get("io", {}))
    if cluster is not None:
        cluster.update(doc.get("cluster", {}))

"""The configuration of a run, merged once: defaults < user config < ./clfx.toml < environment (CLFX_*) <
--config < the command line (:class:`Flags`). docs/configuration.md lists every key.

A config file is TOML with a ``[graphics]`` table (every GraphicsSettings field, nested tables for
``color_grading``, ``color_management``, ``depth_of_field`` and ``effects``), an ``[io]`` table
(:class:`IoOptions`: the ``clfx process`` options with underscores - ``preset``, ``camera``, ``bits``,
``io_threads``...) and a ``[cluster]`` table (:class:`ClusterOptions`: the Dask options; Dask's own
configuration stays Dask's). The user config is ``$XDG_CONFIG_HOME/clfx/clfx.toml`` (default
``~/.config/clfx/clfx.toml``); ``CLFX_CONFIG_HOME`` overrides its folder. :func:`read_config_text` is the one
reader of a config's text and :func:`config_tables` the one writer.

Environment: ``CLFX_<SETTING>`` sets a setting (``CLFX_SSAO_ENABLED=true``, ``CLFX_BLOOM_INTENSITY=0.5``;
nested with a double underscore: ``CLFX_COLOR_GRADING__EXPOSURE=1``), ``CLFX_IO_<OPTION>`` an I/O option
(``CLFX_IO_HASH_STYLE=oiio``), ``CLFX_CLUSTER_<OPTION>`` a ``[cluster]`` option (``CLFX_CLUSTER_SCHEDULER``);
values are TOML scalars (:func:`clfx.settings.parse_scalar`). ``CLFX_DEVICE`` picks the device as before.

Every value is checked when it is set; a bad one is a SettingsError (exit 2) naming the key, where it came
from and what is allowed. ``[io] colorspace`` is the deprecated spelling of
``[graphics.color_management] input_colorspace``: it is still read, warns once, and applies when no layer sets
the new key.
"""
from __future__ import annotations

import copy
import dataclasses
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from clfx.errors import SettingsError, shown
from clfx.gbuffer import MOTION_CONVENTIONS
from clfx.settings import (QUALITY_PRESETS, Effects, GraphicsSettings, TonemapAlgorithm, Validated, iter_fields,
                           parse_scalar, setting, toml_loads)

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


@dataclass
class IoOptions(Validated):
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
                              choices=("auto", "horizontal", "vertical"))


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
                                          lo=1.0, hi=1e7, kind="optfloat")


TABLES = ("graphics", "io", "cluster")
#: I/O and cluster options a config may hold (their defaults: IoOptions, ClusterOptions)
IO_OPTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(IoOptions))
#: old spellings still read (each warns once, naming the new one)
DEPRECATED_IO = {"colorspace": "[graphics.color_management] input_colorspace (CLFX_COLOR_MANAGEMENT__INPUT_COLORSPACE, "
                              "--input-colorspace)"}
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


def read_config_text(text: str, source: str) -> dict:
    """The tables of a config's TOML text, checked for shape: only [graphics], [io] and [cluster], known [io]
    and [cluster] keys. The one reader of a clfx.toml (files, the tune page, GraphicsSettings.from_toml)."""
    doc = toml_loads(text, f"config {source}")
    for table in TABLES:
        if table in doc and not isinstance(doc[table], dict):
            raise SettingsError(f"config {source}: [{table}] must be a table; got {type(doc[table]).__name__}")
    unknown = set(doc) - set(TABLES)
    if unknown:
        raise SettingsError(f"config {source}: unknown tables {sorted(unknown)}; use [graphics], [io] and [cluster]")
    for table, known in (("io", IO_OPTIONS + tuple(DEPRECATED_IO)), ("cluster", CLUSTER_OPTIONS)):
        bad = set(doc.get(table, {})) - set(known)
        if bad:
            raise SettingsError(f"config {source}: unknown [{table}] options {sorted(bad)}; known: "
                                f"{', '.join(known[:len(IO_OPTIONS)] if table == 'io' else known)}")
    return doc


#: the largest configuration file read (a clfx.toml is a few KiB)
MAX_CONFIG_BYTES = 4 << 20


def _read(path: Path) -> dict:
    from clfx.files import read_input_text

    text = read_input_text(path, "config file", MAX_CONFIG_BYTES, error=SettingsError)
    return read_config_text(text, shown(path))


def config_tables(settings: GraphicsSettings, io: IoOptions | None = None, cluster: ClusterOptions | None = None,
                  only_changes: bool = False) -> dict:
    """The tables of a clfx.toml holding these values (every value, or only those that differ from the
    defaults); the one writer of a config (``clfx config --dump``, the tune page's Save, ``GraphicsSettings``)."""
    pairs = [("graphics", settings, GraphicsSettings)] + [(t, v, type(v)) for t, v in (("io", io), ("cluster", cluster))
                                                           if v is not None]
    out = {}
    for table, value, kind in pairs:
        d = value.to_dict()
        out[table] = _nested_diff(d, kind().to_dict()) if only_changes else d
    return out


def config_toml(settings: GraphicsSettings, io: IoOptions | None = None, cluster: ClusterOptions | None = None,
                only_changes: bool = False) -> str:
    return tomli_w.dumps(config_tables(settings, io, cluster, only_changes))


def _nested_diff(a: dict, b: dict) -> dict:
    """The entries of ``a`` that differ from ``b`` (nested tables compared key by key)."""
    out = {}
    for k, v in a.items():
        if isinstance(v, dict) and isinstance(b.get(k), dict):
            d = _nested_diff(v, b[k])
            if d:
                out[k] = d
        elif b.get(k) != v:
            out[k] = v
    return out


@dataclass
class Flags:
    """The command line's layer, the top one: what the user typed (None or empty: not given). ``settings`` maps
    a dotted setting to the value of its own flag (``--ssao-radius``), ``io``/``cluster`` an option to its flag's
    value (an error names the option's flag: ``fov`` is ``--fov``)."""

    quality: str | None = None
    looks: tuple[str, ...] = ()
    settings: dict[str, Any] = field(default_factory=dict)
    set_values: tuple[str, ...] = ()
    effect_paths: tuple[str, ...] = ()
    effect_params: tuple[str, ...] = ()
    io: dict[str, Any] = field(default_factory=dict)
    cluster: dict[str, Any] = field(default_factory=dict)


@dataclass
class Config:
    """The merged configuration and where each layer came from."""

    settings: GraphicsSettings
    io: IoOptions = field(default_factory=IoOptions)
    sources: list[str] = field(default_factory=list)
    cluster: ClusterOptions = field(default_factory=ClusterOptions)
    #: the layer that last set each [graphics] setting (dotted name -> "./clfx.toml", "environment CLFX_X",
    #: "the command line"...); a setting at its default is absent
    origins: dict[str, str] = field(default_factory=dict)

    def origin(self, dotted: str) -> str:
        """Which layer set ``dotted`` ("the defaults" when none did)."""
        return self.origins.get(dotted, "the defaults")

    def to_toml(self) -> str:
        return config_toml(self.settings, self.io, self.cluster)


class _Layers:
    """The values being merged, lowest layer first; each source is applied once, in order."""

    def __init__(self, base: GraphicsSettings | None = None) -> None:
        self.settings = copy.deepcopy(base) if base is not None else GraphicsSettings()
        self.io, self.cluster = IoOptions(), ClusterOptions()
        self.sources = ["defaults" if base is None else "defaults of the command"]
        self.legacy_colorspace: str | None = None
        self.origins: dict[str, str] = {}
        self.tonemap_chosen = False  # some layer named a tonemap (then a config alone does not pick its view)

    def apply_doc(self, doc: dict, where: str) -> None:
        grading = doc.get("graphics", {}).get("color_grading", {})
        self.tonemap_chosen |= isinstance(grading, dict) and "tonemap_algorithm" in grading
        try:
            self.settings.update(doc.get("graphics", {}))
        except SettingsError as exc:
            raise SettingsError(f"{where}: {exc}") from None
        self.origins.update(dict.fromkeys(_dotted_keys(doc.get("graphics", {})), where))
        for key, value in doc.get("io", {}).items():
            self.set_option("io", key, value, where)
        for key, value in doc.get("cluster", {}).items():
            self.set_option("cluster", key, value, where)
        self.sources.append(where)

    def set_option(self, table: str, key: str, value: Any, where: str) -> None:
        if table == "io" and key in DEPRECATED_IO:
            _warn_deprecated(f"{where}: [io] {key}", DEPRECATED_IO[key])
            self.legacy_colorspace = None if value is None else str(value)
            return
        try:
            setattr(self.io if table == "io" else self.cluster, key, value)
            if table == "io" and key == "preset" and value is not None and str(value).lower() not in QUALITY_PRESETS:
                from clfx.presets import get_preset

                get_preset(str(value))  # a renderer preset that does not exist: named with its layer now
        except SettingsError as exc:
            if where.startswith("--"):  # a flag: the message names the flag the user typed
                text = str(exc).replace(f"[{table}] {key} = ", f"{where} ").replace(f"[{table}] {key}", where)
                raise SettingsError(text) from None
            raise SettingsError(f"{where}: {exc}") from None

    def apply_env(self, env: dict[str, str]) -> None:
        names = {dotted.upper().replace(".", "__"): dotted for dotted, _f, _o in iter_fields()}
        for key, raw in sorted(env.items()):
            if not key.startswith("CLFX_") or key in _NOT_SETTINGS:
                continue
            name = key[len("CLFX_"):]
            table = "cluster" if name.startswith("CLUSTER_") else ("io" if name.startswith("IO_") else None)
            if table is not None:
                opt = name.split("_", 1)[1].lower()
                known = CLUSTER_OPTIONS if table == "cluster" else IO_OPTIONS + tuple(DEPRECATED_IO)
                if opt not in known:
                    raise SettingsError(f"environment {key}: unknown {'cluster' if table == 'cluster' else 'I/O'} "
                                        f"option {opt!r}; known: {', '.join(known)}")
                self.set_option(table, opt, parse_scalar(raw, f"environment {key}"), f"environment {key}")
            elif name in names:
                value = parse_scalar(raw, f"environment {key}")
                try:
                    self.settings.set_path(names[name], value)
                except SettingsError as exc:
                    raise SettingsError(f"environment {key}: {exc}") from None
                self.origins[names[name]] = f"environment {key}"
                self.tonemap_chosen |= names[name] == "color_grading.tonemap_algorithm"
            else:
                log.warning("environment %s is not a clfx setting (settings: CLFX_SSAO_ENABLED, "
                            "CLFX_COLOR_GRADING__EXPOSURE...; I/O options: CLFX_IO_...); ignored", key)
                continue
            self.sources.append(f"env {key}")

    def apply_flags(self, flags: Flags) -> None:
        """--quality < --look < per-setting flags < --set < --effect/--effect-param; the I/O and cluster flags."""
        s = self.settings
        before = copy.deepcopy(s)
        if flags.quality:
            QUALITY_PRESETS[flags.quality.lower()](s)
        ocio_looks = [lk for lk in flags.looks if lk not in Effects.LOOKS]
        for look in flags.looks:
            if look in Effects.LOOKS:
                s.effects.look(look)
        if flags.quality or flags.looks:
            what = " ".join(([f"--quality {flags.quality}"] if flags.quality else []) +
                            [f"--look {lk}" for lk in flags.looks])
            self.origins.update(dict.fromkeys(_changed(before, s), what))
        for dotted, value in flags.settings.items():
            if value is not None:
                s.set_path(dotted, value)
                self.origins[dotted] = "the command line"
                self.tonemap_chosen |= dotted == "color_grading.tonemap_algorithm"
        for item in flags.set_values:
            if "=" not in item:
                raise SettingsError(f"--set needs KEY=VALUE; got {item!r}")
            key, raw = item.split("=", 1)
            s.set_path(key.strip(), parse_scalar(raw))
            self.tonemap_chosen |= key.strip() == "color_grading.tonemap_algorithm"
        if flags.effect_paths or flags.effect_params:
            _apply_custom_effects(s, flags.effect_paths, flags.effect_params)
        if ocio_looks:
            _set_ocio_looks(s, ocio_looks)
        for table in ("io", "cluster"):
            for key, value in getattr(flags, table).items():
                if value is not None:
                    self.set_option(table, key, value, f"--{key.replace('_', '-')}")
        if any(v is not None for v in (*flags.settings.values(), *flags.io.values(), *flags.cluster.values())) \
                or flags.quality or flags.looks or flags.set_values or flags.effect_paths:
            self.sources.append("flags")

    def finish(self) -> Config:
        if self.legacy_colorspace and not self.settings.color_management.input_colorspace:
            self.settings.color_management.input_colorspace = self.legacy_colorspace
        self._view_of_the_config()
        self.settings.validate()
        return Config(self.settings, self.io, self.sources, self.cluster, self.origins)


    def _view_of_the_config(self) -> None:
        """An OCIO config given (file, environment or --ocio-config) with no display, view or tonemap named: the
        config's default display and its default view replace the analytic tonemap, as in any OCIO application."""
        s = self.settings
        cm = s.color_management
        if not cm.config or cm.uses_view or self.tonemap_chosen or s.color_grading.tonemap_algorithm is TonemapAlgorithm.Lut:
            return
        from clfx.color import config_name, load_config as load_ocio_config

        cfg = load_ocio_config(cm.config)
        cm.display = cfg.getDefaultDisplay()
        log.info("OCIO config %s: its default view, %r on %r, replaces the tonemap (name --view, or --tonemap for "
                 "clfx's own curve)", config_name(cm.config), cfg.getDefaultView(cm.display), cm.display)


_warned: set[str] = set()
_said: set[tuple[str, ...]] = set()


def _say_files(files: list[str]) -> None:
    """Name the configuration files a run applies, once per process (a ./clfx.toml that tune's Save wrote turns
    passes on unseen otherwise); relative paths inside them resolve against the working folder."""
    key = tuple(files)
    if files and key not in _said:
        _said.add(key)
        log.info("configuration files applied (lowest first): %s", ", ".join(shown(f) for f in files))


def _warn_deprecated(where: str, new: str) -> None:
    """One warning per old spelling and process."""
    key = where.rsplit(": ", 1)[-1]
    if key not in _warned:
        _warned.add(key)
        log.warning("%s is deprecated; use %s (it still works)", where, new)


def load_config(explicit: str | None = None, cwd: Path | None = None, env: dict[str, str] | None = None,
                flags: Flags | None = None, base: GraphicsSettings | None = None) -> Config:
    """Merge every layer once, lowest first: defaults (``base``: a command's own, e.g. ``clfx demo``'s
    showcase) < user config < ./clfx.toml < CLFX_* < ``explicit`` (--config) < ``flags`` (the command line).
    Nothing re-layers afterwards: the Config is what runs."""
    layers = _Layers(base)
    files = []
    for path in (user_config_path(), (cwd or Path.cwd()) / "clfx.toml"):
        if path.is_file():
            layers.apply_doc(_read(path), str(path))
            files.append(str(path))
    layers.apply_env(os.environ if env is None else env)
    if explicit:
        layers.apply_doc(_read(Path(explicit)), explicit)
        files.append(explicit)
    _say_files(files)
    flags = _quality_from_preset(layers.io, flags)
    if flags is not None:
        layers.apply_flags(flags)
    return layers.finish()


def _quality_from_preset(io: IoOptions, flags: Flags | None) -> Flags | None:
    """``--preset high`` (or ``[io] preset = "high"``) is the old name of ``--quality high``: it moves to the
    quality layer (an explicit --quality wins) and the renderer preset stays unset."""
    preset = (flags.io.get("preset") if flags else None) or io.preset
    if not preset or preset.lower() not in QUALITY_PRESETS:
        return flags
    log.warning("--preset %s is a quality preset; use --quality %s (--preset now names the renderer)", preset, preset)
    io.preset = None
    flags = flags or Flags()
    return dataclasses.replace(flags, quality=flags.quality or preset.lower(),
                               io={k: v for k, v in flags.io.items() if k != "preset"})


def _set_ocio_looks(s: GraphicsSettings, looks: list[str]) -> None:
    """--look names that are no effects look: OCIO looks of the config (checked now, with a did-you-mean)."""
    from clfx.color import load_config as load_ocio_config
    from clfx.errors import did_you_mean

    known = [lk.getName() for lk in load_ocio_config(s.color_management.config).getLooks()]
    for look in looks:
        if look not in known:
            raise SettingsError(f"--look {look!r} is neither an effects look ({', '.join(Effects.LOOKS)}) nor a look "
                                f"of the OCIO config ({', '.join(known) or 'none'})"
                                f"{did_you_mean(look, list(Effects.LOOKS) + known)}")
    s.color_management.look = ", ".join(looks)
    if not s.color_management.uses_view:
        raise SettingsError(f"--look {looks[0]!r} is an OCIO look: it needs an OCIO view (--display and/or --view)")


def _apply_custom_effects(s: GraphicsSettings, paths: tuple[str, ...], params: tuple[str, ...]) -> None:
    """Append --effect files to effects.custom and set --effect-param values; every value is checked now."""
    from clfx.custom_effects import CustomEffect

    specs = [dict(spec) for spec in s.effects.custom] + [{"path": p, "params": {}} for p in paths]
    effects = [CustomEffect.from_spec(spec) for spec in specs]
    names = ", ".join(e.name for e in effects) or "none"
    for item in params:
        if "=" not in item:
            raise SettingsError(f"--effect-param needs [EFFECT.]NAME=VALUE; got {item!r}")
        key, raw = item.split("=", 1)
        target, name = (key.split(".", 1) if "." in key else (None, key))
        if target is None and len(effects) != 1:
            raise SettingsError(f"--effect-param {item!r}: with {len(effects)} custom effects, write "
                                f"EFFECT.NAME=VALUE (effects: {names})")
        matches = [0] if target is None else [k for k, e in enumerate(effects) if e.name == target]
        if not matches:
            raise SettingsError(f"--effect-param {item!r}: no custom effect named {target!r} (effects: {names})")
        k, name = matches[0], name.strip()
        effects[k].set(name, parse_scalar(raw))
        specs[k]["params"][name] = list(effects[k].values[name])
    s.effects.custom = tuple(specs)


def _dotted_keys(table: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in table.items():
        if isinstance(v, dict):
            out += _dotted_keys(v, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k}")
    return out


def _changed(before: GraphicsSettings, after: GraphicsSettings) -> list[str]:
    return [d for d, _f, _o in iter_fields() if before.get_path(d) != after.get_path(d)]

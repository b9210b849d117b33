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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clfx.color import config_name
from clfx.color import load_config as load_ocio_config
from clfx.config.enums import TonemapAlgorithm
from clfx.config.fields import parse_scalar
from clfx.config.graphics import QUALITY_PRESETS, Effects, GraphicsSettings, iter_fields
from clfx.config.options import CLUSTER_OPTIONS, DEPRECATED_IO, IO_OPTIONS, ClusterOptions, IoOptions
from clfx.config.toml import config_toml, read_config_file
from clfx.custom_effects import CustomEffect
from clfx.errors import SettingsError, did_you_mean, shown
from clfx.presets import get_preset

log = logging.getLogger(__name__)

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
            layers.apply_doc(read_config_file(path), str(path))
            files.append(str(path))
    layers.apply_env(os.environ if env is None else env)
    if explicit:
        layers.apply_doc(read_config_file(Path(explicit)), explicit)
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

"""The options the commands share, and what the command line gives the configuration: :func:`flags_of` turns
the parsed flags into the top layer of :func:`clfx.config.load_config` (nothing else layers them)."""
from __future__ import annotations

import dataclasses
import enum
from typing import Any

import click
import cloup

from clfx.config import CLUSTER_OPTIONS, IO_OPTIONS, ClusterOptions, Flags, IoOptions, load_config
from clfx.config.fields import kind_of
from clfx.errors import SettingsError
from clfx.presets import PRESETS as RENDERER_PRESETS
from clfx.settings import QUALITY_PRESETS, Effects, flag_specs, group_of

#: section titles of the settings flags in --help, in order ("Passes" for the pass groups)
_SECTIONS = {"Grading": "Colour: grading", "Colour management": "Colour: management and OCIO",
             "General": "Passes: general"}


def _setting_option(dotted: str, flag: str, f) -> Any:
    """One option of a GraphicsSettings field (``--bloom/--no-bloom``, ``--ssao-radius``, ``--tonemap``)."""
    param = "set__" + dotted.replace(".", "__")
    unit = f.metadata.get("unit")
    help_text = f"{f.metadata.get('doc', '')}{f' [{unit}]' if unit else ''} (setting {dotted})"
    default, kind = f.default, f.metadata.get("kind")
    if isinstance(default, bool):
        return click.option(f"--{flag}/--no-{flag}", param, default=None, help=help_text)
    if isinstance(default, enum.Enum):
        return click.option(f"--{flag}", param, type=click.Choice([m.value for m in type(default)],
                                                                  case_sensitive=False), default=None, help=help_text)
    if kind == "choice":
        return click.option(f"--{flag}", param, type=click.Choice([str(c) for c in f.metadata["choices"]],
                                                                  case_sensitive=False), default=None, help=help_text)
    metavar = {"color": "R,G,B,A", "ids": "ID,ID,...", "names": "NAME[,NAME...]"}.get(kind)
    if metavar or kind in ("str", "optstr"):
        return click.option(f"--{flag}", param, metavar=metavar, type=str, default=None, help=help_text)
    kind_type = int if isinstance(default, int) else float
    return click.option(f"--{flag}", param, type=kind_type, default=None, help=help_text)


def settings_options(fn):
    """The settings flags in --help sections by pass (one option per setting), then the config flags."""
    groups: dict[str, list] = {}
    for dotted, flag, f in flag_specs():
        if f.metadata.get("kind") != "custom":  # --effect / --effect-param below
            label = group_of(dotted)
            groups.setdefault(_SECTIONS.get(label, f"Passes: {label}"), []).append(_setting_option(dotted, flag, f))
    groups["Colour: management and OCIO"].append(click.option(
        "--look", "looks", multiple=True, metavar="NAME",
        help=f"an effects look ({', '.join(Effects.LOOKS)}) or an OCIO look of the config (with --display/--view); "
             f"repeatable"))
    groups["Passes: Effects"] += [
        click.option("--effect", "effect_paths", multiple=True, metavar="FILE.cl",
                     help="a custom effect kernel (see docs/effects.md); repeatable, applied in order"),
        click.option("--effect-param", "effect_params", multiple=True, metavar="[EFFECT.]NAME=VALUE",
                     help="a custom effect's parameter (EFFECT. is needed when there are several effects)")]
    fn = cloup.option_group(
        "Configuration",
        click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                     help="settings file (TOML: [graphics], [io], [cluster]), above ./clfx.toml and CLFX_*"),
        click.option("--quality", "quality", type=click.Choice(list(QUALITY_PRESETS), case_sensitive=False),
                     default=None, help="quality preset: sample and step counts, half-resolution options, and which "
                     "passes are on (low: SSAO, SSGI, SSR and bloom off; medium and high switch SSAO and bloom on, so "
                     "a frame then needs a camera); applied after the config layers, before the other flags"),
        click.option("--set", "set_values", multiple=True, metavar="KEY=VALUE",
                     help="set any setting by its dotted name, e.g. color_grading.exposure=0.5"),
    )(fn)
    # shown in this order (a group decorated later is listed earlier)
    order = [f"Passes: {label}" for label in ("SSAO", "SSGI", "SSR", "Bloom", "Depth of field", "Effects", "Outline")]
    order += ["Passes: general", "Colour: grading", "Colour: management and OCIO"]
    for title in reversed(order + [t for t in groups if t not in order]):
        if title in groups:
            fn = cloup.option_group(title, *groups[title])(fn)
    return fn


def quality_alias(fn):
    """``--preset low|medium|high`` kept on demo/graph/settings/config as the old name of ``--quality``."""
    return click.option("--preset", "old_quality", type=click.Choice(list(QUALITY_PRESETS), case_sensitive=False),
                        default=None, hidden=True)(fn)


#: the [io] and [cluster] fields, by name (each is one command-line option of the same name)
_TABLE_FIELDS = {f.name: f for cls in (IoOptions, ClusterOptions) for f in dataclasses.fields(cls)}


def table_option(name: str, help: str, *short: str, metavar: str | None = None, repeatable: bool = False,
                 envvar: str | None = None) -> Any:
    """The option of the [io] or [cluster] field ``name`` (``--name-with-dashes``, parameter ``name``): a flag for a
    boolean, the field's choices, an int field's range, a float field's range; the command line adds only the help
    text and how it is shown (``short`` names, ``metavar``, ``repeatable``, ``envvar``). Every value is checked
    again when the configuration is merged, so a file, the environment and a flag meet the same rules."""
    f = _TABLE_FIELDS[name]
    kind, lo, hi = kind_of(f), f.metadata.get("lo"), f.metadata.get("hi")
    kw: dict[str, Any] = {"help": help}
    if kind == "bool" and f.default is True:  # on unless turned off: --name/--no-name
        return click.option(f"--{name.replace('_', '-')}/--no-{name.replace('_', '-')}", *short, name, default=None,
                            help=help)
    if kind == "bool":
        kw["is_flag"] = True
    elif kind == "choice":
        kw["type"] = click.Choice([str(c) for c in f.metadata["choices"]])
    elif kind in ("int", "optint"):
        kw["type"] = click.IntRange(lo, hi) if lo is not None or hi is not None else int
    elif kind in ("float", "optfloat"):
        kw["type"] = click.FloatRange(lo, hi) if lo is not None or hi is not None else float
    if repeatable:
        kw["multiple"] = True
    else:
        kw["default"] = None
    if metavar:
        kw["metavar"] = metavar
    if envvar:
        kw["envvar"] = envvar
    return click.option(f"--{name.replace('_', '-')}", *short, name, **kw)


bits_option = table_option("bits", "output bit depth (default: 8 for PNG/JPEG/TIFF, half for EXR)")
max_memory_option = table_option(
    "max_memory", "most memory the graph may take, e.g. 4GiB or 512MB (also [io] max_memory); default: the device's, "
    "and on a CPU device what the host has available", metavar="SIZE")
max_pixels_option = table_option(
    "max_pixels", "refuse input images whose display or data window holds more pixels (a size bomb), from the "
    "header, before reading; also [io] max_pixels; 0: no cap; default 134217728 (2^27, 16384x8192)",
    metavar="N|WxH")
device_option = table_option(
    "device", "OpenCL device: P:D index, gpu/cpu, or a name/vendor/version substring (env CLFX_DEVICE); default: a "
    "GPU, else Intel's or PoCL's CPU runtime", "-d", envvar="CLFX_DEVICE")


def renderer_option(fn, with_quality: bool = True):
    choices = list(RENDERER_PRESETS) + (list(QUALITY_PRESETS) if with_quality else [])
    return click.option("--preset", "preset", type=click.Choice(choices), default=None,
                        help="renderer conventions: " + "; ".join(f"{k}: {v.description}" for k, v in
                                                               RENDERER_PRESETS.items())
                        + (" (low/medium/high: the quality presets, as --quality)" if with_quality else ""))(fn)


def flags_of(kwargs: dict[str, Any]) -> Flags:
    """The command line's layer from a command's parsed parameters: per-setting flags (``set__*``), the config
    flags, and every parameter named like an [io] or [cluster] option. ``kwargs`` is emptied of what it used."""
    settings = {}
    for key in [k for k in kwargs if k.startswith("set__")]:
        dotted, value = key[len("set__"):].replace("__", "."), kwargs.pop(key)
        if isinstance(value, str) and dotted.endswith("outline_color"):
            try:
                value = tuple(float(v) for v in value.split(","))
            except ValueError:
                raise SettingsError(f"--outline-color needs R,G,B,A numbers; got {value!r}") from None
        settings[dotted] = value
    io = {k: kwargs.pop(k) for k in IO_OPTIONS if k in kwargs}
    cluster = {k: kwargs.pop(k) for k in CLUSTER_OPTIONS if k in kwargs}
    if io.get("aov"):
        io["aov"] = ",".join(io["aov"])  # repeatable, each a comma list
    else:
        io.pop("aov", None)
    for key in ("skip_missing", "skip_existing", "keep_going", "linear", "fail_fast", "keep_overscan"):
        for table in (io, cluster):
            if table.get(key) is False:
                table[key] = None  # a flag not given (is_flag with default None reads False on some clicks)
    quality = kwargs.pop("quality", None) or kwargs.pop("old_quality", None)
    kwargs.pop("old_quality", None)
    return Flags(quality=quality, looks=tuple(kwargs.pop("looks", ()) or ()), settings=settings,
                 set_values=tuple(kwargs.pop("set_values", ()) or ()),
                 effect_paths=tuple(kwargs.pop("effect_paths", ()) or ()),
                 effect_params=tuple(kwargs.pop("effect_params", ()) or ()), io=io, cluster=cluster)


def load(kwargs: dict[str, Any], base=None):
    """The merged configuration of a command: every layer once, its flags on top (``kwargs`` holds them);
    ``base``: the command's own defaults under every layer."""
    return load_config(kwargs.pop("config_path", None), flags=flags_of(kwargs), base=base)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SettingsError(f"--size must look like 1280x720; got {text!r}") from None
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise SettingsError(f"--size must be between 1x1 and 16384x16384; got {text!r}")
    return w, h

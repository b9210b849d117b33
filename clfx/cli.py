"""The ``clfx`` command line: demo, process, graph, devices, info, settings.

Exit codes: 0 ok; 1 failed (bad input, unreadable file, I/O); 2 usage (bad flag or setting); 3 some frames
skipped (missing input, --skip-missing); 4 no usable OpenCL device; 5 device error (kernel build failure, out of
memory, OpenCL error); 130 interrupted (SIGINT, Ctrl-C); 143 stopped by SIGTERM. After 130/143 every file
under its final name is complete and no temporary is left.
Errors are one line on stderr (``-v`` adds the traceback); logs go to stderr, never stdout.
"""
from __future__ import annotations

import enum
import functools
import json
import logging
import os
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import click

from clfx import __version__
from clfx.errors import (EXIT_FAILED, EXIT_SIGINT, EXIT_SIGTERM, ClfxError, InputError, Interrupted, SettingsError,
                         exit_code_for, one_line, printable)
from clfx.presets import PRESETS as RENDERER_PRESETS
from clfx.settings import QUALITY_PRESETS, Effects, GraphicsSettings, TonemapAlgorithm, describe, flag_specs, tomllib

log = logging.getLogger("clfx")

EXIT_CODES_HELP = (
    "Exit codes: 0 ok, 1 failed (input or I/O), 2 usage, 3 some frames skipped (missing input), "
    "4 no usable OpenCL device, 5 device error (kernel build, out of memory), 130 interrupted (Ctrl-C), "
    "143 stopped by SIGTERM."
)


# ---------------------------------------------------------------------------------------------------
# settings flags, generated from GraphicsSettings' fields
# ---------------------------------------------------------------------------------------------------
def settings_options(fn):
    """Add one option per setting (``--bloom/--no-bloom``, ``--ssao-radius``, ``--tonemap``...)."""
    for dotted, flag, f in reversed(flag_specs()):
        if f.metadata.get("kind") == "custom":
            continue  # --effect / --effect-param below
        param = "set__" + dotted.replace(".", "__")
        doc = f.metadata.get("doc", "")
        unit = f.metadata.get("unit")
        help_text = f"{doc}{f' [{unit}]' if unit else ''} (setting {dotted})"
        default = f.default
        if isinstance(default, bool):
            opt = click.option(f"--{flag}/--no-{flag}", param, default=None, help=help_text)
        elif isinstance(default, enum.Enum):
            choices = [m.value for m in type(default)]
            opt = click.option(f"--{flag}", param, type=click.Choice(choices, case_sensitive=False), default=None,
                               help=help_text)
        elif f.metadata.get("kind") == "color":
            opt = click.option(f"--{flag}", param, metavar="R,G,B,A", default=None, help=help_text)
        elif f.metadata.get("kind") == "ids":
            opt = click.option(f"--{flag}", param, metavar="ID,ID,...", default=None, help=help_text)
        elif f.metadata.get("kind") in ("str", "optstr"):
            opt = click.option(f"--{flag}", param, type=str, default=None, help=help_text)
        elif isinstance(default, int) and not isinstance(default, bool):
            opt = click.option(f"--{flag}", param, type=int, default=None, help=help_text)
        else:
            opt = click.option(f"--{flag}", param, type=float, default=None, help=help_text)
        fn = opt(fn)
    fn = click.option("--effect", "effect_paths", multiple=True, metavar="FILE.cl",
                      help="a custom effect kernel (see README: Effects); repeatable, applied in order")(fn)
    fn = click.option("--effect-param", "effect_params", multiple=True, metavar="[EFFECT.]NAME=VALUE",
                      help="a custom effect's parameter (EFFECT. is needed when there are several effects)")(fn)
    fn = click.option("--look", "looks", multiple=True, metavar="NAME",
                      help=f"an effects look ({', '.join(Effects.LOOKS)}) or an OCIO look of the config (with "
                           f"--display/--view); repeatable")(fn)
    fn = click.option("--set", "set_values", multiple=True, metavar="KEY=VALUE",
                      help="set any setting by its dotted name, e.g. color_grading.exposure=0.5")(fn)
    fn = click.option("--quality", "quality", type=click.Choice(list(QUALITY_PRESETS), case_sensitive=False),
                      default=None, help="quality preset: sample and step counts, half-resolution options, and "
                      "which passes are on (low: SSAO, SSGI, SSR and bloom off; medium and high switch SSAO and bloom "
                      "on, so a frame then needs a camera); applied after the config layers, before the other flags")(fn)
    fn = click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                      help="settings file (TOML with a [graphics] table)")(fn)
    return fn


def build_settings(config_path: str | None, preset: str | None, set_values: tuple[str, ...],
                   kwargs: dict[str, Any], config=None) -> GraphicsSettings:
    """Config layers (clfx.config: user, ./clfx.toml, CLFX_*, --config) < --quality < --look < per-setting flags
    and --set; then --effect/--effect-param."""
    from clfx.config import load_config

    s = (config or load_config(config_path)).settings
    preset = kwargs.pop("quality", None) or preset
    if preset:
        QUALITY_PRESETS[preset.lower()](s)
    ocio_looks = []
    for look in kwargs.pop("looks", ()) or ():
        if look in Effects.LOOKS:
            s.effects.look(look)
        else:
            ocio_looks.append(look)
    effect_paths = kwargs.pop("effect_paths", ()) or ()
    effect_params = kwargs.pop("effect_params", ()) or ()
    for key in list(kwargs):
        if not key.startswith("set__"):
            continue
        value = kwargs.pop(key)
        if value is None:
            continue
        dotted = key[len("set__"):].replace("__", ".")
        if isinstance(value, str) and dotted.endswith("outline_color"):
            try:
                value = tuple(float(v) for v in value.split(","))
            except ValueError:
                raise SettingsError(f"--outline-color needs R,G,B,A numbers; got {value!r}") from None
        s.set_path(dotted, value)
    for item in set_values:
        if "=" not in item:
            raise SettingsError(f"--set needs KEY=VALUE; got {item!r}")
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        s.set_path(key.strip(), value)
    _apply_custom_effects(s, effect_paths, effect_params)
    if ocio_looks:
        _set_ocio_looks(s, ocio_looks)
    return s.validate()


def _set_ocio_looks(s: GraphicsSettings, looks: list[str]) -> None:
    """--look names that are no effects look: OCIO looks of the config (checked now, with a did-you-mean)."""
    from clfx.color import did_you_mean, load_config

    known = [lk.getName() for lk in load_config(s.color_management.config).getLooks()]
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
    from clfx.passes.effects import CustomEffect

    specs = [dict(spec) for spec in s.effects.custom] + [{"path": p, "params": {}} for p in paths]
    effects = [CustomEffect.from_spec(spec) for spec in specs]
    for item in params:
        if "=" not in item:
            raise SettingsError(f"--effect-param needs [EFFECT.]NAME=VALUE; got {item!r}")
        key, raw = item.split("=", 1)
        target, name = (key.split(".", 1) if "." in key else (None, key))
        if target is None:
            if len(effects) != 1:
                raise SettingsError(f"--effect-param {item!r}: with {len(effects)} custom effects, write "
                                    f"EFFECT.NAME=VALUE (effects: {', '.join(e.name for e in effects) or 'none'})")
            k = 0
        else:
            matches = [k for k, e in enumerate(effects) if e.name == target]
            if not matches:
                raise SettingsError(f"--effect-param {item!r}: no custom effect named {target!r} "
                                    f"(effects: {', '.join(e.name for e in effects) or 'none'})")
            k = matches[0]
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        effects[k].set(name.strip(), value)
        specs[k]["params"][name.strip()] = list(effects[k].values[name.strip()])
    s.effects.custom = tuple(specs)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SettingsError(f"--size must look like 1280x720; got {text!r}") from None
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise SettingsError(f"--size must be between 1x1 and 16384x16384; got {text!r}")
    return w, h


def _device():
    """clfx.device, or a DeviceNotFoundError (exit 4) saying how to get OpenCL when pyopencl is missing."""
    try:
        import clfx.device as device
    except ImportError as exc:
        from clfx.errors import DeviceNotFoundError

        raise DeviceNotFoundError(f"OpenCL is not available ({exc}); install pyopencl and a driver, or PoCL's "
                                  f"CPU driver with `pip install 'clfx[pocl]'`") from None
    return device


def _runtime(device: str | None, max_memory: int | None = None):
    return _device().Runtime.create(device, max_memory)


def _runtime_writing(output: str, device: str | None, max_memory: int | None):
    """The runtime of a command that writes ``output``, once the temporaries that stopped runs left in its
    folder are gone (``clfx process`` does this per output folder in ``prepare_output_folders``)."""
    from clfx.files import remove_stale_temporaries

    remove_stale_temporaries(Path(output).parent)
    return _runtime(device, max_memory)


def _metadata(settings: GraphicsSettings, runtime=None, linear: bool = False) -> dict:
    """Output metadata: clfx version, settings, a hash of the kernel sources, the colour management used, and
    the device when known (``clfx process`` adds the device and frame per frame)."""
    meta: dict = {
        "Software": f"clfx {__version__}",
        "clfx:settings": json.dumps(settings.to_dict(), sort_keys=True),
        "clfx:kernels": _kernel_hash(),
    }
    meta.update(_color_metadata(settings, linear))
    if runtime is not None:
        meta["clfx:device"] = runtime.info.short()
    return meta


def _color_metadata(settings: GraphicsSettings, linear: bool) -> dict:
    """What colour the output holds: the input and working spaces, and the OCIO config, display, view and
    look (or the LUT file, or the analytic tonemap); a scene-linear output gets its colour space and EXR
    chromaticities."""
    from clfx import color

    cm, g = settings.color_management, settings.color_grading
    meta: dict = {"clfx:working_space": cm.working_space}
    if cm.input_colorspace:
        meta["clfx:input_colorspace"] = cm.input_colorspace
    if linear:
        cfg = color.load_config(cm.config)
        meta["colorspace"] = color.resolve_space(cfg, cm.working_space, "working space")
        chrom = color.chromaticities_of(cm.working_space)
        if chrom is not None:
            meta["chromaticities"] = tuple(float(v) for v in chrom)
        return meta
    if cm.uses_view:
        cfg = color.load_config(cm.config)
        d, v, lk = color.resolve_view(cfg, cm.display, cm.view, cm.look)
        meta.update({"clfx:ocio_config": color.config_name(cm.config), "clfx:display": d, "clfx:view": v})
        if lk:
            meta["clfx:look"] = lk
        view_space = cfg.getDisplayViewColorSpaceName(d, v)
        if view_space == "<USE_DISPLAY_NAME>":  # OCIO's placeholder for "the space named like the display"
            view_space = d
        if view_space:
            meta["colorspace"] = view_space
    elif g.tonemap_algorithm is TonemapAlgorithm.Lut:
        meta["clfx:lut"] = str(g.lut_file)
    else:
        meta["clfx:tonemap"] = g.tonemap_algorithm.value
    return meta


def check_color(settings: GraphicsSettings) -> None:
    """Colour-management errors before any frame: an unknown or non-linear input space, an unknown display,
    view or look, a missing config, an unreadable LUT file (each a one-line ColorError)."""
    from clfx.color import load_config
    from clfx.passes.colorspace import ColorSpacePass
    from clfx.passes.postprocess import color_bake

    if settings.color_management.config:  # named on purpose: a missing one fails even when no view uses it
        load_config(settings.color_management.config)
    if settings.color_management.input_colorspace:
        ColorSpacePass(settings).matrix()
    color_bake(settings)


def _declared_colorspace(job) -> str | None:
    """The colour space the first readable colour input of ``job`` declares in its header (None: none)."""
    from clfx.batch import _split_spec, frame_inputs
    from clfx.color import space_from_metadata
    from clfx.io import header_attributes

    for f in job.frame_numbers()[:50]:
        specs = frame_inputs(job, f)
        paths = [p for r, p in map(_split_spec, specs) if r in (None, "color", "colour")]
        if not paths or not Path(paths[0]).is_file():
            continue
        try:
            return space_from_metadata(header_attributes(paths[0]))
        except InputError:
            return None  # the reader reports an unreadable file with its own message
    return None


class _PrintableFormatter(logging.Formatter):
    """Log lines with control characters escaped (a file name may hold an escape sequence); newlines kept for
    -v tracebacks."""

    def format(self, record: logging.LogRecord) -> str:
        from clfx.errors import printable

        return "\n".join(printable(line) for line in super().format(record).split("\n"))


def _bits_option(fn):
    return click.option("--bits", type=click.Choice(["8", "16", "half", "float"]), default=None,
                        help="output bit depth (default: 8 for PNG/JPEG/TIFF, half for EXR)")(fn)


def _max_memory_option(fn):
    return click.option("--max-memory", "max_memory", default=None, metavar="SIZE",
                        help="most memory the graph may take, e.g. 4GiB or 512MB (also [io] max_memory); default: the "
                             "device's, and on a CPU device what the host has available")(fn)


def _max_pixels_option(fn):
    return click.option("--max-pixels", "max_pixels", default=None, metavar="N|WxH",
                        help="refuse input images whose display or data window holds more pixels (a size bomb), "
                             "from the header, before reading; also [io] max_pixels; 0: no cap; default 134217728 "
                             "(2^27, 16384x8192)")(fn)


def _read_limits(max_pixels, max_memory: int | None, io: dict | None = None):
    """The :class:`~clfx.limits.ReadLimits` of a command: --max-pixels (or [io] max_pixels) and the memory budget."""
    from clfx.limits import DEFAULT_MAX_PIXELS, ReadLimits, parse_max_pixels

    value = max_pixels if max_pixels is not None else (io or {}).get("max_pixels")
    return ReadLimits(DEFAULT_MAX_PIXELS if value is None else parse_max_pixels(value), max_memory)


def _max_memory(value, io: dict | None = None) -> int | None:
    from clfx.config import parse_memory_size

    value = value if value is not None else (io or {}).get("max_memory")
    return None if value is None else parse_memory_size(value)


def _device_option(fn):
    return click.option("--device", "-d", default=None, envvar="CLFX_DEVICE",
                        help="OpenCL device: P:D index, gpu/cpu, or a name/vendor/version substring "
                             "(env CLFX_DEVICE); default: a GPU, else PoCL CPU")(fn)


def _quality_alias(fn):
    """``--preset low|medium|high`` kept on demo/graph/settings as the old name of ``--quality``."""
    return click.option("--preset", "preset", type=click.Choice(list(QUALITY_PRESETS), case_sensitive=False),
                        default=None, hidden=True)(fn)


def _bits_value(bits: str | None):
    return None if bits is None else (int(bits) if bits.isdigit() else bits)


# ---------------------------------------------------------------------------------------------------
# commands
# ---------------------------------------------------------------------------------------------------
@click.group(help="clfx: GPU post-processing of rendered frames (OpenCL). " + EXIT_CODES_HELP)
@click.version_option(__version__, prog_name="clfx")
@click.option("-v", "--verbose", count=True, help="more detail (-vv for debug); errors show tracebacks")
@click.option("-q", "--quiet", is_flag=True, help="only warnings and errors")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else (logging.DEBUG if verbose > 1 else logging.INFO)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_PrintableFormatter("clfx: %(message)s"))
    logging.basicConfig(level=level, handlers=[handler], force=True)
    # a library's Python warning (numpy's RuntimeWarning...) is not clfx's message: only with -vv, as debug
    logging.captureWarnings(True)
    logging.getLogger("py.warnings").setLevel(logging.DEBUG if verbose > 1 else logging.CRITICAL)
    # Dask's own INFO lines (scheduler and worker life) only with -vv
    logging.getLogger("distributed").setLevel(level if verbose > 1 else max(level, logging.WARNING))
    ctx.obj = {"verbose": verbose}


@cli.command(help="Render the built-in demo scene and post-process it into an image.")
@click.option("-o", "--output", default="demo.png", show_default=True, help="output image (.png .jpg .tif .exr)")
@click.option("--size", default="1280x720", show_default=True, help="frame size WxH")
@click.option("--frame", type=int, default=0, show_default=True, help="frame number (seeds noise and dither)")
@click.option("--aov", "aovs", multiple=True, help="also write a G-buffer channel (scene_color, depth, normals, "
              "selection_mask, object_id, reflectivity, albedo) or an intermediate of an enabled pass (ssao_raw, "
              "ssao, ssgi_raw, ssgi, ssr_raw, ssr, coc, bloom, bloom_mip0..N, bloom_up1..), next to the output as "
              "NAME.exr; repeatable")
@click.option("--floor-reflectivity", type=click.FloatRange(0.0, 1.0), default=0.5, show_default=True,
              help="how strongly the demo floor mixes in SSR reflections (0 = matte)")
@_bits_option
@_max_memory_option
@_device_option
@settings_options
@_quality_alias
def demo(output: str, size: str, frame: int, aovs: tuple[str, ...], floor_reflectivity: float, bits: str | None,
         max_memory, device: str | None, config_path, preset, set_values, **kwargs) -> None:
    from clfx.io import check_output_path, write_image

    from clfx.config import load_config

    cfg = load_config(config_path)
    settings = build_settings(config_path, preset, set_values, kwargs, config=cfg)
    w, h = parse_size(size)
    bitdepth = check_output_path(output, _bits_value(bits))
    check_color(settings)
    valid = _demo_aovs(settings, w, h)
    for a in aovs:
        if a not in valid:
            raise SettingsError(f"--aov {a!r} is not a G-buffer channel or an intermediate of an enabled pass; "
                                f"choose from {', '.join(valid)}")
    rt = _runtime_writing(output, device, _max_memory(max_memory, cfg.io))
    from clfx.pipeline import FrameProcessor

    proc = FrameProcessor(rt, settings, dither_bits=8 if bitdepth == 8 else 0, floor_reflectivity=floor_reflectivity)
    t0 = time.perf_counter()
    res = proc.demo(w, h, frame=frame, capture=tuple(aovs))
    write_image(output, res.image, bitdepth, _metadata(settings, rt), alpha=res.alpha)
    for a in aovs:  # named like clfx process --aov-files separate: OUT.AOV.exr beside the output
        write_image(f"{Path(output).with_suffix('')}.{a}.exr", res.intermediates[a], "float")
    times = ", ".join(f"{k} {v:.2f} ms" for k, v in res.pass_times_ms.items())
    log.info("wrote %s (%dx%d) in %.2f s; device time: %s", output, w, h, time.perf_counter() - t0, times)


@cli.command(help="Ray trace a reference of the demo scene: ao (Cycles' AO pass), dof (thin lens, from the "
             "--dof-* lens settings), dof_ao (the AO pass through that lens, sky 0: what Cycles renders with depth of "
             "field on), reflections (mirror radiance; alpha = a screen-space march could find it) or gi "
             "(one-bounce diffuse indirect light E; indirect = albedo * E). EXR outputs hold the values; PNG/TIFF "
             "hold them clamped (dof: tonemapped and encoded by the PostProcess settings).")
@click.argument("mode", type=click.Choice(["ao", "dof", "dof_ao", "reflections", "gi"]))
@click.option("-o", "--output", required=True, help="output image (.exr keeps the values; .png .tif .jpg)")
@click.option("--size", default="640x360", show_default=True, help="frame size WxH")
@click.option("--spp", type=click.IntRange(1, 1 << 20), default=None,
              help="samples per pixel (default: ao/dof/gi 512, dof_ao 2048, reflections 1)")
@click.option("--ao-distance", type=click.FloatRange(min=0.0, min_open=True), default=1.0, show_default=True,
              help="AO ray length [m] (Cycles: AO distance)")
@click.option("--seed", type=int, default=0, show_default=True, help="sampling seed (same seed, same image)")
@_bits_option
@_max_memory_option
@_device_option
@settings_options
def reference(mode: str, output: str, size: str, spp: int | None, ao_distance: float, seed: int, bits: str | None,
              max_memory, device: str | None, config_path, set_values, **kwargs) -> None:
    from clfx.graph import RenderGraph
    from clfx.io import check_output_path, write_image
    from clfx.passes.postprocess import PostProcessPass
    from clfx.passes.reference import ReferencePass

    from clfx.config import load_config

    cfg = load_config(config_path)
    settings = build_settings(config_path, None, set_values, kwargs, config=cfg)
    w, h = parse_size(size)
    is_exr = Path(output).suffix.lower() == ".exr"
    bitdepth = check_output_path(output, _bits_value(bits) if bits else ("float" if is_exr else None))
    graph = RenderGraph()
    ref = graph.add_pass(ReferencePass(mode, settings, spp=spp, ao_distance=ao_distance, seed=seed))
    name = ref.output
    if mode == "dof" and not is_exr:
        graph.add_pass(PostProcessPass(settings, dither_bits=8 if bitdepth == 8 else 0))
        name = "output"
    graph.add_output(name)
    rt = _runtime_writing(output, device, _max_memory(max_memory, cfg.io))
    t0 = time.perf_counter()
    compiled = graph.compile(rt, w, h)
    image = compiled.execute()[name]
    if not is_exr and name == "reference":
        import numpy as np

        image = np.clip(image, 0.0, 1.0)
        image[..., 3] = 1.0
    meta = dict(_metadata(settings, rt), **{"clfx:reference": mode, "clfx:spp": str(ref.spp), "clfx:seed": str(seed)})
    write_image(output, image, bitdepth, meta, alpha="unassociated" if name == "output" else "associated")
    log.info("wrote %s reference %s (%dx%d, %d spp) in %.2f s", mode, output, w, h, ref.spp, time.perf_counter() - t0)


def _demo_aovs(settings: GraphicsSettings, w: int, h: int) -> list[str]:
    """What ``--aov`` may name on the demo chain: every resource of its plan except the display output."""
    from clfx.graph import RenderGraph
    from clfx.passes.configure import configure_render_graph

    plan = configure_render_graph(RenderGraph(), settings, source="demo").plan(w, h)
    return [n for n in plan.resource_names() if n != "output"]


@cli.command(help="Post-process G-buffer frames or sequences into finished frames. Inputs may be tagged with a "
             "role (color=beauty.exr depth=z.exr normals=n.exr mask=sel.png ids=id.exr); untagged files are searched "
             "by channel name. Paths may hold a frame token (%04d, ####, @@@@) with --frames. Exit codes: 0 ok, "
             "1 a frame failed, 2 usage, 3 some frames skipped (missing input), 4 no device, 5 device error.")
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", required=True, help="output image or pattern (.png .jpg .tif .exr), e.g. out.%04d.png")
@click.option("--frames", "frames_spec", default=None, help="frame range: 1001-1100, 1-100x2, 3,4,10-20")
@click.option("--hash-style", type=click.Choice(["nuke", "blender", "oiio"]), default=None,
              help="what # means: nuke/blender one digit per # (#### = 4 digits; default), oiio 4 digits per #")
@click.option("--skip-missing", is_flag=True, default=None, help="skip frames whose input is missing (exit 3)")
@click.option("--skip-existing", is_flag=True, default=None, help="leave frames whose output exists (resume a run)")
@click.option("--keep-going", is_flag=True, default=None, help="after a failed frame, go on with the others")
@click.option("--preset", "renderer", type=click.Choice(list(RENDERER_PRESETS) + list(QUALITY_PRESETS)), default=None,
              help="renderer conventions: " + "; ".join(f"{k}: {v.description}" for k, v in RENDERER_PRESETS.items())
              + " (low/medium/high: the quality presets, as --quality)")
@click.option("--camera", "camera_path", default=None,
              help="camera JSON sidecar, one for the shot or a pattern per frame (cam_%04d.json)")
@click.option("--fov", type=float, default=None, help="vertical field of view in degrees")
@click.option("--focal-length", type=float, default=None, help="focal length in mm (with --sensor)")
@click.option("--sensor", default=None, help="sensor size in mm: one number (along --sensor-fit) or WxH")
@click.option("--sensor-fit", type=click.Choice(["auto", "horizontal", "vertical"]), default="auto",
              show_default=True, help="which image side the sensor size spans (auto = the larger)")
@click.option("--color", "color_ch", default=None, help="colour layer name, e.g. ViewLayer.Combined")
@click.option("--depth", "depth_ch", default=None, help="depth channel name, e.g. ViewLayer.Depth.Z")
@click.option("--depth-meaning", type=click.Choice(["axial", "distance", "inverse"]), default=None,
              help="what depth holds: axial z (default), distance from the camera, or 1/Z (Nuke)")
@click.option("--normals", "normals_ch", default=None, help="normals layer name, e.g. ViewLayer.Normal")
@click.option("--mask", "mask_ch", default=None, help="selection mask channel name")
@click.option("--reflectivity", "refl_ch", default=None,
              help="per-pixel SSR strength channel (a roughness channel is used as 1 - roughness)")
@click.option("--albedo", "albedo_ch", default=None, help="albedo layer that multiplies SSGI light, e.g. ViewLayer.DiffCol")
@click.option("--ids", "ids_ch", default=None, help="object-id channel for --outline --select, e.g. ViewLayer.IndexOB")
@click.option("--normals-space", type=click.Choice(["auto", "view", "world"]), default=None,
              help="space of the normal channel (auto: Blender *.Normal and Arnold N are world, others view)")
@click.option("--nonfinite", type=click.Choice(["error", "repair"]), default=None,
              help="NaN/Inf in colour: fail (default), or replace (NaN, -Inf -> 0; +Inf -> 65504)")
@click.option("--frame", type=int, default=0, show_default=True, help="frame number of a single-frame run")
@click.option("--aov", "aovs", multiple=True, help="write intermediates: ssao,bloom,coc,ssr,... (comma list, repeatable)")
@click.option("--aov-files", type=click.Choice(["layers", "separate"]), default=None,
              help="layers: one OUT.aovs.exr with a layer each (default); separate: OUT.NAME.exr each")
@click.option("--contact-sheet", default=None, help="write a labelled grid of the first frame's inputs, AOVs and output")
@click.option("--environment", "environment_path", default=None, metavar="SKY.exr",
              help="lat-long HDR (world +Y up) that SSR reflects where its march finds nothing, e.g. the render's "
                   "world HDRI; turned into view space with the camera")
@click.option("--linear", is_flag=True, default=None, help="scene-linear output (EXR): skip tonemap and display encode")
@click.option("--json", "json_lines", is_flag=True, help="one JSON line per frame on stdout (logs stay on stderr)")
@click.option("--devices", default=None, help="several OpenCL devices: all, or a comma list of selectors (0:0,1:0); "
              "a selector twice gives it two contexts")
@click.option("--scheduler", default=None, metavar="tcp://HOST:8786",
              help="run the frames on this Dask scheduler's workers (also [cluster] scheduler; needs clfx[cluster])")
@click.option("--cluster", "cluster_spec", default=None, metavar="local:N",
              help="run the frames on a Dask LocalCluster of N worker processes on 127.0.0.1")
@click.option("--chunk-size", type=click.IntRange(1, 100000), default=None,
              help="frames per cluster task (default: about 4 chunks a worker, 4 to 50 frames each)")
@click.option("--chunk", "chunk_spec", default=None, metavar="K/N",
              help="process only the K-th of N near-equal parts of the frame range (one render-farm task)")
@click.option("--fail-fast", is_flag=True, default=None,
              help="on a cluster: stop the shot at the first frame that fails on every try")
@click.option("--retries", type=click.IntRange(0, 100), default=None,
              help="on a cluster: tries again for a failed frame (default 2; not for missing inputs)")
@click.option("--chunk-timeout", type=click.FloatRange(min=1.0), default=None, metavar="SECONDS",
              help="on a cluster: a worker that holds chunks but finishes no frame for this long is dropped from the "
                   "run and its chunks go to other workers (default 600; also [cluster] chunk_timeout)")
@click.option("--io-threads", type=click.IntRange(1, 64), default=None, help="decode/encode threads (default 2)")
@click.option("--streams", type=click.IntRange(1, 8), default=None,
              help="contexts per device (default: 2 on GPUs, so uploads overlap compute; 1 on CPUs)")
@_bits_option
@_max_memory_option
@_max_pixels_option
@_device_option
@settings_options
def process(inputs, output, frames_spec, hash_style, skip_missing, skip_existing, keep_going, renderer, camera_path,
            fov, focal_length, sensor, sensor_fit, color_ch, depth_ch, depth_meaning, normals_ch, mask_ch, refl_ch,
            albedo_ch, ids_ch, normals_space, nonfinite, frame, aovs, aov_files, contact_sheet, environment_path, linear,
            json_lines, devices, scheduler, cluster_spec, chunk_size, chunk_spec, fail_fast, retries, chunk_timeout,
            io_threads, streams, bits, max_memory, max_pixels, device, config_path, set_values, **kwargs) -> None:
    from clfx.batch import BatchRunner, Job, check_job, prepare_output_folders, stderr_is_tty
    from clfx.config import load_config
    from clfx.io import check_output_path
    from clfx.presets import get_preset
    from clfx.sequence import parse_frames

    cfg = load_config(config_path)
    io = cfg.io
    pick = lambda flag, key: flag if flag is not None else io.get(key)  # noqa: E731 - CLI over config layers
    renderer = pick(renderer, "preset")
    quality = None
    if renderer in QUALITY_PRESETS:
        quality, renderer = renderer, None
        log.warning("--preset %s is a quality preset; use --quality %s (--preset now names the renderer)", quality,
                    quality)
    settings = build_settings(config_path, quality, set_values, kwargs, config=cfg)
    if not settings.color_management.input_colorspace and io.get("colorspace"):
        settings.color_management.input_colorspace = io["colorspace"]
    preset = get_preset(renderer)
    bits = _bits_value(pick(bits, "bits"))
    linear = bool(pick(linear, "linear"))
    if linear and Path(output).suffix.lower() != ".exr":
        raise SettingsError("--linear writes scene-linear values: the output must be .exr")
    bitdepth = check_output_path(output, bits if bits is not None else ("half" if linear else None), create_folder=True)
    frames = parse_frames(frames_spec) if frames_spec else None
    if chunk_spec:
        from clfx.cluster import parse_chunk, select_chunk

        if frames is None:
            raise SettingsError("--chunk K/N splits a frame range: give --frames too")
        frames = select_chunk(frames, *parse_chunk(chunk_spec))
    cl = cfg.cluster
    scheduler = scheduler or cl.get("scheduler")
    cluster_spec = cluster_spec or cl.get("cluster")
    local_workers = _local_workers(cluster_spec) if cluster_spec else None
    if scheduler and local_workers:
        raise SettingsError("give --scheduler or --cluster local:N, not both")
    if scheduler or local_workers:
        from clfx.cluster import distributed_module

        distributed_module()  # without Dask: one line that names the extra, before any work
    aov_list = tuple(a.strip() for item in (aovs or io.get("aov") or ()) for a in str(item).split(",") if a.strip())
    dev_spec = pick(devices, "devices")
    if dev_spec:
        dev_list = _device_list(dev_spec)
    else:
        dev_list = (device,)
    cam_path = pick(camera_path, "camera")
    fov = pick(fov, "fov")
    memory_cap = _max_memory(max_memory, io)  # the graph's budget and the decode's
    job = Job(
        inputs=list(inputs), output=output, frames=frames, settings=settings, bits=bitdepth,
        read_options=read_options(settings, preset, color=color_ch, depth=depth_ch, normals=normals_ch, mask=mask_ch,
                                  reflectivity=refl_ch, albedo=albedo_ch, ids=ids_ch,
                                  normals_space=pick(normals_space, "normals_space"), nonfinite=pick(nonfinite, "nonfinite"),
                                  depth_meaning=pick(depth_meaning, "depth_meaning"),
                                  limits=_read_limits(max_pixels, memory_cap, io)),
        aovs=aov_list, aov_mode=pick(aov_files, "aov_files") or "layers", contact_sheet=contact_sheet,
        skip_missing=bool(pick(skip_missing, "skip_missing")), skip_existing=bool(pick(skip_existing, "skip_existing")),
        keep_going=bool(pick(keep_going, "keep_going")), linear_output=linear, devices=dev_list,
        io_threads=int(pick(io_threads, "io_threads") or 2), streams=streams, hash_style=pick(hash_style, "hash_style") or "nuke",
        single_frame_number=frame,
        metadata={}, max_memory=memory_cap,
    )
    env_path = pick(environment_path, "environment")
    check_job(job, cam_path, env_path)
    if not settings.color_management.input_colorspace:
        declared = _declared_colorspace(job)  # the file's own declaration, else the working space
        if declared:
            settings.color_management.input_colorspace = declared
            log.info("input colour space %s (from the file's metadata)", declared)
    check_color(settings)
    job.metadata = _metadata(settings, linear=linear)
    if env_path:
        from clfx.io import read_environment

        job.environment = read_environment(env_path)
    if contact_sheet:
        check_output_path(contact_sheet, create_folder=True)
    _camera_for_job(job, cam_path, fov, focal_length, sensor, sensor_fit)
    n = len(frames) if frames is not None else 1
    bar = None
    if stderr_is_tty() and not json_lines and n > 1 and log.getEffectiveLevel() <= logging.INFO:
        from tqdm import tqdm

        try:
            size = os.get_terminal_size(sys.stderr.fileno())
        except OSError:
            size = os.terminal_size((0, 0))
        # a terminal that reports no size (a pty without one, some CI log viewers) would hide the bar
        bar = tqdm(total=n, unit="frame", file=sys.stderr, ncols=size.columns if size.columns >= 40 else 100,
                   nrows=size.lines if size.lines >= 2 else 24)

    # skipped frames are logged as one line of ranges (every 10 s at most, and at the end), not a line a frame
    skipped: list = []
    last_flush = [time.monotonic()]

    def flush_skipped() -> None:
        last_flush[0] = time.monotonic()
        if not skipped:
            return
        if len(skipped) == 1:
            log.warning("frame %d skipped: %s", skipped[0].frame, skipped[0].error)
        else:
            from clfx.sequence import frame_set_text

            log.warning("%d frames skipped (%s): missing input, e.g. %s", len(skipped),
                        frame_set_text([r.frame for r in skipped]), skipped[0].error)
        skipped.clear()

    def on_result(r) -> None:
        if json_lines:
            click.echo(r.to_json())
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"frame {r.frame} {r.status}")
        if r.status == "skipped":
            skipped.append(r)
            if time.monotonic() - last_flush[0] > 10.0:
                flush_skipped()
            return
        if r.status == "failed":
            if n > 1:  # a single frame's error is the run's one-line error below
                log.error("frame %d failed: %s", r.frame, r.error)
        elif bar is None:
            log.info("frame %d %s -> %s%s", r.frame, r.status, r.output,
                     f" ({r.device}, {r.process_ms:.1f} ms)" if r.status == "ok" else "")

    prepare_output_folders(job)
    try:
        if scheduler or local_workers:
            from clfx.cluster import DEFAULT_CHUNK_TIMEOUT, open_client, run_on_cluster

            client, local = open_client(scheduler, local_workers)
            try:
                report = run_on_cluster(job, client, chunk_size=chunk_size or cl.get("chunk_size"),
                                        retries=int(retries if retries is not None else cl.get("retries") or 0),
                                        fail_fast=bool(fail_fast or cl.get("fail_fast")), on_result=on_result,
                                        chunk_timeout=float(chunk_timeout or cl.get("chunk_timeout")
                                                            or DEFAULT_CHUNK_TIMEOUT))
            finally:
                client.close()
                if local is not None:
                    local.close()
                    prepare_output_folders(job)  # a killed local worker's temporaries (this host's, dead pids)
            log.info("cluster: %d workers, %d chunks of %d frames, %d frames retried", report.workers, report.chunks,
                     report.chunk_size, report.retried)
        else:
            _device()  # a clear error (exit 4) before any work when OpenCL is missing
            report = BatchRunner(job, on_result).run()
    finally:
        flush_skipped()
    if bar is not None:
        bar.close()
    first = next((r for r in report.results if r.status == "failed"), None)
    if report.exit_code and first is not None and n == 1 and first.exc is not None:
        raise first.exc  # one frame: its own error, message and exit code, and no summary of one frame
    log.info("%s", run_summary(report))
    if report.exit_code:
        sys.exit(report.exit_code)


def run_summary(report) -> str:
    """The last line of a run: frames by outcome and the time ("1 frame", "24 frames"; fps only when a frame was
    written and the run took measurable time)."""
    n = len(report.results)
    parts = [f"{report.count(status)} {words}" for status, words in
             (("ok", "written"), ("exists", "already there"), ("skipped", "skipped"), ("failed", "failed"))]
    rate = f" ({report.fps:.2f} fps)" if report.count("ok") and report.seconds >= 0.005 else ""
    return f"{n} frame{'' if n == 1 else 's'}: {', '.join(parts)} in {report.seconds:.2f} s{rate}"


@cli.command(context_settings={"ignore_unknown_options": True, "allow_extra_args": True},
             help="Print a render farm's task list for a shot as JSON: one task per chunk, with its frame range and "
                  "the exact `clfx process` command to run. Give the process arguments after `--`, with --frames: "
                  "clfx farm --chunk-size 10 -- shot.%04d.exr -o out.%04d.png --frames 1001-1100 --ssao")
@click.option("--chunk-size", type=click.IntRange(1, 1000000), default=None, help="frames per task (default 10)")
@click.option("--tasks", type=click.IntRange(1, 1000000), default=None,
              help="split the range into this many near-equal tasks instead (the --chunk K/N split)")
@click.argument("process_args", nargs=-1, type=click.UNPROCESSED)
def farm(chunk_size: int | None, tasks: int | None, process_args: tuple[str, ...]) -> None:
    import shlex

    from clfx.cluster import farm_chunks
    from clfx.sequence import frame_set_text, parse_frames

    if chunk_size and tasks:
        raise SettingsError("give --chunk-size or --tasks, not both")
    args = list(process_args)
    try:
        params = process.make_context("process", list(args), resilient_parsing=False).params
    except click.exceptions.Exit:
        return
    if not params.get("frames_spec"):
        raise SettingsError("clfx farm needs a frame range in the process arguments: --frames 1001-1100")
    if params.get("chunk_spec") or params.get("scheduler") or params.get("cluster_spec"):
        raise SettingsError("the process arguments of clfx farm must not hold --chunk, --scheduler or --cluster")
    base: list[str] = []
    skip = False
    for a in args:  # the arguments without --frames (each task gets its own)
        if skip:
            skip = False
        elif a == "--frames":
            skip = True
        elif not a.startswith("--frames="):
            base.append(a)
    frames = parse_frames(params["frames_spec"])
    out = []
    for k, chunk in enumerate(farm_chunks(frames, chunk_size, tasks), 1):
        spec = frame_set_text(chunk)
        cmd = ["clfx", "process", *base, "--frames", spec]
        out.append({"task": k, "frames": spec, "first": chunk[0], "last": chunk[-1], "count": len(chunk),
                    "command": cmd, "shell": shlex.join(cmd)})
    click.echo(json.dumps({"frames": len(frames), "tasks": out}, indent=1))


def _local_workers(spec: str) -> int:
    """``local:N`` -> N."""
    kind, _, n = str(spec).partition(":")
    if kind != "local" or not n.isdigit() or not 1 <= int(n) <= 256:
        raise SettingsError(f"--cluster must be local:N with N worker processes (1-256); got {spec!r}")
    return int(n)


def _device_list(spec) -> tuple[str, ...]:
    list_devices = _device().list_devices

    if isinstance(spec, (list, tuple)):
        spec = ",".join(str(s) for s in spec)
    if str(spec).strip().lower() == "all":
        # every real device: a simulator (Oclgrind, which the test extra installs) is named, never "all"
        infos = [i for i in list_devices() if not i.is_oclgrind]
        if not infos:
            from clfx.errors import DeviceNotFoundError

            raise DeviceNotFoundError("no OpenCL device found (simulators such as Oclgrind are not counted in "
                                      "'all': name one to use it)")
        return tuple(i.selector for i in infos)
    return tuple(s.strip() for s in str(spec).split(",") if s.strip())


def _kernel_hash() -> str:
    """A short hash of every shipped kernel source (recorded in the output metadata)."""
    import hashlib

    h = hashlib.sha256()
    kdir = Path(__file__).parent / "kernels"
    for p in sorted(kdir.glob("*")):
        if p.suffix in (".cl", ".h"):
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _camera_for_job(job, camera_path, fov, focal_length, sensor, sensor_fit) -> None:
    from clfx.camera import Camera
    from clfx.sequence import has_frame_token

    if camera_path:
        if has_frame_token(camera_path):
            job.camera_pattern = camera_path
        else:
            job.camera_builder = functools.partial(Camera.from_json, camera_path)  # picklable (clusters)
        return
    if fov is not None:
        job.camera_builder = functools.partial(Camera.from_fov, fov_y_deg=fov)
        return
    if focal_length is not None:
        if sensor is None:
            raise SettingsError("--focal-length needs --sensor (mm, e.g. 36 or 36x24)")
        try:
            parts = [float(v) for v in sensor.lower().split("x")]
        except ValueError:
            raise SettingsError(f"--sensor must be a number or WxH in mm; got {sensor!r}") from None
        size = tuple(parts) if len(parts) == 2 else parts[0]
        job.camera_builder = functools.partial(Camera.from_focal_length, focal_mm=focal_length, sensor_mm=size,
                                               fit=sensor_fit)


def required_roles(settings: GraphicsSettings) -> tuple[str, ...]:
    """The G-buffer roles the configured chain cannot run without (from its passes' Read declarations)."""
    from clfx.gbuffer import role_of
    from clfx.passes.configure import required_inputs

    return tuple(role_of(name) for name in required_inputs(settings))


@cli.command(help="Print the planned render graph (plan text, or Graphviz DOT) for the demo chain. Planning "
             "needs no OpenCL; with --device the plan is also bound to that device (memory checked, kernels built).")
@click.option("--dot", is_flag=True, help="print Graphviz DOT instead of text")
@click.option("--size", default="1920x1080", show_default=True, help="frame size WxH")
@click.option("--device", "-d", default=None, help="also bind the plan to this OpenCL device (see clfx devices)")
@settings_options
@_quality_alias
def graph(dot: bool, size: str, device: str | None, config_path, preset, set_values, **kwargs) -> None:
    from clfx.graph import RenderGraph
    from clfx.passes.configure import configure_render_graph

    settings = build_settings(config_path, preset, set_values, kwargs)
    w, h = parse_size(size)
    plan = configure_render_graph(RenderGraph(), settings, source="demo").plan(w, h)
    if device is not None:
        compiled = _runtime(device).load(plan)
        click.echo(compiled.to_dot() if dot else compiled.plan_text())
    else:
        click.echo(plan.to_dot() if dot else plan.plan_text())


@cli.command(help="Tune the chain live in a web page on one frame (FILES, or --demo). Serves 127.0.0.1 on a free "
                  "port and opens the browser; the URL carries the session's token. Needs clfx[tune].")
@click.argument("inputs", nargs=-1)
@click.option("--demo", is_flag=True, help="tune on the built-in demo scene instead of files")
@click.option("--size", default="1280x720", show_default=True, help="demo frame size WxH")
@click.option("--frame", type=int, default=0, show_default=True,
              help="frame number (picks the frame of a sequence pattern; seeds noise and dither)")
@click.option("--camera", "camera_path", default=None, help="camera JSON sidecar")
@click.option("--fov", type=float, default=None, help="vertical field of view in degrees")
@click.option("--preset", "renderer", type=click.Choice(list(RENDERER_PRESETS)), default=None,
              help="renderer conventions of the files (channel names, depth, normals space)")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="settings to start from (and compare against); Save writes back to it")
@click.option("--save", "save_path", default=None, help="the file Save writes (default: --config, else ./clfx.toml)")
@click.option("--host", default="127.0.0.1", show_default=True, help="address to listen on (0.0.0.0: every interface)")
@click.option("--port", type=click.IntRange(0, 65535), default=0, help="port (default: a free one)")
@click.option("--no-browser", is_flag=True, help="print the URL only")
@_max_pixels_option
@_device_option
def tune(inputs, demo, size, frame, camera_path, fov, renderer, config_path, save_path, host, port, no_browser,
         max_pixels, device) -> None:
    from clfx.config import load_config
    from clfx.tune import TuneServer, TuneSession, tune_dependencies

    tune_dependencies()
    if bool(inputs) == bool(demo):
        raise SettingsError("give the frame's files, or --demo (not both)")
    cfg = load_config(config_path)
    settings = cfg.settings
    check_color(settings)
    rt = _runtime(device)
    kw: dict = {}
    if demo:
        w, h = parse_size(size)
        command = ["clfx", "demo", "--size", f"{w}x{h}", "--frame", str(frame), "-o", "demo.png"]
        kw["size"] = (w, h)
    else:
        data, cam, specs = _tune_frame(list(inputs), frame, camera_path, fov, renderer, settings,
                                       _read_limits(max_pixels, None, cfg.io))
        kw.update(inputs=data, camera=cam)
        command = ["clfx", "process", *specs, "-o", "out.png", "--frame", str(frame)]
        command += ["--camera", camera_path] if camera_path else (["--fov", f"{fov:g}"] if fov is not None else [])
        command += ["--preset", renderer] if renderer else []
    session = TuneSession(rt, settings, frame=frame, baseline=settings,
                          save_path=save_path or config_path or "clfx.toml", command=command, **kw)
    server = TuneServer(session, host=host, port=port)
    if host not in ("127.0.0.1", "localhost", "::1"):
        log.warning("clfx tune listens on %s: anyone who can reach it and has the token can change and save "
                    "the settings", host)
    click.echo(f"clfx tune: {server.url}")
    click.echo("Ctrl-C stops the server.")
    if not no_browser:
        import webbrowser

        threading.Timer(0.5, webbrowser.open, args=(server.url,)).start()
    try:
        server.serve()
    finally:
        session.close()


def _tune_frame(inputs: list[str], frame: int, camera_path, fov, renderer, settings, limits=None):
    """The G-buffer of the frame ``clfx tune`` works on: (graph inputs, camera, the input specs of that frame),
    decoded by the same code as a ``clfx process`` run of that frame (so the page's image is the run's)."""
    from clfx.batch import BatchRunner, Job, frame_inputs
    from clfx.presets import get_preset
    from clfx.sequence import has_frame_token

    job = Job(inputs=list(inputs), output="tune.png", settings=settings,
              frames=[frame] if any(has_frame_token(s) for s in inputs) else None, single_frame_number=frame,
              read_options=read_options(settings, get_preset(renderer), limits=limits))
    _camera_for_job(job, camera_path, fov, None, None, "auto")
    try:
        data, cam, _ms = BatchRunner(job).decode(frame)
    except FileNotFoundError as exc:
        raise InputError(f"{exc.args[0]}: no such file (missing input)") from None
    return data.graph_inputs(), cam, frame_inputs(job, frame)


def read_options(settings: GraphicsSettings, preset, *, color=None, depth=None, normals=None, mask=None,
                 reflectivity=None, albedo=None, ids=None, normals_space=None, nonfinite=None,
                 depth_meaning=None, limits=None) -> dict:
    """The ``read_frame`` keywords of a job: the channel names and conventions given, over the renderer preset's."""
    return dict(color=color or preset.color, depth=depth or preset.depth, normals=normals or preset.normals,
                mask=mask or preset.mask, reflectivity=reflectivity, albedo=albedo, ids=ids or preset.ids,
                normals_space=normals_space or preset.normals_space, nonfinite=nonfinite or "error",
                depth_meaning=depth_meaning or preset.depth_meaning, camera_from_header=preset.camera_from_header,
                require=required_roles(settings), limits=limits)


@cli.command(help="OpenColorIO: list the displays, views, looks and colour spaces of a config (--ocio-config, "
                  "else $OCIO, else the built-in CG config).")
@click.option("--list", "list_", is_flag=True, default=True, help="list the config (the default action)")
@click.option("--ocio-config", "config", default=None, help="a config.ocio path or ocio://NAME")
def ocio(list_: bool, config: str | None) -> None:
    from clfx.color import describe_config

    click.echo(describe_config(config))


@cli.command(help="List OpenCL platforms and devices (index, version, memory, image support, max allocation).")
def devices() -> None:
    dev = _device()
    infos = dev.list_devices()
    click.echo(dev.format_device_list(infos))
    if not infos:
        from clfx.errors import DeviceNotFoundError

        raise DeviceNotFoundError("no OpenCL device found")


@cli.command(help="Describe image files: parts, channels, data/display windows, camera attributes.")
@click.argument("files", nargs=-1, required=True)
def info(files) -> None:
    from clfx.io import describe_file

    failed = 0
    for f in files:
        try:
            click.echo(describe_file(f))
        except InputError as exc:  # one line per file that cannot be described; the others are still listed
            failed += 1
            click.echo(f"clfx: error: {exc}", err=True)
    if failed:
        sys.exit(EXIT_FAILED)


@cli.command(name="settings", help="List every setting (name, default, unit, range, meaning) or dump TOML.")
@click.option("--toml", "as_toml", is_flag=True, help="print the effective settings as TOML")
@settings_options
@_quality_alias
def settings_cmd(as_toml: bool, config_path, preset, set_values, **kwargs) -> None:
    s = build_settings(config_path, preset, set_values, kwargs)
    click.echo(s.to_toml() if as_toml else describe())


@cli.command(name="config", help="Show the effective configuration: defaults < user config < ./clfx.toml < "
             "CLFX_* environment < --config < flags.")
@click.option("--dump", is_flag=True, help="print the effective [graphics] and [io] tables as TOML")
@click.option("--sources", is_flag=True, help="list the layers that were applied, lowest first")
@settings_options
@_quality_alias
def config_cmd(dump: bool, sources: bool, config_path, preset, set_values, **kwargs) -> None:
    from clfx.config import load_config, user_config_path

    cfg = load_config(config_path)
    cfg.settings = build_settings(config_path, preset, set_values, kwargs, config=cfg)
    if sources or not dump:
        click.echo(f"user config: {user_config_path()}")
        for src in cfg.sources:
            click.echo(f"  applied: {src}")
    if dump:
        click.echo(cfg.to_toml())


def _install_signal_handlers() -> None:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread: the run stops cleanly (no new frame,
    no partial file, temporaries removed) and exits 130 / 143."""
    import signal

    def handler(signum, _frame):
        name = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"
        raise Interrupted(name, EXIT_SIGTERM if signum == signal.SIGTERM else EXIT_SIGINT)

    import threading

    if threading.current_thread() is threading.main_thread():  # only the main thread may set handlers
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)


def _is_verbosity(arg: str) -> bool:
    return arg in ("-q", "--quiet", "--verbose") or (arg.startswith("-v") and len(arg) > 1 and set(arg[1:]) == {"v"})


def hoist_verbosity(argv: list[str]) -> list[str]:
    """``-q``/``-v``/``-vv`` (and the long forms) are options of ``clfx`` itself; a user types them anywhere
    (``clfx process ... -q``), so they move before the subcommand. Nothing after ``--`` moves, and no
    subcommand has an option of these names (a test pins that)."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    flags = [a for a in argv[:end] if _is_verbosity(a)]
    rest = [a for a in argv[:end] if not _is_verbosity(a)]
    return flags + rest + argv[end:]


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``clfx`` console script."""
    argv = hoist_verbosity(sys.argv[1:] if argv is None else argv)
    verbose = any(_is_verbosity(a) and a not in ("-q", "--quiet") for a in argv)
    _install_signal_handlers()
    try:
        cli.main(args=argv, prog_name="clfx", standalone_mode=False)
    except Interrupted as exc:
        from clfx.files import remove_live_temporaries

        removed = remove_live_temporaries()
        click.echo(f"clfx: {exc}; files under their final names are complete"
                   f"{f', {removed} temporaries removed' if removed else ''}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("clfx: aborted", err=True)
        sys.exit(EXIT_FAILED)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except ClfxError as exc:
        if verbose:
            traceback.print_exc()
        # one line, always (a kernel build log keeps its lines under -v); then its detail, line by line
        click.echo(f"clfx: error: {exc if verbose else one_line(exc)}", err=True)
        for line in str(getattr(exc, "detail", "") or "").splitlines():
            click.echo(f"  {printable(line)}", err=True)
        sys.exit(exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - OS and library errors not already wrapped
        if verbose:
            traceback.print_exc()
        click.echo(f"clfx: error: {type(exc).__name__}: {one_line(exc)}", err=True)
        sys.exit(exit_code_for(exc))
    sys.exit(0)


if __name__ == "__main__":
    main()

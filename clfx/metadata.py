"""What a run records in its outputs, and the colour checks before its first frame.

Every image clfx writes carries its provenance: the clfx version, the settings (JSON), a hash of the kernel
sources, the colour management (input and working spaces, the OCIO config/display/view/look, a LUT file or
the analytic tonemap), and the device and frame (added per frame by the runner).
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging

from clfx import __version__, color
from clfx.color import check_color_file, load_config
from clfx.errors import shown
from clfx.passes.colorspace import ColorSpacePass
from clfx.passes.postprocess import color_bake
from clfx.plan import KERNEL_DIR
from clfx.settings import GraphicsSettings, TonemapAlgorithm

log = logging.getLogger(__name__)


@functools.lru_cache(maxsize=1)
def kernel_hash() -> str:
    """A short hash of every shipped kernel source (``.cl`` and ``.h`` under clfx/kernels)."""
    h = hashlib.sha256()
    for p in sorted(KERNEL_DIR.glob("*")):
        if p.suffix in (".cl", ".h"):
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def output_metadata(settings: GraphicsSettings, linear: bool = False, device: str | None = None) -> dict:
    """The metadata of an output: clfx version, settings, kernel hash, colour management and, when known, the
    device (``clfx process`` adds device and frame per frame)."""
    meta: dict = {
        "Software": f"clfx {__version__}",
        "clfx:settings": json.dumps(settings.to_dict(), sort_keys=True),
        "clfx:kernels": kernel_hash(),
    }
    meta.update(color_metadata(settings, linear))
    if device is not None:
        meta["clfx:device"] = device
    return meta


def color_metadata(settings: GraphicsSettings, linear: bool) -> dict:
    """What colour the output holds: the input and working spaces, and the OCIO config, display, view and
    look (or the LUT file, or the analytic tonemap); a scene-linear output gets its colour space and EXR
    chromaticities."""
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
        space = color.view_space(cfg, d, v)
        if space:
            meta["colorspace"] = space
    elif g.tonemap_algorithm is TonemapAlgorithm.Lut:
        meta["clfx:lut"] = str(g.lut_file)
    else:
        meta["clfx:tonemap"] = g.tonemap_algorithm.value
    return meta


def check_color(settings: GraphicsSettings) -> None:
    """Colour-management errors before any frame: an unknown or non-linear input space, an unknown display,
    view or look, a missing config, an unreadable LUT file (each a one-line ColorError)."""
    if settings.color_management.config:  # named on purpose: a missing one fails even when no view uses it
        load_config(settings.color_management.config)
    if settings.color_management.input_colorspace:
        ColorSpacePass(settings).matrix()
    g = settings.color_grading
    if g.lut_file and g.tonemap_algorithm is not TonemapAlgorithm.Lut:
        check_color_file(str(g.lut_file), "LUT file")  # named on purpose: a missing one fails, used or not
        log.warning("the LUT file %s is not used: the tonemap is %s (--tonemap Lut applies it)",
                    shown(g.lut_file), g.tonemap_algorithm.value)
    color_bake(settings)

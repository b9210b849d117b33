"""``clfx stmap``: the ST map of a lens model, and of its inverse, for Nuke's STMap node or ``--stmap``."""
from __future__ import annotations

import logging
from pathlib import Path

import click

from clfx.cli import PROCESSING, cli
from clfx.cli.options import device_option, load, parse_size, settings_options
from clfx.errors import SettingsError, shown
from clfx.graph import RenderGraph
from clfx.passes.lens import LensStmapPass, overscan_needed

log = logging.getLogger("clfx")
#: the other direction of each
_INVERSE = {"distort": "undistort", "undistort": "distort"}


@cli.command(section=PROCESSING, help="Write the ST map of the --lens-* model (Nuke's convention: R = x / width, G = y "
             "/ height from the bottom; float EXR) for --lens-direction, and with --inverse the map of the other "
             "direction: --stmap MAP then equals the model applied (dispersion is not in a map).")
@click.option("-o", "--output", required=True, help="the map (.exr)")
@click.option("--inverse", default=None, help="also write the map of the other direction here (.exr)")
@click.option("--size", default=None, help="frame size WxH (or --like)")
@click.option("--like", default=None, help="take the frame size from this image (its display window)")
@device_option
@settings_options
def stmap(output: str, inverse: str | None, size: str | None, like: str | None, **kwargs) -> None:
    # (here: OpenImageIO and pyopencl load when the command runs, not for --help or a usage error)
    from clfx.io import check_output_path, image_size, write_image
    from clfx.job import open_runtime

    cfg = load(kwargs)
    for path in filter(None, (output, inverse)):
        if Path(path).suffix.lower() != ".exr":
            raise SettingsError(f"{shown(path)}: an ST map is written as a float EXR (.exr); positions need 32-bit floats")
        check_output_path(path, "float")
    if (size is None) == (like is None):
        raise SettingsError("give the map's size: --size WxH or --like IMAGE")
    w, h = parse_size(size) if size else image_size(like)
    rt = open_runtime(cfg.io, writing=output)
    lens = cfg.settings.lens
    for path, direction in ((output, lens.direction), (inverse, _INVERSE[lens.direction])):
        if path is None:
            continue
        g = RenderGraph()
        g.add_pass(LensStmapPass(cfg.settings, direction))
        g.add_output("stmap")
        st = g.compile(rt, w, h).execute()["stmap"]
        write_image(path, st, "float")
        need = overscan_needed(st)
        reach = (f"it reads up to {need[0]}, {need[1]}, {need[2]}, {need[3]} px beyond the frame (left, top, right, "
                 f"bottom): render that overscan, or those edges are black") if any(need) else "it reads inside the frame"
        log.info("wrote %s (%dx%d): the %s ST map of the %s model; %s", shown(path), w, h, direction, lens.model, reach)

"""The built-in demo scene: ``clfx demo`` (render and post-process it), ``clfx reference`` (ray-trace it) and
``clfx graph`` (print its planned render graph)."""
from __future__ import annotations

import logging
import time
from pathlib import Path

import click

from clfx.camera import Camera
from clfx.cli import DEMO, cli
from clfx.cli.options import (
    bits_option,
    device_option,
    load,
    max_memory_option,
    parse_size,
    quality_alias,
    settings_options,
)
from clfx.errors import SettingsError
from clfx.graph import RenderGraph
from clfx.metadata import check_color, output_metadata
from clfx.passes.configure import configure_render_graph, demo_aov_names
from clfx.passes.reference import render_reference
from clfx.sequence import has_frame_token, parse_frames, pattern
from clfx.settings import demo_showcase

log = logging.getLogger("clfx")


@cli.command(section=DEMO, help="Render the built-in demo scene and post-process it into an image, with the "
             "showcase settings (GTAO, bloom, depth of field, SSR on the floor) under the config and flags; --plain "
             "starts from the defaults instead.")
@click.option("-o", "--output", default="demo.png", show_default=True, help="output image (.png .jpg .tif .exr)")
@click.option("--size", default="1280x720", show_default=True, help="frame size WxH")
@click.option("--frame", type=int, default=0, show_default=True, help="frame number (seeds noise and dither)")
@click.option("--aov", "aovs", multiple=True, help="also write a G-buffer channel (scene_color, depth, normals, "
              "selection_mask, object_id, reflectivity, albedo) or an intermediate of an enabled pass (ssao_raw, "
              "ssao, ssgi_raw, ssgi, ssr_raw, ssr, coc, bloom, bloom_mip0..N, bloom_up1..), next to the output as "
              "OUT.NAME.exr; repeatable")
@click.option("--floor-reflectivity", type=click.FloatRange(0.0, 1.0), default=0.35, show_default=True,
              help="how strongly the demo floor mixes in SSR reflections (0 = matte)")
@click.option("--plain", is_flag=True, help="start from the settings' defaults (passes off) instead of the showcase "
              "(GTAO, bloom, depth of field on the middle sphere, SSR on the floor)")
@bits_option
@max_memory_option
@device_option
@settings_options
@quality_alias
def demo(output: str, size: str, frame: int, aovs: tuple[str, ...], floor_reflectivity: float, plain: bool,
         **kwargs) -> None:
    # (here: OpenImageIO and pyopencl load when the command runs, not for --help or a usage error)
    from clfx.io import check_output_path, write_image
    from clfx.job import open_runtime

    cfg = load(kwargs, base=None if plain else demo_showcase())
    settings = cfg.settings
    w, h = parse_size(size)
    bitdepth = check_output_path(output, cfg.io.bits)
    check_color(settings)
    if settings.motion_blur.enabled:
        raise SettingsError("motion blur needs motion vectors, and the demo scene has none: use clfx process with the "
                            "motion role (--motion LAYER or motion=file.exr)")
    valid = demo_aov_names(settings, w, h)
    for a in aovs:
        if a not in valid:
            raise SettingsError(f"--aov {a!r} is not a G-buffer channel or an intermediate of an enabled pass; "
                                f"choose from {', '.join(valid)}")
    rt = open_runtime(cfg.io, writing=output)
    from clfx.pipeline import FrameProcessor  # (after the runtime: without OpenCL its error comes first)

    proc = FrameProcessor(rt, settings, dither_bits=8 if bitdepth == 8 else 0, floor_reflectivity=floor_reflectivity)
    t0 = time.perf_counter()
    res = proc.demo(w, h, frame=frame, capture=tuple(aovs))
    write_image(output, res.image, bitdepth, output_metadata(settings, device=rt.info.short()), alpha=res.alpha)
    for a in aovs:  # named like clfx process --aov-files separate: OUT.AOV.exr beside the output
        write_image(f"{Path(output).with_suffix('')}.{a}.exr", res.intermediates[a], "float")
    times = ", ".join(f"{k} {v:.2f} ms" for k, v in res.pass_times_ms.items())
    log.info("wrote %s (%dx%d) in %.2f s; device time: %s", output, w, h, time.perf_counter() - t0, times)


@cli.command(section=DEMO,
             help="Ray trace a reference of the demo scene: ao (Cycles' AO pass), dof (thin lens, from the "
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
@click.option("--camera", default=None, help="the camera JSON to see the scene through (a pattern with a frame token: "
              "one per frame, e.g. cam.%04d.json)")
@click.option("--frames", "frames_spec", default=None, help="with a frame token in --camera and -o: the frames to "
              "render, e.g. 1-40 (each a converged reference of that frame of the shot)")
@bits_option
@max_memory_option
@device_option
@settings_options
def reference(mode: str, output: str, size: str, spp: int | None, ao_distance: float, seed: int, camera: str | None,
              frames_spec: str | None, **kwargs) -> None:
    # (here: OpenImageIO and pyopencl load when the command runs, not for --help or a usage error)
    from clfx.io import check_output_path, write_image
    from clfx.job import open_runtime

    cfg = load(kwargs)
    w, h = parse_size(size)
    if bool(frames_spec) != has_frame_token(output) or (frames_spec and not (camera and has_frame_token(camera))):
        raise SettingsError("a reference of a shot needs --frames, and a frame token in both -o and --camera "
                            "(e.g. -o ref/ao.%04d.exr --camera shot/demo.%04d.json --frames 1-40)")
    frames = parse_frames(frames_spec) if frames_spec else [None]
    out_pat = pattern(output) if frames_spec else None
    cam_pat = pattern(camera) if frames_spec else None
    is_exr = Path(output).suffix.lower() == ".exr"
    rt = None
    for n, f in enumerate(frames, 1):
        path = out_pat.path(f) if out_pat else output
        cam = Camera.from_json(cam_pat.path(f) if cam_pat else camera, w, h) if camera else None
        if f is not None:  # a shot's references go into a folder of their own, made as the first one is written
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        bitdepth = check_output_path(path, cfg.io.bits if cfg.io.bits is not None else ("float" if is_exr else None))
        rt = rt or open_runtime(cfg.io, writing=path)
        t0 = time.perf_counter()
        image, alpha, used_spp = render_reference(rt, cfg.settings, mode, w, h, spp=spp, ao_distance=ao_distance,
                                                  seed=seed, display=not is_exr, dither_bits=8 if bitdepth == 8 else 0,
                                                  camera=cam)
        meta = dict(output_metadata(cfg.settings, device=rt.info.short()),
                    **{"clfx:reference": mode, "clfx:spp": str(used_spp), "clfx:seed": str(seed)})
        if f is not None:
            meta["clfx:frame"] = str(f)
        write_image(path, image, bitdepth, meta, alpha=alpha)
        log.info("wrote %s reference %s (%dx%d, %d spp%s) in %.2f s", mode, path, w, h, used_spp,
                 f", frame {n}/{len(frames)}" if f is not None else "", time.perf_counter() - t0)


@cli.command(section=DEMO,
             help="Print the planned render graph (plan text, or Graphviz DOT) for the demo chain. Planning "
             "needs no OpenCL; with --device the plan is also bound to that device (memory checked, kernels built).")
@click.option("--dot", is_flag=True, help="print Graphviz DOT instead of text")
@click.option("--size", default="1920x1080", show_default=True, help="frame size WxH")
@click.option("--device", "-d", default=None, help="also bind the plan to this OpenCL device (see clfx devices)")
@settings_options
@quality_alias
def graph(dot: bool, size: str, device: str | None, **kwargs) -> None:
    from clfx.job import open_runtime  # (here: OpenImageIO loads only when the command runs; planning needs none)

    cfg = load(kwargs)
    w, h = parse_size(size)
    plan = configure_render_graph(RenderGraph(), cfg.settings, source="demo").plan(w, h)
    if device is not None:
        cfg.io.device = device
        compiled = open_runtime(cfg.io).load(plan)
        click.echo(compiled.to_dot() if dot else compiled.plan_text())
    else:
        click.echo(plan.to_dot() if dot else plan.plan_text())

"""``clfx process`` (frames and sequences, here or on a cluster) and ``clfx farm`` (a render farm's task list)."""
from __future__ import annotations

import getpass
import json
import logging
import sys
from pathlib import Path

import click
import cloup

from clfx.chunks import farm_tasks, frames_of_chunk
from clfx.cli import PROCESSING, cli
from clfx.cli.options import (
    bits_option,
    device_option,
    load,
    max_memory_option,
    max_pixels_option,
    renderer_option,
    settings_options,
    table_option,
)
from clfx.cli.report import RunReporter, run_summary
from clfx.cli.shot import implicit_analysis
from clfx.errors import SettingsError, shown
from clfx.farm import FARM_FORMATS, farm_job, opencue_outline, opencue_spec, write_openjd_bundle
from clfx.files import write_file_atomically
from clfx.sequence import parse_frames

log = logging.getLogger("clfx")

_INPUTS = cloup.option_group(
    "Inputs: channels and conventions",
    table_option("color", "colour layer name, e.g. ViewLayer.Combined"),
    table_option("depth", "depth channel name, e.g. ViewLayer.Depth.Z"),
    table_option("depth_meaning", "what depth holds: axial z (default), distance from the camera, or 1/Z (Nuke)"),
    table_option("normals", "normals layer name, e.g. ViewLayer.Normal"),
    table_option("normals_space", "space of the normal channel (auto: Blender *.Normal and Arnold N are world, "
                 "others view)"),
    table_option("mask", "selection mask channel name"),
    table_option("reflectivity", "per-pixel SSR strength channel (a roughness channel is used as 1 - roughness)"),
    table_option("albedo", "albedo layer that multiplies SSGI light, e.g. ViewLayer.DiffCol"),
    table_option("ids", "object-id channel for --outline --select, e.g. ViewLayer.IndexOB"),
    table_option("motion", "motion-vector layer that --temporal follows instead of the cameras, e.g. ViewLayer.Vector "
                 "(found by itself: Blender's Vector pass, Arnold's motionvector AOV)"),
    table_option("motion_convention", "what the motion vectors hold: now minus before in pixels, y up (Blender, "
                 "Arnold: the default) or y down"),
    table_option("nonfinite", "NaN/Inf in colour: fail (default), or replace (NaN, -Inf -> 0; +Inf -> 65504)"),
    table_option("overscan", "an input whose data window is larger than its display window (V-Ray, Arnold, Nuke, "
                 "Houdini overscan): trace SSAO, SSGI, SSR, bloom and DoF over all of it, then write the display "
                 "window (default); --no-overscan: use the display window alone"),
    table_option("environment", "lat-long HDR (world +Y up) that SSR reflects where its march finds nothing, e.g. the "
                 "render's world HDRI; turned into view space with the camera", metavar="SKY.exr"),
    max_pixels_option,
)
_CAMERA = cloup.option_group(
    "Camera (SSAO, SSGI and SSR need one)",
    table_option("camera", "camera JSON sidecar, one for the shot or a pattern per frame (cam_%04d.json)"),
    table_option("fov", "vertical field of view in degrees"),
    table_option("focal_length", "focal length in mm (with --sensor)"),
    table_option("sensor", "sensor size in mm: one number (along --sensor-fit) or WxH"),
    table_option("sensor_fit", "which image side the sensor size spans (default auto: the larger)"),
)
_OUTPUTS = cloup.option_group(
    "Outputs",
    click.option("-o", "--output", required=True,
                 help="output image or pattern (.png .jpg .tif .exr), e.g. out.%04d.png"),
    bits_option,
    table_option("linear", "scene-linear output (EXR): skip tonemap and display encode"),
    table_option("aov", "write intermediates: ssao,bloom,coc,ssr,... (comma list, repeatable)", repeatable=True),
    table_option("keep_overscan", "write an overscanned input's whole data window (EXR: with both windows in the "
                 "header) instead of its display window"),
    table_option("aov_files", "layers: one OUT.aovs.exr with a layer each (default); separate: OUT.NAME.exr each"),
    click.option("--contact-sheet", default=None,
                 help="write a labelled grid of the first frame's inputs, AOVs and output"),
    click.option("--json", "json_lines", is_flag=True, help="one JSON line per frame on stdout (logs stay on stderr)"),
)
_SEQUENCES = cloup.option_group(
    "Sequences",
    click.option("--frames", "frames_spec", default=None, help="frame range: 1001-1100, 1-100x2, 3,4,10-20"),
    click.option("--frame", type=int, default=0, show_default=True, help="frame number of a single-frame run"),
    table_option("hash_style", "what # means: nuke/blender one digit per # (#### = 4 digits; default), oiio 4 digits "
                 "per #"),
    table_option("skip_missing", "skip frames whose input is missing (exit 3)"),
    table_option("skip_existing", "leave frames whose output exists (resume a run)"),
    table_option("keep_going", "after a failed frame, go on with the others"),
    click.option("--chunk", "chunk_spec", default=None, metavar="K/N",
                 help="process only the K-th of N near-equal parts of the frame range (one render-farm task)"),
)
_CLUSTER = cloup.option_group(
    "Cluster (needs clfx[cluster])",
    table_option("scheduler", "run the frames on this Dask scheduler's workers (also [cluster] scheduler)",
                 metavar="tcp://HOST:8786"),
    table_option("cluster", "run the frames on a Dask LocalCluster of N worker processes on 127.0.0.1",
                 metavar="local:N"),
    table_option("chunk_size", "frames per cluster task (default: about 4 chunks a worker, 4 to 50 frames each)"),
    table_option("fail_fast", "stop the shot at the first frame that fails on every try"),
    table_option("retries", "tries again for a failed frame (default 2; not for missing inputs)"),
    table_option("chunk_timeout", "a worker that holds chunks but finishes no frame for this long is dropped from the "
                 "run and its chunks go to other workers (default 600; also [cluster] chunk_timeout)",
                 metavar="SECONDS"),
)
_DEVICES = cloup.option_group(
    "Devices and threads",
    device_option,
    table_option("devices", "several OpenCL devices: all, or a comma list of selectors (0:0,1:0); a selector twice "
                 "gives it two contexts"),
    table_option("streams", "contexts per device (default: 2 on GPUs, so uploads overlap compute; 1 on CPUs)"),
    table_option("io_threads", "decode/encode threads (default 2)"),
    max_memory_option,
)


@cli.command(section=PROCESSING,
             help="Post-process G-buffer frames or sequences into finished frames. Inputs may be tagged with a "
             "role (color=beauty.exr depth=z.exr normals=n.exr mask=sel.png ids=id.exr); untagged files are searched "
             "by channel name. Paths may hold a frame token (%04d, ####, @@@@) with --frames. Exit codes: 0 ok, "
             "1 a frame failed, 2 usage, 3 some frames skipped (missing input), 4 no device, 5 device error.")
@click.argument("inputs", nargs=-1, required=True)
@cloup.option_group("Renderer", renderer_option)
@_INPUTS
@_CAMERA
@_OUTPUTS
@_SEQUENCES
@_DEVICES
@_CLUSTER
@settings_options
def process(inputs, output, frames_spec, frame, chunk_spec, contact_sheet, json_lines, **kwargs) -> None:
    # (here: OpenImageIO and pyopencl load when the command runs, not for --help or a usage error)
    from clfx.cluster import check_options, run_job
    from clfx.job import Job, prepare_output_folders

    cfg = load(kwargs)
    frames = shot = parse_frames(frames_spec) if frames_spec else None
    if chunk_spec:
        frames = frames_of_chunk(frames, chunk_spec)
    check_options(cfg.cluster)
    job = Job.from_config(cfg, list(inputs), output, frames=frames, frame=frame, contact_sheet=contact_sheet)
    job.shot_frames = shot if chunk_spec else None
    implicit_analysis(job, cfg.io, chunked=bool(chunk_spec))
    n = len(job.frame_numbers())
    reporter = RunReporter(n, json_lines)
    prepare_output_folders(job)
    try:
        report = run_job(job, cfg.cluster, reporter)
    finally:
        reporter.close()
    first = next((r for r in report.results if r.status == "failed"), None)
    if report.exit_code and first is not None and n == 1 and first.exc is not None:
        raise first.exc  # one frame: its own error, message and exit code, and no summary of one frame
    log.info("%s", run_summary(report))
    if report.exit_code:
        sys.exit(report.exit_code)


@cli.command(section=PROCESSING, context_settings={"ignore_unknown_options": True, "allow_extra_args": True},
             help="A render farm's job for a shot. --format json (the default) prints the task list: one task per "
                  "chunk, with its frame range and the exact `clfx process` command. --format openjd writes an Open "
                  "Job Description bundle (--bundle DIR; AWS Deadline Cloud, `openjd run`), --format opencue an "
                  "OpenCue job (--spec FILE, or --submit to a Cuebot): a shot analysis step when the run needs one, "
                  "then the chunks after it. Give the process arguments after `--`, with --frames: "
                  "clfx farm --chunk-size 10 -- shot.%04d.exr -o out.%04d.png --frames 1001-1100 --ssao")
@click.option("--chunk-size", type=click.IntRange(1, 1000000), default=None, help="frames per task (default 10)")
@click.option("--tasks", type=click.IntRange(1, 1000000), default=None,
              help="split the range into this many near-equal tasks instead (the --chunk K/N split)")
@click.option("--format", "fmt", type=click.Choice(FARM_FORMATS), default="json", show_default=True,
              help="json: the task list; openjd: a job bundle; opencue: an OpenCue job (clfx[farm])")
@click.option("--bundle", default=None, help="openjd: the job bundle folder to write")
@click.option("--spec", default=None, help="opencue: write the job specification XML (what PyOutline submits) here")
@click.option("--show", default="clfx", show_default=True, help="opencue: the show")
@click.option("--shot", default=None, help="opencue: the shot (default: the output's name)")
@click.option("--submit", is_flag=True, help="opencue: submit the job to the Cuebot of PyOutline's configuration")
@click.argument("process_args", nargs=-1, type=click.UNPROCESSED)
def farm(chunk_size: int | None, tasks: int | None, fmt: str, bundle: str | None, spec: str | None, show: str,
         shot: str | None, submit: bool, process_args: tuple[str, ...]) -> None:
    if chunk_size and tasks:
        raise SettingsError("give --chunk-size or --tasks, not both")
    args = list(process_args)
    try:
        params = process.make_context("clfx process", list(args), resilient_parsing=False).params
    except click.exceptions.Exit:
        return
    if not params.get("frames_spec"):
        raise SettingsError("clfx farm needs a frame range in the process arguments: --frames 1001-1100")
    if params.get("chunk_spec") or params.get("scheduler") or params.get("cluster"):
        raise SettingsError("the process arguments of clfx farm must not hold --chunk, --scheduler or --cluster")
    kw = {k: v for k, v in params.items() if k not in ("inputs", "output", "frames_spec", "frame", "chunk_spec",
                                                        "contact_sheet", "json_lines")}
    if fmt != "json":
        _export(fmt, params, load(kw), chunk_size, tasks, bundle, spec, show, shot, submit)
        return
    settings = load(kw).settings
    ae = settings.auto_exposure
    if (ae.enabled or settings.temporal.enabled) and not ae.shot_analysis:  # each task would meter its own frames
        raise SettingsError(f"--{'auto-exposure' if ae.enabled else 'temporal'} on a farm needs --shot-analysis: run "
                            "clfx analyze on the whole shot first, so that every task meters it alike")
    click.echo(json.dumps(farm_tasks(args, params["frames_spec"], chunk_size, tasks), indent=1))


def _export(fmt: str, params: dict, cfg, chunk_size: int | None, tasks: int | None, bundle: str | None,
            spec: str | None, show: str, shot: str | None, submit: bool) -> None:
    """``clfx farm --format openjd|opencue``: the job, checked, then written (or submitted)."""
    if fmt == "openjd" and not bundle:
        raise SettingsError("--format openjd needs --bundle DIR (the job bundle folder to write)")
    if fmt == "opencue" and not (spec or submit):
        raise SettingsError("--format opencue needs --spec FILE (the job specification to write) or --submit")
    if (fmt == "openjd" and (spec or submit)) or (fmt == "opencue" and bundle):
        raise SettingsError(f"--format {fmt} takes " + ("--bundle" if fmt == "openjd" else "--spec or --submit"))
    n = len(parse_frames(params["frames_spec"]))
    size = chunk_size or (-(-n // tasks) if tasks else None)
    job = farm_job(params, cfg, size)
    if fmt == "openjd":
        folder = write_openjd_bundle(job, bundle)
        steps = "Analyze, then Render" if job.analyze else "Render"
        click.echo(f"clfx: wrote the OpenJD job bundle {shown(folder)} ({steps}: {n} frames in chunks of "
                   f"{job.chunk_size}); run it with: openjd run {shown(folder / 'template.yaml')} "
                   f"-p file://{shown(folder / 'job_parameters.json')}", err=True)
        return
    # the job's configuration: beside the specification, or (submitted alone) beside the output
    conf = (Path(spec).absolute().parent if spec else Path(job.output).parent) / "clfx.toml"
    ol = opencue_outline(job, str(conf), show, shot or job.name.split()[-1], getpass.getuser())
    text = opencue_spec(ol)
    write_file_atomically(conf, job.config_text)
    if spec:
        write_file_atomically(spec, text)
        click.echo(f"clfx: wrote the OpenCue job {shown(spec)} and its configuration {shown(conf)}", err=True)
    if submit:
        # (here: PyOutline is the optional clfx[farm] extra)
        import outline.cuerun

        outline.cuerun.launch(ol, use_pycuerun=False)

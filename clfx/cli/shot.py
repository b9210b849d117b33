"""``clfx analyze``: meter a shot (per-frame luminance histograms, scene cuts, the exposure curve) into JSON."""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import click

from clfx.analysis import analyze as run_analysis
from clfx.camera import Camera
from clfx.cli import PROCESSING, cli
from clfx.cli.options import device_option
from clfx.config import Flags, load_config
from clfx.errors import InputError, SettingsError, shown
from clfx.sequence import has_frame_token, parse_frames, pattern
from clfx.settings import AutoExposure
from clfx.shot import METERING_FIELDS, ShotAnalysis, analysis_path
from clfx.temporal import accumulates

log = logging.getLogger("clfx")


def _metering_options(fn):
    """One option per metering setting (clfx.settings.AutoExposure, its switch and file aside): the field's name
    with dashes, its range, unit and text - defined once, in the settings. An option not given leaves the
    setting to the configuration's layers (its default, the user config, ./clfx.toml, CLFX_*, --config)."""
    fields = {f.name: f for f in dataclasses.fields(AutoExposure)}
    for name in reversed(METERING_FIELDS):  # decorators apply inside out: keep the settings' order in --help
        f = fields[name]
        lo, hi, unit = f.metadata.get("lo"), f.metadata.get("hi"), f.metadata.get("unit")
        kind = click.IntRange(lo, hi) if isinstance(f.default, int) else click.FloatRange(lo, hi)
        fn = click.option(f"--{name.replace('_', '-')}", name, type=kind, default=None,
                          help=f.metadata["doc"] + (f" [{unit}]" if unit else "") + f" (default {f.default})")(fn)
    return click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                        help="settings file (TOML): its [graphics.auto_exposure] table, above ./clfx.toml and "
                        "CLFX_*")(fn)


@cli.command(section=PROCESSING, help="Meter a shot: each frame's luminance histogram (on the device), the scene "
             "cuts (histogram, depth and camera jumps) and the exposure curve that follows the shot and resets at "
             "cuts, written as JSON (clfx/shot.py says how each is computed). The metering settings come from the "
             "configuration (auto_exposure.* in a config file or CLFX_AUTO_EXPOSURE__*) unless an option sets them. Exit codes: 0 ok, 1 a frame could not "
             "be read, 2 usage, 4 no device.")
@click.argument("shot")
@click.option("-o", "--output", required=True, help="the analysis JSON to write (written whole or not at all)")
@click.option("--frames", default=None, help="frame set, e.g. 1001-1100 (default: the frames on disk)")
@click.option("--camera", default=None, help="a camera JSON per frame (a pattern with a frame token: camera "
              "jumps count as cuts), or one file for a still camera")
@click.option("--skip-missing", is_flag=True, help="list frames whose file is missing as missing instead of failing "
              "(without --frames: the holes in the frame numbers on disk); temporal accumulation starts a new history "
              "after each")
@_metering_options
@device_option
def analyze(shot: str, output: str, frames: str | None, camera: str | None, skip_missing: bool, device: str | None,
            config_path: str | None, **metering) -> None:
    # (here: OpenImageIO and pyopencl load when the command runs, not for --help or a usage error)
    from clfx.device import Runtime
    from clfx.io import read_frame

    if not has_frame_token(shot):
        raise SettingsError(f"{shot!r}: a shot is a sequence pattern with a frame token (%04d, ####, @@@@)")
    pat = pattern(shot)
    numbers = parse_frames(frames) if frames else pat.frames_on_disk()
    if not numbers:
        raise InputError(f"no frames of {shot} on disk (give --frames)")
    if not frames and skip_missing and len(numbers) > 1:  # the holes of the sequence on disk are its missing frames
        step = min(b - a for a, b in zip(numbers, numbers[1:]))
        numbers = list(range(numbers[0], numbers[-1] + 1, step))
    # one camera file for every frame (a still camera: no camera cuts) or a pattern with a frame token
    cams = (pattern(camera) if has_frame_token(camera) else _Still(camera)) if camera else None
    given = {f"auto_exposure.{k}": v for k, v in metering.items() if v is not None}
    cfg = load_config(config_path, flags=Flags(settings=given))
    m = cfg.settings.auto_exposure.check()
    rt = Runtime.create(device or cfg.io.device)
    # (here: the job module brings OpenImageIO, which loads when the command runs, not for --help)
    from clfx.job import read_request

    # the frames are read as a job of this configuration reads them ([io] preset, channel names, overscan), so
    # that a farm job's analysis step meters what a local clfx process meters
    request = dataclasses.replace(read_request(cfg.settings, cfg.io), require=("color",), camera_needed=False)

    def read(f: int):
        if not Path(pat.path(f)).exists():
            raise FileNotFoundError(pat.path(f))
        fr = read_frame([pat.path(f)], request)
        c2w = None
        if cams is not None:
            cam = Camera.from_json(cams.path(f), fr.color.shape[1], fr.color.shape[0])
            c2w = cam.view_to_world()
        return fr.color, fr.depth, c2w

    res = run_analysis(rt, numbers, read, m, _progress, skip_missing=skip_missing)
    res.save(output)
    ev = res.exposure
    holes = f", {len(res.missing)} missing ({_listed(res.missing)})" if res.missing else ""
    click.echo(f"clfx: {len(res.frames)} frames metered{holes} -> {output}; cuts at {', '.join(map(str, res.cuts)) or 'none'}; "
               f"exposure {min(ev):+.2f} .. {max(ev):+.2f} EV", err=True)


class _Still:
    """A camera file that holds for every frame (the ``path`` of a pattern)."""

    def __init__(self, path: str) -> None:
        self.text = path

    def path(self, _frame: int) -> str:
        return self.text


def _listed(frames: list[int], most: int = 8) -> str:
    return ", ".join(map(str, frames[:most])) + (f" and {len(frames) - most} more" if len(frames) > most else "")


def _progress(i: int, n: int) -> None:
    """A line every 25 frames of an analysis, and at its end."""
    if i == n or i % 25 == 0:
        log.info("analyze: %d/%d frames", i, n)


def implicit_analysis(job, io, chunked: bool) -> None:
    """``--auto-exposure`` or ``--temporal`` without ``--shot-analysis``: meter the run's frames first (all of
    them, before any is processed) into analysis_path(job.output), or take that file as it is with
    --skip-existing when it covers every frame (a resumed run keeps its exposure and cuts); the job then reads
    it like a given one (temporal accumulation takes its cuts)."""
    # (here: OpenImageIO and pyopencl load when the command runs, not for --help or a usage error)
    from clfx.batch import BatchRunner
    from clfx.job import open_runtime


    ae = job.settings.auto_exposure
    temporal = accumulates(job.settings)
    if not (ae.enabled or temporal) or ae.shot_analysis:
        return
    what = "--auto-exposure" if ae.enabled else "--temporal"
    if chunked:
        raise SettingsError(f"{what} with --chunk needs --shot-analysis: run clfx analyze on the whole shot "
                            "first, so that every task meters it alike")
    path = analysis_path(job.output)
    frames = job.frame_numbers()
    if job.skip_existing and path.exists():
        shot = ShotAnalysis.load(path)
        metered = set(shot.frames)
        missing = [f for f in frames if f not in metered]
        if missing:
            raise InputError(f"{shown(path)} (the run's shot analysis) lacks frame {missing[0]}: remove it to meter the "
                             f"shot again")
        log.info("%s: the shot analysis %s (from the earlier run)", what, path)
    else:
        runner = BatchRunner(job)

        def read(f: int):
            data, cam, _ms = runner.decode(f)
            return data.color, data.depth, None if cam is None else cam.view_to_world()

        rt = open_runtime(io)
        res = run_analysis(rt, frames, read, ae, _progress, skip_missing=job.skip_missing)
        res.save(path)
        log.info("%s: %d frames metered into %s; cuts at %s", what, len(frames), path,
                 ", ".join(map(str, res.cuts)) or "none")
    ae.shot_analysis = str(path)

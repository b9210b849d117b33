"""``clfx tune``: the live tuning page on one frame (files, or the demo scene)."""
from __future__ import annotations

import logging
import threading
import webbrowser

import click

from clfx.cli import PROCESSING, cli
from clfx.cli.options import device_option, load, max_pixels_option, parse_size, renderer_option, table_option
from clfx.errors import SettingsError
from clfx.metadata import check_color

log = logging.getLogger("clfx")


def _tune_renderer(fn):
    return renderer_option(fn, with_quality=False)


@cli.command(section=PROCESSING,
             help="Tune the chain live in a web page on one frame (FILES, or --demo). Serves 127.0.0.1 on a free "
                  "port and opens the browser; the URL carries the session's token. Needs clfx[tune].")
@click.argument("inputs", nargs=-1)
@click.option("--demo", is_flag=True, help="tune on the built-in demo scene instead of files")
@click.option("--size", default="1280x720", show_default=True, help="demo frame size WxH")
@click.option("--frame", type=int, default=0, show_default=True,
              help="frame number (picks the frame of a sequence pattern; seeds noise and dither)")
@table_option("camera", "camera JSON sidecar")
@table_option("fov", "vertical field of view in degrees")
@_tune_renderer
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="settings to start from (and compare against); Save writes back to it")
@click.option("--save", "save_path", default=None, help="the file Save writes (default: --config, else ./clfx.toml)")
@click.option("--host", default="127.0.0.1", show_default=True, help="address to listen on (0.0.0.0: every interface)")
@click.option("--port", type=click.IntRange(0, 65535), default=0, help="port (default: a free one)")
@click.option("--no-browser", is_flag=True, help="print the URL only")
@max_pixels_option
@device_option
def tune(inputs, demo, size, frame, save_path, host, port, no_browser, **kwargs) -> None:
    # (here: clfx[tune]'s Starlette and the run's OpenImageIO and pyopencl load when the command runs)
    from clfx.job import open_runtime
    from clfx.tune import TuneServer, TuneSession, tune_command, tune_crypto, tune_dependencies, tune_frame

    tune_dependencies()
    if bool(inputs) == bool(demo):
        raise SettingsError("give the frame's files, or --demo (not both)")
    config_path = kwargs.get("config_path")
    cfg = load(kwargs)
    check_color(cfg.settings)
    rt = open_runtime(cfg.io)
    kw: dict = {}
    if demo:
        kw["size"] = parse_size(size)
        specs = None
    else:
        data, cam, specs = tune_frame(cfg, list(inputs), frame)
        kw.update(inputs=data, camera=cam, crypto=tune_crypto(specs, cfg.settings.matte_layer))
    session = TuneSession(rt, cfg.settings, frame=frame, baseline=cfg.settings,
                          save_path=save_path or config_path or "clfx.toml",
                          command=tune_command(cfg.io, frame, specs, kw.get("size")), **kw)
    server = TuneServer(session, host=host, port=port)
    if host not in ("127.0.0.1", "localhost", "::1"):
        log.warning("clfx tune listens on %s: anyone who can reach it and has the token can change and save "
                    "the settings", host)
    click.echo(f"clfx tune: {server.url}")
    click.echo("Ctrl-C stops the server.")
    if not no_browser:
        threading.Timer(0.5, webbrowser.open, args=(server.url,)).start()
    try:
        server.serve()
    finally:
        session.close()

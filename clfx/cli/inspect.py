"""Looking before running: ``clfx devices``, ``clfx info``, ``clfx ocio``, ``clfx settings``, ``clfx config``."""
from __future__ import annotations

import sys

import click

from clfx.cli import LOOKING, cli
from clfx.cli.options import load, quality_alias, settings_options
from clfx.color import describe_config
from clfx.config import ClusterOptions, IoOptions, user_config_path
from clfx.errors import EXIT_FAILED, DeviceNotFoundError, InputError, one_line, printable
from clfx.opencl import device_module
from clfx.settings import describe


@cli.command(section=LOOKING,
             help="OpenColorIO: list the displays, views, looks and colour spaces of a config (--ocio-config, "
                  "else $OCIO, else the built-in CG config).")
@click.option("--list", "list_", is_flag=True, default=True, help="list the config (the default action)")
@click.option("--ocio-config", "config", default=None, help="a config.ocio path or ocio://NAME")
def ocio(list_: bool, config: str | None) -> None:
    click.echo(describe_config(config))


@cli.command(section=LOOKING,
             help="List OpenCL platforms and devices (index, version, memory, image support, max allocation).")
def devices() -> None:
    dev = device_module()
    infos = dev.list_devices()
    click.echo(dev.format_device_list(infos))
    if not infos:
        raise DeviceNotFoundError("no OpenCL device found")


@cli.command(section=LOOKING, help="Describe image files: parts, channels, data/display windows, camera attributes.")
@click.argument("files", nargs=-1, required=True)
def info(files) -> None:
    from clfx.io import describe_file  # (here: OpenImageIO loads when the command runs, not for --help)

    failed = 0
    for f in files:
        try:
            # every line escaped: names, channels and attributes come from the file
            click.echo("\n".join(printable(line) for line in describe_file(f).splitlines()))
        except InputError as exc:  # one line per file that cannot be described; the others are still listed
            failed += 1
            click.echo(f"clfx: error: {one_line(exc)}", err=True)
    if failed:
        sys.exit(EXIT_FAILED)


@cli.command(section=LOOKING, name="settings", help="List every setting (name, default, unit, range, meaning) - "
             "[graphics], then the [io] and [cluster] options - or dump the effective settings as TOML.")
@click.option("--toml", "as_toml", is_flag=True, help="print the effective settings as TOML")
@settings_options
@quality_alias
def settings_cmd(as_toml: bool, **kwargs) -> None:
    settings = load(kwargs).settings
    if as_toml:
        click.echo(settings.to_toml())
        return
    click.echo(describe())
    for title, options in (("[io] (CLFX_IO_<NAME>, the clfx process flags)", IoOptions()),
                           ("[cluster] (CLFX_CLUSTER_<NAME>)", ClusterOptions())):
        click.echo(f"\n{title}\n{describe(options)}")


@cli.command(section=LOOKING,
             name="config", help="Show the effective configuration: defaults < user config < ./clfx.toml < "
             "CLFX_* environment < --config < flags.")
@click.option("--dump", is_flag=True, help="print the effective [graphics], [io] and [cluster] tables as TOML")
@click.option("--sources", is_flag=True, help="list the layers that were applied, lowest first")
@settings_options
@quality_alias
def config_cmd(dump: bool, sources: bool, **kwargs) -> None:
    cfg = load(kwargs)
    if sources or not dump:
        click.echo(f"user config: {user_config_path()}")
        for src in cfg.sources:
            click.echo(f"  applied: {src}")
    if dump:
        click.echo(cfg.to_toml())
